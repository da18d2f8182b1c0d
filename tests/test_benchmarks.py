"""The benchmark harness measures what it claims to (benchmarks/).

Every run that loads FMUs goes through ``tests.fresh.run_fresh``. The minimal loop must
reproduce the master's results exactly (it claims to do the master's work and nothing
else); the N-car system must give each car the single car's motion (the copies are
independent); the monolithic ODE must agree with the co-simulation of the same physics;
the FMI call counts of the timing slaves must match the schedule counted by hand.
"""
from __future__ import annotations

import sys

import numpy as np
import pytest

from benchmarks import external, report, run as bench_run
from benchmarks.measure import _rounds
from benchmarks.scaling import replicate
from benchmarks.timing import FmiClock, run_process
from tests.fresh import ROOT, run_fresh

FMUS = ROOT / "build" / "fmus"
EXAMPLES = ROOT / "examples"
needs_fmus = pytest.mark.skipif(not (FMUS / "PneumaticActuator.fmu").exists(),
                                reason="run `pneusim build` first (build/fmus)")


# -- pure helpers -----------------------------------------------------------------------

def test_osp_base_step_is_read_from_the_algorithm_annotation():
    text = '<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.00025"/></osp:Algorithm>'
    assert external.osp_base_step(text) == 2.5e-4
    assert external.osp_base_step("<ssd:DefaultExperiment/>") is None


def test_replicate_copies_components_and_keeps_the_copies_apart():
    from cosim import ssp

    base = ssp.read(EXAMPLES / "quarter_car_pneumatic.ssd")
    big = replicate(base, 3)
    assert len(big.components) == 3 * len(base.components)
    assert len(big.connections) == 3 * len(base.connections)
    for conn in big.connections:  # no connection crosses from one copy to another
        assert conn.start[0].rsplit("_", 1)[1] == conn.end[0].rsplit("_", 1)[1]
    for i in (1, 2, 3):
        for name, comp in base.components.items():
            copy = big.components[f"{name}_{i}"]
            assert (copy.parameters, copy.rate, copy.path) == (comp.parameters, comp.rate, comp.path)
    with pytest.raises(ValueError):
        replicate(base, 0)


def test_rounds_respect_repeats_budget_and_failures():
    calls = []

    def ok():
        calls.append("ok")
        return len(calls)

    def bad():
        calls.append("bad")
        raise RuntimeError("tool missing\nmore")
    out, failed = _rounds({"a": ok, "b": bad}, repeats=3, budget=float("inf"))
    assert out["a"] == [1, 3, 4] and out["b"] == []
    assert failed == {"b": "tool missing"} and calls.count("bad") == 1
    out, _ = _rounds({"a": ok}, repeats=3, budget=0.0)  # over budget: one round only
    assert len(out["a"]) == 1
    out, _ = _rounds({"a": ok, "c": ok}, repeats=3, budget=float("inf"), once={"c"})
    assert len(out["a"]) == 3 and len(out["c"]) == 1
    flaky = iter([1, RuntimeError("crash"), 3])

    def sometimes():
        x = next(flaky)
        if isinstance(x, Exception):
            raise x
        return x
    out, failed = _rounds({"f": sometimes}, repeats=3, budget=float("inf"))
    assert out["f"] == [1, 3] and failed == {"f": "crash"}  # kept going after the crash


def test_compare_interleaves_the_revisions_and_reads_cpu_per_step(monkeypatch, tmp_path):
    from benchmarks import compare

    order = []
    cpu = {"a": iter([0.90, 0.70, 0.80]), "b": iter([0.75, 0.85, 0.95])}

    def fake_run(tree, system, stop):
        order.append(tree.name)
        return {"stepping_cpu": next(cpu[tree.name]), "samples": 10001, "columns": 26}
    monkeypatch.setattr(compare, "checkout", lambda rev, base: tmp_path / rev)
    monkeypatch.setattr(compare, "run", fake_run)
    res = compare.compare(["a", "b"], rounds=3)
    assert order == ["a", "b", "a", "b", "a", "b"]  # A B A B: a drift falls on both
    assert res["a"]["min_us"] == pytest.approx(70.0) and res["a"]["median_us"] == pytest.approx(80.0)
    assert res["b"]["min_us"] == pytest.approx(75.0) and res["b"]["median_us"] == pytest.approx(85.0)


def test_compare_says_a_bad_revision_or_system_in_one_line(capsys):
    from benchmarks import compare

    assert compare.main(["no-such-revision", "--rounds", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no-such-revision" in err[0], err
    assert compare.main([".", "--system", "/elsewhere/s.ssd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["benchmarks.compare: error: --system /elsewhere/s.ssd: give a path "
                   "relative to the tree, so that each revision runs its own copy"]


def test_fmi_clock_sums_by_name():
    c = FmiClock()
    for name, dt in (("fmi2DoStep", 1.0), ("fmi2GetReal", 0.25), ("fmi2DoStep", 0.5),
                     ("fmi2Instantiate", 2.0)):
        c.add(name, dt)
    assert c.calls == {"fmi2DoStep": 2, "fmi2GetReal": 1, "fmi2Instantiate": 1}
    assert c.total == 3.75 and c.stepping() == 1.75


def test_run_process_returns_the_last_json_line_and_reports_failures():
    code = "print('x'); print('{\"a\": 0}'); print('{\"a\": 1}'); print('done')"
    _, _, out = run_process([sys.executable, "-c", code])
    assert out == {"a": 1}  # the last line that is JSON, other output skipped
    assert run_process([sys.executable, "-c", "print('no json')"])[2] is None
    with pytest.raises(RuntimeError, match="boom"):
        run_process([sys.executable, "-c", "import sys; sys.exit('boom')"])


def test_report_verdicts_follow_the_numbers():
    rows = [{"tool": "our master (cosim.simulate)", "n": 3, "stop": 20.0, "process_wall": 3.0,
             "process_cpu": 2.9, "loop": 2.0},
            {"tool": "minimal fmpy loop", "n": 3, "stop": 20.0, "process_wall": 2.0,
             "process_cpu": 1.9, "loop": 1.5},
            {"tool": "libcosim (libcosimpy 0.0.6)", "n": 3, "stop": 20.0, "process_wall": 30.0,
             "process_cpu": 29.0, "loop": 28.0},
            {"tool": "ecos (ecospy 0.7.2)", "error": "does not start"}]
    examples = [{"system": "quarter_car_pneumatic", "stop": 20.0, "process_wall": 1.6}]
    text = report.targets_section(examples, {"rows": rows})
    assert "1.50× whole process, 1.33× stepping only: **not met**" in text
    assert "libcosimpy 0.0.6): 10.00×: **met**" in text
    # the real-time target is the example of section 1; the .ssp of section 2 beside it
    line = next(ln for ln in text.splitlines() if "real time" in ln)
    assert line.startswith("- Quarter-car pneumatic ≥ 10× faster than real time, whole "
                           "process: 12.50× over 20 s")
    assert "section 2 over 20 s, where start-up weighs twice as much: 6.67×" in line
    assert line.endswith("**met**")
    examples[0]["process_wall"] = 2.5
    assert report.targets_section(examples, {"rows": rows}).count("**not met**") == 2
    assert "ecos" not in text  # a tool that did not run gets no verdict
    rows[0]["error"] = "corrupted heap"
    section = report.tools_section({"ssp": "x.ssp", "rows": rows})
    assert "failed: does not start" in section
    assert "- our master (cosim.simulate): a run failed: `corrupted heap`" in section


def test_the_study_model_and_verdicts_follow_the_numbers():
    from benchmarks import studies

    res = {"cases": 200, "stop": 5.0, "load_start": "1 1 1", "load_end": "1 1 1",
           "stepping": {"stepping": 0.25, "simulate": 0.4},
           "dask2": {"wall": 30.0, "running": 27.0, "startup": 3.0, "slot": 0.26,
                     "case_median": 0.255},
           "dask1": {"wall": 57.0, "running": 54.0, "startup": 3.0, "slot": 0.27,
                     "case_median": 0.255},
           "cosim_run": {"wall": 80.0}, "libcosim": {"wall": 110.0},
           "overhead": {"tasks": 400, "pool_per_task": 0.001, "map_per_task": 0.0005},
           "warm": {"first": {"cpu": 0.6, "wall": 0.7},
                    "warm": {"cpu": 0.26, "wall": 0.27, "stepping_cpu": 0.25, "stepping": 0.255},
                    "overhead_cpu": 0.01, "overhead_wall": 0.015},
           "process": {"cosim_run": {"cpu": 0.9, "wall": 0.8}, "libcosim": {"cpu": 1.4, "wall": 1.2}}}
    m = studies.model(res, nodes=100, cores=2, cases=10_000)
    assert m["compute_s"] == pytest.approx(10_000 * 0.26 / 200)
    assert m["scheduler_s"] == pytest.approx(10.0) and m["limit"] == "compute"
    assert studies.model(res, nodes=10_000)["limit"] == "scheduler"  # 20 000 workers
    res["model"] = m
    text = studies.section(res)
    assert "0.010 s CPU = 4.0 % of 0.250 s: **met**" in text
    assert "2.00x (running phase): **met**" in text
    assert "2.67x whole study; per case CPU 3.46x: **met**" in text
    assert "3.67x whole study; per case CPU 5.38x: **not met**" in text


def test_bad_section_is_one_line_error(capsys):
    assert bench_run.main(["--only", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'nope'" in err


def test_the_reliability_section_renders_its_numbers_and_verdicts():
    from benchmarks import reliability

    res = {"isolation": {"stop": 2.0, "cases": {
               "in process, C loop": {"n": 2, "wall_us": 40.0, "master_cpu_us": 38.0},
               "actuator isolated": {"n": 2, "wall_us": 540.0, "master_cpu_us": 120.0}}},
           "memory": {"cars": 64, "ratio": 1.2, "runs": {
               "1": {"samples": 1001, "peak_rss_mb": 150.0, "csv_mb": 9.0, "wall": 3.0},
               "60": {"samples": 60001, "peak_rss_mb": 180.0, "csv_mb": 540.0, "wall": 90.0}}},
           "setup": {"rows": [
               {"components": 1000, "connections": 900, "setup_s": 1.5, "setup_cpu_s": 1.0,
                "peak_rss_mb": 200.0},
               {"components": 10000, "connections": 9000, "setup_s": 25.0, "setup_cpu_s": 12.0,
                "peak_rss_mb": 900.0}],
               "per_component_us": [1500.0, 2500.0]},
           "signals": {"runs": 10, "median_s": 0.08, "max_s": 0.15, "exit_codes": [130, 143],
                       "stopped_median_s": 0.03, "stopped_max_s": 0.05,
                       "where": {"start-up": {"median_s": 0.1, "max_s": 0.15, "n": 5,
                                              "cpu_median_s": 0.05, "cpu_max_s": 0.07},
                                 "run": {"median_s": 0.06, "max_s": 0.09, "n": 5,
                                         "cpu_median_s": 0.04, "cpu_max_s": 0.05}},
                       "ended": {"interrupted": 5, "in start-up": 5, "otherwise": 0}}}
    text = reliability.section(res)
    assert "| actuator isolated | 2 | 540 | 120 | +500 |" in text
    assert "| 60 s | 60001 | 180 | 540 | 90.0 |" in text
    assert "60 s against 1 s: 1.20× (target ≤ 2×: **met**)" in text
    assert "| 10000 | 9000 | 25.0 | 12.0 | 2500 | 900 |" in text
    assert ("10,000 components in 25.0 s of wall time, 12.0 s of CPU (target < 20 s: wall "
            "**not met**, CPU **met**)") in text
    assert ("in start-up (n = 5) median 100 ms, max 150 ms (CPU of the process meanwhile: "
            "median 50 ms, max 70 ms); in run (n = 5) median 60 ms, max 90 ms (CPU of the "
            "process meanwhile: median 40 ms, max 50 ms); max of all 150 ms. In the run, from the "
            "signal to the sidecar's `interrupted` (the rows written, the run stopped): median "
            "30 ms, max 50 ms (target ≤ 200 ms: **met**); ended 5 interrupted, 5 in start-up; "
            "exit statuses 130, 143.") in text
    res["memory"]["ratio"], res["signals"]["stopped_max_s"] = 2.5, 0.3
    res["setup"]["rows"][1]["setup_s"] = 19.0
    text = reliability.section(res)
    assert "(target ≤ 2×: **not met**)" in text and "(target ≤ 200 ms: **not met**)" in text
    assert "(target < 20 s: wall **met**, CPU **met**)" in text
    machine = {k: "x" for k in ("cpu", "cores", "python", "numpy", "fmpy", "load_start",
                                "load_end")}
    whole = report.render({"machine": machine, "elapsed": 1.0, "reliability": res})
    assert whole.count("## Reliability: isolation, memory, set-up, signals") == 1


# -- runs with FMUs -----------------------------------------------------------------------

@needs_fmus
def test_minimal_loop_reproduces_the_master_exactly():
    diff, scale, n_loop, n_master, t_end = run_fresh(
        "tests.bench_tasks:minimal_vs_master", str(EXAMPLES / "quarter_car_pneumatic.ssd"), 0.8)
    assert n_loop == n_master == 801 and t_end == pytest.approx(0.8)
    assert scale["car.z_s"] > 0.01 and scale["actuator.p"] > 5e5  # the bump happened
    assert max(diff.values()) == 0.0


@needs_fmus
def test_n_independent_cars_each_move_like_one(tmp_path):
    from benchmarks.scaling import write_scaled

    ssd = write_scaled(EXAMPLES / "quarter_car_passive.ssd", 3, tmp_path)
    cols = [f"car_{i}.z_s" for i in (1, 2, 3)]
    many = run_fresh("tests.bench_tasks:master_columns", str(ssd), 0.8, cols)
    one = run_fresh("tests.bench_tasks:master_columns",
                    str(EXAMPLES / "quarter_car_passive.ssd"), 0.8, ["car.z_s"])
    assert np.max(np.abs(one["car.z_s"])) > 0.01
    for c in cols:
        np.testing.assert_array_equal(many[c], one["car.z_s"])


@needs_fmus
def test_timing_slaves_count_the_fmi_calls_of_the_schedule():
    # quarter_car_passive over 0.1 s at 1 ms: road, tyre, car step 100 times. The
    # Gauss-Seidel sweep after each step (cosim/algorithm.py): get road (z_r, v_r) and
    # the car's outputs that do not depend on F_tyre (z_u, v_u, a_s, ...), set the
    # tyre's inputs, get the tyre (F_tyre, defl_tyre: Real; contact: Boolean), set the
    # car's F_tyre, get the car's a_u (feedthrough of F_tyre): per step 2 SetReal,
    # 4 GetReal, 1 GetBoolean. Initialization runs the same sweep twice (in and after the
    # initialization mode) and sets the SSD's parameters first, one batch per component
    # and type: road kind (SetString), amplitude, t0 and duration (one SetReal), the
    # car's F_act (one SetReal), which it reads back after initialization (GetString,
    # 4 GetReal).
    out = run_fresh("tests.bench_tasks:instrumented", str(EXAMPLES / "quarter_car_passive.ssd"),
                    0.1, env={"COSIM_FASTLOOP": "0"})   # the Python loop: timing slaves
    assert out["inner_loop"] == "Python"
    calls = out["fmi_calls"]
    steps = 100
    assert calls["fmi2DoStep"] == 3 * steps
    assert calls["fmi2SetReal"] == 2 * steps + 2 * 2 + 2
    assert calls["fmi2GetReal"] == 4 * steps + 2 * 4 + 4
    assert calls["fmi2GetBoolean"] == 1 * steps + 2 * 1
    assert calls["fmi2SetString"] == calls["fmi2GetString"] == 1
    assert calls["fmi2Instantiate"] == 3
    assert out["samples"] == steps + 1
    # the report adds up what the clock holds: a time per call name that was counted,
    # the total of them all, and the stepping part of the per-step names only
    seconds = out["fmi_seconds"]
    assert set(seconds) == set(calls)
    assert out["fmi_total"] == pytest.approx(sum(seconds.values()), rel=1e-12)
    per_step = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetBoolean")
    assert out["fmi_stepping"] == pytest.approx(sum(seconds[n] for n in per_step), rel=1e-12)


@needs_fmus
def test_the_c_loop_times_the_same_calls():
    # the same run with the C loop: it counts the per-step calls the Python loop's
    # timing slaves count above, 10 per step, and nothing of the initialization
    out = run_fresh("tests.bench_tasks:instrumented", str(EXAMPLES / "quarter_car_passive.ssd"),
                    0.1)
    assert out["inner_loop"] == "C"
    assert out["fmi_step_calls"] == 10 * 100
    assert 0.0 < out["fmi_stepping"] < out["stepping"]


@needs_fmus
def test_monolithic_ode_agrees_with_the_co_simulation():
    from benchmarks.monolithic import simulate_ode, simulate_stepped

    cosim_run = run_fresh("tests.bench_tasks:master_columns",
                          str(EXAMPLES / "quarter_car_pneumatic.ssd"), 1.5,
                          ["car.z_s", "actuator.p"])
    t, x, _ = simulate_ode(1.5)
    np.testing.assert_allclose(t, cosim_run["time"], atol=1e-12)
    peak = np.max(np.abs(cosim_run["car.z_s"]))
    assert peak > 0.03
    # the sampled law at 1 ms against its continuous limit: within 2 % of the peaks
    assert np.max(np.abs(x[:, 0] - cosim_run["car.z_s"])) < 0.02 * peak
    p_swing = np.ptp(cosim_run["actuator.p"])
    assert np.max(np.abs(x[:, 4] - cosim_run["actuator.p"])) < 0.03 * p_swing
    # the models stepped on the co-simulation's schedule, without FMI: much closer still
    _, z, p = simulate_stepped(1.5)
    assert np.max(np.abs(z - cosim_run["car.z_s"])) < 1e-3 * peak
    assert np.max(np.abs(p - cosim_run["actuator.p"])) < 1e-3 * p_swing


def test_monolithic_reservoir_only_loses_air():
    # no compressor: the reservoir's mass can only fall, by what the chamber draws
    from benchmarks.monolithic import QuarterCarPneumatic, simulate_ode

    m = QuarterCarPneumatic()
    _, x, _ = simulate_ode(1.2, model=m)
    assert np.all(np.diff(x[:, 5]) <= 1e-12)
    assert x[0, 5] - x[-1, 5] > 1e-4  # the bump drew air


@needs_fmus
@pytest.mark.interop
def test_libcosim_runs_the_shared_export(tmp_path):
    import shutil

    if shutil.which("gcc") is None:
        pytest.skip("the libpython shim needs gcc")
    pytest.importorskip("libcosimpy")
    ssp = external.export(EXAMPLES / "quarter_car_pneumatic.ssd", tmp_path)
    ssd = ssp.with_suffix("") / "SystemStructure.ssd"
    # exported as written: cosim/sspwrite.py declares osp on the root, as libcosim needs
    text = ssd.read_text()
    assert text.count("xmlns:osp=") == 1
    assert external.osp_base_step(text) == 1e-3  # the pair runs at the 1 ms base step
    _, _, out = run_process([sys.executable, "-m", "benchmarks.worker", "libcosim", str(ssd),
                             "--stop", "0.05"])
    assert out["slaves"] == 7 and out["time"] == pytest.approx(0.05)
    # The worker reports only timings, so check that what it runs computes our numbers:
    # the same export in libcosim (Jacobi-like) and in our master (Jacobi) over the bump
    # (0.5 s + 0.25 s: at 0.8 s the car and the chamber are far from rest).
    cols = ["car.z_s", "car.defl", "actuator.p", "controller.v_reg", "reservoir.m_used"]
    theirs = run_fresh("tests.interop_tasks:libcosim_run_ssp", str(ssd), 1e-3, 0.8, cols)
    ours = run_fresh("tests.interop_tasks:simulate", str(ssd), cols, "jacobi", 0.8)
    assert theirs["ok"]
    assert abs(ours["car.z_s"][-1]) > 1e-3 and abs(ours["actuator.p"][-1] - 551356.0) > 1e3
    for c in cols:
        assert theirs["values"][c] == pytest.approx(ours[c][-1], rel=1e-9), c


def test_the_reliability_parts_run_small(tmp_path, capsys):
    """Two parts of benchmarks/reliability.py on small cases (the numbers are the
    bench's; here: they run and count what they ran); a bad part is one line."""
    from benchmarks import reliability

    mem = reliability.memory(tmp_path, cars=2, stops=(0.2, 0.5))
    assert [r["samples"] for r in mem["runs"].values()] == [201, 501]
    assert mem["ratio"] > 0 and list(tmp_path.iterdir()) == []
    st = reliability.setup(tmp_path, ns=(20,))
    assert [(r["components"], r["connections"]) for r in st["rows"]] == [(20, 18)]
    assert reliability.main(["--out", str(tmp_path), "--only", "memory,nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("benchmarks.reliability: part 'nope' is not one of isolation, memory, "
                   "setup, signals")

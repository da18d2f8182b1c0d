"""Studies run on one local Dask cluster (two worker processes) for the module.

Each row is checked against plain ``cosim.simulate`` of the same case in a fresh
interpreter, bit for bit; a failing, a crashing and a hanging case are recorded
failed while the study goes on; a study resumes; an optimisation runs its trials.
"""
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

import cosim
from tests.fresh import ROOT, run_fresh
from tests.study_tasks import CASE_KPIS

PASSIVE = ROOT / "examples" / "quarter_car_passive.ssd"
KPIS = {"a_w": ("models.metrics:kpi_weighted_rms", {"column": "car.a_s"}),
        "dtl": ("models.metrics:kpi_dynamic_tyre_load", {}),
        "travel": ("models.metrics:kpi_peak", {"column": "car.defl"})}
STOP = 0.3


def _study(**keys):
    return {"name": "t", "system": str(PASSIVE), "stop": STOP,
            "params": {"road.t0": 0.05, "road.amplitude": 0.02},
            "kpis": {n: {"function": f, "args": a, "unit": "u"} for n, (f, a) in KPIS.items()},
            **keys}


def test_a_study_s_rows_are_the_runs_of_its_cases(client, tmp_path):
    keys = _study(grid={"car.Ms": [2000, 2600]},
                  sample={"method": "lhs", "n": 2, "seed": 5,
                          "params": {"car.bs": {"low": 2e3, "high": 4e3}}},
                  objectives={"a_w": "minimize", "dtl": "minimize"})
    res = cosim.study(keys, tmp_path / "s.parquet", scheduler=client, traces=True)
    assert (res.done, res.failed, res.skipped) == (4, 0, 0)
    rows = pq.read_table(tmp_path / "s.parquet").to_pylist()
    assert [r["case"] for r in rows] == [0, 1, 2, 3] and {r["status"] for r in rows} == {"done"}
    cases = [{"road.t0": 0.05, "road.amplitude": 0.02, "car.Ms": r["param.car.Ms"],
              "car.bs": r["param.car.bs"]} for r in rows]
    assert [c["car.Ms"] for c in cases] == [2000.0, 2000.0, 2600.0, 2600.0]
    ref = run_fresh("tests.study_tasks:reference", str(PASSIVE), STOP, cases, KPIS)
    for row, (kpis, columns) in zip(rows, ref):
        assert {n: row[f"kpi.{n}"] for n in KPIS} == kpis  # bit for bit
        assert row["worker"].startswith("tcp://") and row["wall_s"] > 0
        traces = pq.read_table(tmp_path / row["traces"])
        assert traces.column_names == list(columns)
        for name, values in columns.items():
            assert np.array_equal(traces.column(name).to_numpy(), values)
        run = json.loads(traces.schema.metadata[b"pneusim.run"])
        assert run["columns"]["car.a_s"] == "m/s2" and run["status"] == "completed"
        # the workers ran the FMUs they were sent, not the client's build/fmus
        assert str(ROOT / "build") not in run["fmus"]["car"]["path"]
    info = json.loads(pq.read_schema(tmp_path / "s.parquet").metadata[b"pneusim.study"])
    assert info["objectives"] == [{"kpi": "a_w", "direction": "minimize"},
                                  {"kpi": "dtl", "direction": "minimize"}]
    assert info["kpis"]["a_w"]["unit"] == "u" and info["params"]["car.Ms"]["unit"] == "kg"
    from cosim.resolve import resolve

    assert info["fmus"]["car"]["guid"] == resolve(cosim.load(PASSIVE)).models["car"].guid
    assert len(info["system_sha256"]) == 64 and info["versions"]["distributed"]
    # cosim view reads the table and each case's traces as they are written
    from cosim.view import view

    page = view(tmp_path / "s.parquet", tmp_path / "s.html").read_text()
    assert "4 cases, 0 failed" in page
    assert len(list((tmp_path / "s_cases").glob("case_*.html"))) == 4


def test_a_warm_simulator_s_runs_equal_fresh_runs_bit_for_bit():
    """One set of instances, reset between cases, a failing case among them."""
    cases = [{"car.Ms": 2000.0}, {"car.Ms": 2600.0, "road.t0": 0.05}, {"car.Ms": -1.0},
             {"car.Ms": 2000.0}, {}]
    pairs, runs = run_fresh("tests.study_tasks:warm_and_fresh", str(PASSIVE), STOP, cases)
    for (warm, fresh), case in zip(pairs, cases):
        assert warm == fresh, case
    assert isinstance(pairs[2][0], str) and "Ms must be > 0" in pairs[2][0]
    assert runs == 2  # the failure freed the instances; the last two runs shared new ones


def test_a_study_resumes_with_the_cases_it_lacks(client, tmp_path):
    out = tmp_path / "r.parquet"
    keys = _study(grid={"car.Ms": [2000.0, 2200.0, 2400.0]})
    first = cosim.study(keys, out, scheduler=client).table
    table = pq.read_table(out)
    pq.write_table(table.filter(np.array([True, False, False])), out)  # two cases lost
    again = cosim.study(keys, out, scheduler=client)
    assert (again.done, again.failed, again.skipped) == (2, 0, 1)
    assert again.table.drop_columns(["wall_s", "worker"]).equals(
        first.drop_columns(["wall_s", "worker"]))
    assert cosim.study(keys, out, scheduler=client).skipped == 3  # nothing left to run
    with pytest.raises(cosim.CosimError, match="written by another study"):
        cosim.study(_study(grid={"car.Ms": [2000.0]}), out, scheduler=client)


def test_failing_crashing_and_hanging_cases_are_recorded_and_the_study_goes_on(client, tmp_path):
    (tmp_path / "casekpis.py").write_text(CASE_KPIS)
    study = tmp_path / "bad.toml"
    study.write_text(f'''system = "{PASSIVE}"
stop = {STOP}
timeout = 8
[params]
"road.t0" = 0.05
[grid]
"car.Ms" = [2000.0, -1.0, 1111.0, 2222.0, 2300.0]
[kpis.rms_a]
function = "casekpis:misbehave"
args = {{column = "car.a_s"}}
''')
    res = cosim.study(study, tmp_path / "bad.parquet", scheduler=client)
    rows = {r["param.car.Ms"]: r for r in res.table.to_pylist()}
    assert [rows[m]["status"] for m in (2000.0, 2300.0)] == ["done", "done"]
    assert rows[2000.0]["kpi.rms_a"] > 0
    assert rows[-1.0]["status"] == "failed" and "Ms must be > 0" in rows[-1.0]["error"]
    assert rows[1111.0]["status"] == "failed" and "died" in rows[1111.0]["error"]
    assert rows[2222.0]["status"] == "failed" and "timed out after 8 s" in rows[2222.0]["error"]
    assert all(math.isnan(rows[m]["kpi.rms_a"]) for m in (-1.0, 1111.0, 2222.0))
    assert (res.done, res.failed) == (2, 3)


def test_an_optimisation_runs_its_trials_into_the_table(client, tmp_path):
    keys = _study(optimize={"sampler": "nsga2", "trials": 6, "population": 2, "seed": 3,
                            "params": {"car.bs": {"low": 1e3, "high": 3e4, "log": True}}},
                  objectives={"a_w": "minimize", "travel": "minimize"})
    out = tmp_path / "o.parquet"
    res = cosim.study(keys, out, scheduler=client)
    rows = res.table.to_pylist()
    assert [r["case"] for r in rows] == list(range(6)) and res.done == 6
    assert all(1e3 <= r["param.car.bs"] <= 3e4 for r in rows)
    # softer damping: more travel, (here) less acceleration: the objectives conflict
    bs = np.array([r["param.car.bs"] for r in rows])
    travel = np.array([r["kpi.travel"] for r in rows])
    assert np.all(np.diff(travel[np.argsort(bs)]) < 0)
    again = cosim.study(keys, out, scheduler=client)
    assert (again.done, again.skipped) == (0, 6)


def test_the_command_line_runs_a_study_and_draws_it(tmp_path):
    import subprocess
    import sys

    study = tmp_path / "c.toml"
    study.write_text(f'''system = "{PASSIVE}"
stop = {STOP}
[params]
"road.t0" = 0.05
[grid]
"car.bs" = [2000.0, 8000.0]
[kpis]
a_w = {{function = "models.metrics:kpi_weighted_rms", args = {{column = "car.a_s"}}}}
''')
    p = subprocess.run([sys.executable, "-m", "cosim", "study", str(study), "--out",
                        str(tmp_path / "c.parquet"), "--plot", "--workers", "1"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Dask dashboard: http://" in p.stdout
    assert "c: 2 cases in" in p.stdout and "(2 done, 0 failed" in p.stdout
    assert (tmp_path / "c.png").stat().st_size > 10_000


def _profiler(dask_worker):
    """Whether Dask's statistical profiler samples this worker's threads."""
    import dask

    return (dask.config.get("distributed.worker.profile.enabled"),
            "profile" in dask_worker.periodic_callbacks)


def test_the_local_clusters_workers_run_without_the_sampling_profiler(client):
    """Its sampling holds the GIL the cases' Python needs (3.5 % of a study's time):
    off in the workers of a local cluster, and in one its nanny starts again."""
    assert set(client.run(_profiler).values()) == {(False, False)}
    first = sorted(client.scheduler_info()["workers"])[0]
    client.restart_workers([first])
    assert set(client.run(_profiler).values()) == {(False, False)}

"""The fixed-step master over tiny test FMUs, against closed forms.

The test block (tests/testfmus/cosimtest_block.py) has ``ramp = t`` (no feedthrough),
``y = a·u + b`` (feedthrough) and ``x += u·h`` (no feedthrough, exact for a held
input), so every expected value below is a sum that can be written down by hand.
Every run happens in a fresh interpreter (tests/fresh.py).
"""
import json

import numpy as np
import pytest

from tests.fresh import run_fresh
from tests.testfmus import build

H = 1e-3


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return str(build(tmp_path_factory.mktemp("testfmus"))["CosimTestBlock"])


def test_gauss_seidel_puts_a_feedthrough_output_into_its_consumer_in_the_same_step(fmu):
    r = run_fresh("tests.cosim_tasks:chain", fmu, "gauss-seidel", 0.01, H)
    t = r["time"]
    np.testing.assert_allclose(t, np.arange(11) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["gain.y"], 2 * t, rtol=0, atol=1e-15)   # y(t) from u(t)
    np.testing.assert_allclose(r["integ.u"], 2 * t, rtol=0, atol=1e-15)  # held from t on
    n = np.arange(11)
    # x(t_N) = sum_{k<N} 2 t_k h = h^2 N (N - 1)
    np.testing.assert_allclose(r["integ.x"], H**2 * n * (n - 1), rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(r["gain.positive"], t > 0)


def test_jacobi_gives_a_one_step_delay_through_feedthrough(fmu):
    r = run_fresh("tests.cosim_tasks:chain", fmu, "jacobi", 0.01, H)
    t = r["time"]
    np.testing.assert_allclose(r["src.ramp"], t, rtol=0, atol=1e-15)
    # after a step the gain still holds u(t_{k-1}): y(t_k) = 2 t_{k-1}
    np.testing.assert_allclose(r["gain.y"][1:], 2 * t[:-1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["integ.u"][1:], 2 * t[:-1], rtol=0, atol=1e-15)
    n = np.arange(1, 11)
    # x(t_N) = sum_{1<=k<N} 2 t_{k-1} h = h^2 (N - 1)(N - 2)
    np.testing.assert_allclose(r["integ.x"][1:], H**2 * (n - 1) * (n - 2), rtol=1e-12, atol=1e-18)


def test_last_step_is_shortened_to_end_exactly_at_the_stop_time(fmu):
    r = run_fresh("tests.cosim_tasks:chain", fmu, "gauss-seidel", 0.0105, H)
    # every full communication point 0, 1, ..., 10 ms is recorded, then the stop time
    assert len(r["time"]) == 12
    assert r["time"][-2] == pytest.approx(0.010, rel=1e-12) and r["time"][-1] == 0.0105
    np.testing.assert_allclose(np.diff(r["time"])[:-1], H, rtol=1e-12)
    assert r["integ.n_steps"][-1] == 11
    assert r["integ.last_h"][-1] == pytest.approx(0.0005, rel=1e-12)
    # ten full steps (h^2 * 10 * 9) and the half step with u = 2 * 0.01
    assert r["integ.x"][-1] == pytest.approx(H**2 * 90 + 2 * 0.01 * 0.0005, rel=1e-12)


def test_algebraic_loop_is_solved_to_the_closed_form_fixed_point(fmu):
    a, b, c, d = 0.5, 1.0, -0.4, 2.0
    r = run_fresh("tests.cosim_tasks:loop", fmu, a, b, c, d)
    y1 = (a * d + b) / (1 - a * c)  # y1 = a (c y1 + d) + b
    np.testing.assert_allclose(r["g1.y"], y1, rtol=1e-9)
    np.testing.assert_allclose(r["g2.y"], c * y1 + d, rtol=1e-9)
    np.testing.assert_allclose(r["g1.u"], c * y1 + d, rtol=1e-9)


def test_non_converging_loop_is_an_error_naming_its_variables(fmu):
    kind, message = run_fresh("tests.cosim_tasks:loop", fmu, 2.0, 1.0, 1.5, 0.0, 30)
    assert kind == "error"
    assert "did not converge in 30 iterations" in message and "t = 0 s" in message
    for name in ("g1.y", "g1.u", "g2.y", "g2.u"):
        assert name in message
    assert "\n" not in message


def test_multi_rate_step_counts_sizes_and_exchange(fmu):
    r = run_fresh("tests.cosim_tasks:multirate", fmu, 0.01, H)
    t = r["time"]
    np.testing.assert_allclose(t, np.arange(11) * H, atol=1e-15)
    # rate 4: steps of 4 ms ending at 4 and 8 ms, then one of 2 ms to the stop time
    np.testing.assert_array_equal(r["slow.n_steps"], [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 3])
    assert r["slow.last_h"][-1] == pytest.approx(0.002, rel=1e-12)
    assert r["slow.last_h"][4] == pytest.approx(0.004, rel=1e-12)
    np.testing.assert_array_equal(r["base.n_steps"], np.arange(11))
    np.testing.assert_array_equal(r["fast_src.n_steps"], 4 * np.arange(11))
    assert r["fast_int.last_h"][-1] == pytest.approx(H / 4, rel=1e-12)
    # the fast pair exchanges at every sub-step: x = sum_k (k delta) delta
    d, n = H / 4, 4 * np.arange(11)
    np.testing.assert_allclose(r["fast_int.x"], d**2 * n * (n - 1) / 2, rtol=1e-12, atol=1e-18)
    # the base-rate reader sees the ramp at base points only: x = h^2 N (N-1) / 2
    m = np.arange(11)
    np.testing.assert_allclose(r["base.x"], H**2 * m * (m - 1) / 2, rtol=1e-12, atol=1e-18)
    # the slow one holds u from 0, 4 and 8 ms over its steps of 4, 4 and 2 ms
    assert r["slow.x"][-1] == pytest.approx(0.004 * 0.004 + 0.008 * 0.002, rel=1e-12)


def test_fmu_error_names_component_and_time_and_keeps_the_csv_so_far(fmu, tmp_path):
    csv = tmp_path / "run.csv"
    kind, message = run_fresh("tests.cosim_tasks:failing", fmu, str(csv), 0.0055, 0.01, H)
    assert kind == "SimulationError"
    assert "'integ'" in message and "t = 0.005 s" in message and "fmi2DoStep" in message
    lines = csv.read_text().splitlines()
    assert lines[0] == "time,src.ramp,integ.x"
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(rows[:, 0], np.arange(6) * H, atol=1e-15)  # 0 .. 5 ms
    np.testing.assert_allclose(rows[:, 1], rows[:, 0], atol=1e-15)
    sidecar = json.loads(csv.with_suffix(".json").read_text())
    assert sidecar["status"] == "failed" and "integ" in sidecar["error"]
    assert sidecar["columns"]["time"] == "s" and sidecar["step"] == H
    assert sidecar["algorithm"] == "gauss-seidel"
    assert set(sidecar["versions"]) == {"python", "fmpy", "numpy", "scipy", "lxml", "pythonfmu", "cosim"}
    # a system built in code: no file, the sha256 of its canonical SSD
    assert sidecar["system"]["file"] is None and sidecar["system"]["sha256_of"] == "ssd"
    assert len(sidecar["system"]["sha256"]) == 64
    assert sidecar["parameters"]["integ"] == {"fail_at": 0.0055} and sidecar["overrides"] == {}


def nan_then_failing_exit(fmu, nan_fmu):
    """(Run in a fresh interpreter.) ``gain.y = nan`` (the C kit's NanAt from t = 0)
    feeds ``integ.u``; leaving initialization then fails in ``integ``, as a unit refusing
    a NaN input would."""
    import warnings

    import cosim
    from cosim import slave
    from cosim.errors import CosimError, SimulationError

    original = slave.FmpySlave.exit_initialization_mode

    def exit_initialization_mode(self):
        if self.name == "integ":
            raise SimulationError("component 'integ': fmi2ExitInitializationMode returned error")
        original(self)
    slave.FmpySlave.exit_initialization_mode = exit_initialization_mode
    s = cosim.System("nan")
    s.add_component("gain", nan_fmu, parameters={"t_bad": 0.0})
    s.add_component("integ", fmu)
    s.connect("gain.y", "integ.u")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gain.u is not connected
            cosim.simulate(s, stop=0.01, step=H)
    except CosimError as exc:
        return type(exc).__name__, str(exc)
    return None


def test_a_nan_fed_in_is_named_also_when_leaving_initialization_fails(fmu, tmp_path):
    from tests import cfmu

    nan_fmu = str(cfmu.build("NanAt", tmp_path))
    kind, message = run_fresh("tests.test_algorithm:nan_then_failing_exit", fmu, nan_fmu)
    assert kind == "SimulationError"
    assert message.startswith("in initialization, output gain.y = nan feeds integ.u: ")
    assert message.endswith("; then component 'integ': fmi2ExitInitializationMode returned error")


def test_a_csv_that_cannot_be_written_during_the_run_is_an_output_error(tmp_path):
    import os

    from cosim.errors import OutputError
    from cosim.observers import CsvRecorder

    rec = CsvRecorder(tmp_path / "r.csv")
    rec.start(["a"], {"a": "m"}, {})
    rec.observe(0.0, np.zeros(1))
    full = os.open("/dev/full", os.O_WRONLY)  # a full disk: ENOSPC, and no file name
    os.dup2(full, rec._fd)
    os.close(full)
    with pytest.raises(OutputError) as info:
        rec.observe(0.5, np.zeros(1))
    assert str(info.value) == f"cannot write {tmp_path / 'r.csv'}: No space left on device"
    with pytest.raises(OutputError):  # the rest of the row on closing meets it too
        rec.finish(None)
    assert rec._fd is None
    sidecar = json.loads((tmp_path / "r.json").read_text())  # the sidecar says so
    assert sidecar["status"] == "failed" and "No space left" in sidecar["error"]
    assert sidecar["rows"] == 1 and sidecar["last_time"] == 0.0


def test_the_csv_writes_a_negative_zero_as_zero_and_every_other_value_exactly(tmp_path):
    """An LQR's -(k·0.0) is -0.0: the CSV says 0.0; the rest round-trips (repr)."""
    from cosim.observers import CsvRecorder

    rec = CsvRecorder(tmp_path / "r.csv")
    rec.start(["a", "b", "c"], {}, {})
    x = np.array([-0.0, -1e-300, 0.1 + 0.2])
    rec.observe(-0.0, x)
    rec.finish(None)
    row = (tmp_path / "r.csv").read_text().splitlines()[1].split(",")
    assert row == ["0.0", "0.0", "-1e-300", repr(0.1 + 0.2)]
    assert [float(v) for v in row[1:]] == list(x) and "-0.0" not in row


def test_a_run_extracts_no_other_platforms_binaries_and_no_documentation():
    import fmpy

    from cosim.api import _needed_here

    here = f"binaries/{fmpy.platform}/x.so"
    other = "binaries/win64/x.dll" if fmpy.platform != "win64" else "binaries/linux64/x.so"
    assert _needed_here("modelDescription.xml") and _needed_here(here)
    assert _needed_here("resources/pkg/mod.py") and _needed_here("sources/model.c")
    assert not _needed_here(other) and not _needed_here("documentation/index.html")


def test_the_memory_recorder_keeps_blocks_and_samples_whatever_its_first_capacity():
    from cosim.observers import MemoryRecorder

    for capacity in (0, 1, 3):
        rec = MemoryRecorder(capacity=capacity)
        rec.start(["a", "b"], {}, {})
        rec.observe(0.0, np.array([1.0, 2.0]))
        t = np.arange(1, 8) * 0.5
        rec.observe_block(t, np.stack([t, -t], axis=1))
        rec.observe(4.0, np.array([9.0, 9.0]))
        data = rec.data
        assert list(data["time"]) == [0.0, *t, 4.0]
        assert list(data["a"]) == [1.0, *t, 9.0] and list(data["b"]) == [2.0, *(-t), 9.0]


@pytest.fixture(scope="module")
def our_fmus(tmp_path_factory):
    from tests import fmu_tasks

    return fmu_tasks.build_once(tmp_path_factory.getbasetemp())


@pytest.mark.parametrize("fastloop", ["1", "0"])
def test_a_reset_runs_the_same_slaves_again_as_new_instances_would(our_fmus, tmp_path,
                                                                    fastloop):
    # our FMUs (seven units, states in the reservoir and actuator): a run with other
    # parameters, then a reset and a run with the system's own, then the first again;
    # each must equal, bit for bit, a run of newly instantiated slaves
    from tests.fresh import ROOT

    fmus = our_fmus
    text = (ROOT / "examples" / "quarter_car_pneumatic.ssd").read_text()
    ssd = tmp_path / "quarter_car_pneumatic.ssd"
    ssd.write_text(text.replace("../build/fmus/", f"{fmus.as_posix()}/"))
    other = {"road.amplitude": 0.08, "road.t0": 0.1, "car.Ms": 300.0, "road.kind": "step"}
    r = run_fresh("tests.cosim_tasks:rerun", str(ssd), 0.4, other,
                  env={"COSIM_FASTLOOP": fastloop})
    assert r["executor"] == ("C" if fastloop == "1" else "Python")
    assert r["rows"] == 401 and "actuator.p" in r["columns"]
    fresh_other, fresh_own = r["fresh"]
    assert fresh_other != fresh_own                       # the overrides change the run
    assert r["warm"] == [fresh_other, fresh_own, fresh_other]


def test_a_reset_starts_an_algebraic_loop_from_where_a_first_run_does(fmu, tmp_path):
    # the loop's first sweep reads its outputs' slots: a run after a reset must find
    # them as a first run does, not at the last run's fixed point (the last bits of
    # the converged values would differ)
    import cosim

    s = cosim.System("loop")
    s.step, s.stop_time = 0.005, 0.02
    s.add_component("g1", fmu, parameters={"a": 0.5, "b": 1.0})
    s.add_component("g2", fmu, parameters={"a": -0.4, "b": 2.0})
    s.connect("g1.y", "g2.u")
    s.connect("g2.y", "g1.u")
    ssd = cosim.save(s, tmp_path / "loop.ssd")
    r = run_fresh("tests.cosim_tasks:rerun", str(ssd), 0.02, {"g1.a": 0.7})
    assert r["executor"] == "Python" and r["rows"] == 5
    assert r["warm"] == [r["fresh"][0], r["fresh"][1], r["fresh"][0]]


def test_parameters_are_set_after_the_experiment_is_set_up(tmp_path):
    # SetupReset puts its parameters back to their starts in fmi2SetupExperiment, as
    # 20-sim's FMUs do: set before it, k = 2.5 would be lost (y = 1.0 t instead)
    from tests import cfmu

    fmu = str(cfmu.build("SetupReset", tmp_path))
    kind, cols = run_fresh("tests.fmu_tasks:run_system",
                           {"s": (fmu, {"k": 2.5, "n": 4, "on": True, "label": "set"})},
                           stop=0.01, step=1e-3, record=["s.y"])
    assert kind == "ok"
    np.testing.assert_allclose(cols["s.y"], 2.5 * np.array(cols["time"]), rtol=0, atol=1e-15)
    assert cols["time"][-1] == pytest.approx(0.01)

"""cosim/isolate.py: an FMU in a process of its own; its crash, exit or hang ends the run
cleanly, naming it, with every step made before it on disk, and exit 3.

The misbehaving FMU is the kit's Faulty (tests/cfmu/faulty.c), fed by a kit Block: its
fault strikes in the step from t = 0.5 s, so the rows are exactly t = 0 .. 0.5 s.
"""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from tests import faulty
from tests.fresh import ROOT, run_fresh

STEP_AT_05 = "fmi2DoStep(h = 0.001 s) at t = 0.5 s"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return faulty.fmus(tmp_path_factory.mktemp("fmus"))


def _ran_to_half_a_second(csv):
    """The rows are t = 0, 1 ms, ..., 0.5 s (the step from 0.5 s was the last tried),
    whole, as the Block and the Faulty computed them."""
    rows = np.array(faulty.rows(csv))
    np.testing.assert_allclose(rows[:, 0], np.arange(501) * 1e-3, atol=1e-12)
    header = csv.read_text().splitlines()[0].split(",")
    np.testing.assert_allclose(rows[:, header.index("trouble.y")], rows[:, 0], atol=1e-12)
    return rows


@pytest.mark.parametrize("fault, died", [
    (1, "its process was killed by SIGSEGV (segmentation fault)"),
    (2, "its process was killed by SIGABRT (abort)"),
    (4, "its process exited with status 7"),
])
def test_a_crash_of_an_isolated_fmu_ends_the_run_naming_it(built, tmp_path, fault, died):
    ssd = faulty.system(tmp_path / "s.ssd", built, fault=fault, t_fault=0.5)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = faulty.cosim_run(ssd, "--isolate", "trouble", "--out", "r.csv", cwd=tmp_path,
                            env_extra={"TMPDIR": str(tmp),
                                       "COSIM_CACHE": str(tmp_path / "cache")})
    code, _, err = faulty.finished(proc)
    message = f"component 'trouble': {died} in {STEP_AT_05}"
    assert code == 3, err
    assert err.strip().splitlines()[-1] == f"cosim: error: {message}"
    assert "Traceback" not in err
    _ran_to_half_a_second(tmp_path / "r.csv")
    side = faulty.sidecar(tmp_path / "r.csv")
    assert (side["status"], side["error"], side["rows"]) == ("failed", message, 501)
    assert side["isolated"] == ["trouble"] and side["step_timeout"] is None
    assert list(tmp.iterdir()) == []


def test_a_hang_past_the_step_timeout_ends_the_run(built, tmp_path):
    ssd = faulty.system(tmp_path / "s.ssd", built, fault=3, t_fault=0.5)
    # (a timeout of seconds: a loaded machine may keep a healthy FMU waiting 0.3 s)
    proc = faulty.cosim_run(ssd, "--isolate", "all", "--step-timeout", "2", "--out",
                            "r.csv", cwd=tmp_path)
    code, _, err = faulty.finished(proc)
    message = (f"component 'trouble': no answer to {STEP_AT_05} within 2 s "
               "(--step-timeout); its process was killed")
    assert code == 3 and err.strip().splitlines()[-1] == f"cosim: error: {message}", err
    _ran_to_half_a_second(tmp_path / "r.csv")
    side = faulty.sidecar(tmp_path / "r.csv")
    assert (side["status"], side["error"], side["step_timeout"]) == ("failed", message, 2.0)
    assert sorted(side["isolated"]) == ["source", "trouble"]


def test_the_ssd_annotation_isolates_too_and_is_written_back(built, tmp_path):
    import cosim

    ssd = faulty.system(tmp_path / "s.ssd", built, isolate=True, fault=1, t_fault=0.5)
    assert 'isolate="true"' in ssd.read_text()
    assert cosim.load(ssd).components["trouble"].isolate
    proc = faulty.cosim_run(ssd, "--out", "r.csv", cwd=tmp_path)
    code, _, err = faulty.finished(proc)
    assert code == 3 and "killed by SIGSEGV" in err.strip().splitlines()[-1], err


def _stalled(csv, rows=100, quiet=1.0, timeout=120.0) -> bool:
    """``csv`` holds at least ``rows`` rows and has not grown for ``quiet`` seconds (a
    run hands a block of rows over every 0.05 s of wall time while its steps return);
    False after ``timeout`` seconds."""
    end, size, since = time.monotonic() + timeout, -1, time.monotonic()
    while time.monotonic() < end:
        now, grown = time.monotonic(), csv.stat().st_size
        if grown != size:
            size, since = grown, now
        elif now - since >= quiet and len(csv.read_text().splitlines()) > rows:
            return True
        time.sleep(0.05)
    return False


def test_ctrl_c_stops_a_run_waiting_on_a_hung_isolated_fmu(built, tmp_path):
    # 1 ms of wall per step: the 200 steps before the hang outlast several of the
    # master's 0.05 s hand-overs of rows (on a fast machine they fit in the first block,
    # whose rows come only when the run ends)
    ssd = faulty.system(tmp_path / "s.ssd", built, fault=3, t_fault=0.2, step_sleep=1e-3)
    proc = faulty.cosim_run(ssd, "--isolate", "trouble", "--out", "r.csv", cwd=tmp_path)
    assert faulty.wait_for(lambda: (tmp_path / "r.json").is_file()
                           and faulty.sidecar(tmp_path / "r.csv")["status"] == "running")
    assert _stalled(tmp_path / "r.csv")  # in the hang: no block of steps ends any more
    os.kill(proc.pid, signal.SIGINT)
    code, _, err = faulty.finished(proc, timeout=20)
    assert code == 130 and err.strip().splitlines()[-1].startswith(
        "cosim: interrupted by SIGINT at t = 0.2 s"), err
    side = faulty.sidecar(tmp_path / "r.csv")
    assert (side["status"], side["rows"]) == ("interrupted", 201)


def test_an_fmu_error_through_the_process_boundary_is_as_in_process(built, tmp_path):
    import cosim
    from cosim.errors import SimulationError, SlaveLostError

    ssd = faulty.system(tmp_path / "s.ssd", built, fault=5, t_fault=0.5)
    messages = []
    for isolate in (None, "trouble"):
        with pytest.raises(SimulationError) as info:
            cosim.simulate(ssd, isolate=isolate, out=tmp_path / f"{isolate}.csv")
        assert not isinstance(info.value, SlaveLostError)
        messages.append(str(info.value))
    assert messages[0] == messages[1] == (
        "component 'trouble': fmi2DoStep(h = 0.001 s) returned error at t = 0.5 s: step "
        "from t = 0.5 s refused: chamber pressure out of range")


def test_the_api_takes_isolate_and_step_timeout(built, tmp_path):
    import cosim
    from cosim.errors import SlaveLostError, SystemDescriptionError

    ssd = faulty.system(tmp_path / "s.ssd", built, fault=3, t_fault=0.05)
    with pytest.raises(SlaveLostError, match=r"no answer to fmi2DoStep.* within 2 s"):
        cosim.simulate(ssd, isolate=["trouble"], step_timeout=2)
    with pytest.raises(SystemDescriptionError, match="a step timeout needs isolated FMUs"):
        cosim.simulate(ssd, step_timeout=0.3)
    with pytest.raises(SystemDescriptionError, match="isolate 'nope': no component 'nope' "
                                                     r"\(components: source, trouble, or all\)"):
        cosim.simulate(ssd, isolate="nope")


def test_our_units_isolated_give_the_same_numbers_to_the_bit():
    """The pneumatic quarter car, every unit in a child process, Gauss-Seidel with its
    multi-rate actuator and Jacobi: equal to the in-process run (C loop) to the last bit."""
    same = run_fresh("tests.isolate_tasks:compare_isolated",
                     str(ROOT / "examples" / "quarter_car_pneumatic.ssd"), 0.2)
    assert same == {"gauss-seidel": True, "jacobi": True}

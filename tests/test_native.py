"""cosim/native.c's crash note: an FMU that crashes the master's own process is named.

In-process (no --isolate) the master cannot outlive a segfault or an abort in an FMU;
it writes one line naming the FMU's component before Python's faulthandler prints the
master's traceback, and the rows of the CSV are on disk up to the last block handed
over (at most Execution.BLOCK_SECONDS of wall time before the crash), every one whole.
"""
from __future__ import annotations

import signal

import numpy as np
import pytest

from tests import faulty


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return faulty.fmus(tmp_path_factory.mktemp("fmus"))


@pytest.mark.parametrize("fault, sig, what", [
    (1, signal.SIGSEGV, "SIGSEGV (segmentation fault)"),
    (2, signal.SIGABRT, "SIGABRT (abort)"),
])
def test_a_crash_in_process_names_the_fmu_and_keeps_the_rows(built, tmp_path, fault, sig, what):
    # 1 ms per step: a block of steps is handed to the CSV every 0.05 s, 50 steps
    ssd = faulty.system(tmp_path / "s.ssd", built, fault=fault, t_fault=0.5, step_sleep=0.001)
    proc = faulty.cosim_run(ssd, "--out", "r.csv", cwd=tmp_path)
    code, _, err = faulty.finished(proc)
    assert code == -sig, err
    lines = err.splitlines()
    note = [ln for ln in lines if ln.startswith("cosim: fatal: ")]
    assert note == [f"cosim: fatal: {what} in the FMU of component 'trouble' (the master "
                    "dies with it; --isolate runs an FMU in a process of its own)"]
    assert "Fatal Python error" in err and "cosim/execution.py" in err  # faulthandler's
    rows = np.array(faulty.rows(tmp_path / "r.csv"))
    np.testing.assert_allclose(rows[:, 0], np.arange(len(rows)) * 1e-3, atol=1e-12)
    assert 400 <= len(rows) <= 501, len(rows)   # at most one block (0.05 s) of 500 lost


def test_a_crash_outside_the_fmus_says_so(tmp_path):
    """A fault in the master's own code (here: ctypes reading address 0) is not put on
    an FMU."""
    import subprocess
    import sys

    code = ("import ctypes\nfrom cosim import native\n"
            "with native.guard({}):\n    ctypes.string_at(0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=faulty.env(), timeout=60)
    assert proc.returncode == -signal.SIGSEGV
    assert ("cosim: fatal: SIGSEGV (segmentation fault) outside the FMUs (in the master or "
            "a library it uses)") in proc.stderr


def test_a_library_that_crashes_at_exit_leaves_a_completed_run_completed(built, tmp_path):
    """An FMU library whose destructor aborts when the process ends (as PythonFMU
    0.7.0's does, intermittently) kills a plain Python host after the run; cosim run
    ends its process without the libraries' exit handlers: exit 0, every row, the
    sidecar completed, its temporary directories gone."""
    import os
    import subprocess
    import sys

    ssd = faulty.system(tmp_path / "s.ssd", built, fault=8, t_fault=0.0, stop=0.2)
    plain = subprocess.run([sys.executable, "-c", "import sys, cosim; "
                            "cosim.simulate(sys.argv[1], stop=0.01); print('ran')", str(ssd)],
                           env=faulty.env(), capture_output=True, text=True, timeout=120)
    assert plain.stdout.strip() == "ran" and plain.returncode == -signal.SIGABRT, plain.stderr
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = faulty.cosim_run(ssd, "--out", "r.csv", cwd=tmp_path, env_extra={"TMPDIR": str(tmp)})
    code, out, err = faulty.finished(proc)
    assert code == 0, err
    assert "201 samples to t = 0.2 s" in out
    rows = np.array(faulty.rows(tmp_path / "r.csv"))
    np.testing.assert_allclose(rows[:, 0], np.arange(201) * 1e-3, atol=1e-12)
    assert faulty.sidecar(tmp_path / "r.csv")["status"] == "completed"
    # the cache (<tmp>/cosim-<uid>, kept on purpose) and no temporary directory
    assert [p.name for p in tmp.iterdir()] == [f"cosim-{os.getuid()}"]

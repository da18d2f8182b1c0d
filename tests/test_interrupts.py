"""cosim/interrupts.py: SIGINT and SIGTERM stop a run as interrupted, wherever it is.

The signals are sent to ``cosim run`` processes at random times (seeded): in start-up
(loading, extracting, instantiating), in the C loop over our PythonFMU units (where the
signal comes up inside a unit's Python and the shim hands it back), in the Python loop
(``COSIM_FASTLOOP=0``), and inside a C FMU's step that takes 50 ms to return. Every run
must end interrupted: exit 130 or 143, one line naming the signal, the rows so far
whole on disk and counted by a sidecar that says ``interrupted`` and names the signal,
no temporary directory left, never an error blamed on an FMU.
"""
from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from tests import faulty
from tests.fresh import ROOT

QUARTER_CAR = ROOT / "examples" / "quarter_car_pneumatic.ssd"


@pytest.fixture(scope="module")
def slow_c(tmp_path_factory):
    """A C FMU whose every step takes 50 ms (the signal arrives inside its step)."""
    d = tmp_path_factory.mktemp("interrupts")
    return faulty.system(d / "slow.ssd", faulty.fmus(d / "fmus"), stop=60.0, step_sleep=0.05)


def _start(kind, slow_c, out: Path, tmp: Path):
    env = {"TMPDIR": str(tmp), "COSIM_CACHE": str(out.parent / "cache")}
    if kind == "python loop":
        env["COSIM_FASTLOOP"] = "0"
    system = slow_c if kind == "C FMU step" else QUARTER_CAR
    # an hour of simulated time: every run is still going when its signal comes
    return faulty.cosim_run(system, "--stop", 3600, "--out", out, env_extra=env)


def _check(kind, sig, proc, signalled_at, out: Path, tmp: Path):
    code, _, err = faulty.finished(proc)
    took = time.monotonic() - signalled_at
    where = f"{kind}, {sig.name} {took:.2f} s before the end"
    assert code == 128 + sig, f"{where}: exit {code}\n{err}"
    assert "Traceback" not in err and "error" not in err, f"{where}:\n{err}"
    assert err.strip().splitlines()[-1].startswith(f"cosim: interrupted by {sig.name}"), err
    assert list(tmp.iterdir()) == [], f"{where}: left {list(tmp.iterdir())}"
    if not out.with_suffix(".json").exists():  # stopped before the run began: nothing written
        assert not out.exists(), where
        return "start-up"
    side = faulty.sidecar(out)
    assert (side["status"], side["signal"]) == ("interrupted", sig.name), where
    rows = faulty.rows(out)
    assert side["rows"] == len(rows), where
    if rows:
        t = np.array([r[0] for r in rows])
        assert side["last_time"] == t[-1] and np.all(np.diff(t) > 0), where
    return "run"


def test_twenty_runs_signalled_at_random_times_all_end_interrupted(slow_c, tmp_path):
    rng = random.Random(13)
    kinds = ["C loop", "python loop", "C FMU step", "C loop"]
    runs = []
    for i in range(20):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        runs.append((kinds[i % len(kinds)], sig, rng.uniform(0.0, 2.5), i))
    seen = {"start-up": 0, "run": 0}
    for batch in range(0, len(runs), 4):  # four at a time: two cores
        started = []
        for kind, sig, delay, i in runs[batch:batch + 4]:
            tmp = tmp_path / f"tmp{i}"
            tmp.mkdir()
            out = tmp_path / f"run{i}" / "r.csv"
            proc = _start(kind, slow_c, out, tmp)
            started.append((kind, sig, delay, proc, out, tmp))
        try:
            for kind, sig, delay, proc, out, tmp in started:
                assert faulty.wait_for(lambda: faulty.handles_sigterm(proc.pid)
                                       or proc.poll() is not None)
                time.sleep(delay)
                assert proc.poll() is None, f"{kind}: the run ended before the signal"
                os.kill(proc.pid, sig)
                seen[_check(kind, sig, proc, time.monotonic(), out, tmp)] += 1
        finally:  # a failed check leaves no hour-long run behind
            for *_, proc, _, _ in started:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    assert seen["start-up"] and seen["run"], seen  # both places were hit


def test_a_signal_swallowed_by_an_fmu_still_stops_the_run(tmp_path):
    """A signal whose exception an FMU's own code took (as PythonFMU's wrapper does
    with any exception) stops the run at the next block of steps."""
    from cosim import interrupts

    with interrupts.handling():
        try:
            signal.raise_signal(signal.SIGTERM)
        except interrupts.Interrupted:
            pass  # swallowed, as an FMU would
        with pytest.raises(interrupts.Interrupted) as info:
            interrupts.check()
    assert info.value.signal_name == "SIGTERM" and info.value.exit_status == 143


def test_a_signal_in_the_clean_up_is_raised_after_it(tmp_path):
    from cosim import interrupts

    done = []
    with interrupts.handling():
        with pytest.raises(interrupts.Interrupted):
            with interrupts.deferred():
                signal.raise_signal(signal.SIGINT)   # noted, not raised here
                done.append("clean-up finished")
    assert done == ["clean-up finished"]


def test_an_fmu_error_after_a_signal_is_the_signals():
    from cosim import interrupts
    from cosim.errors import SimulationError

    with interrupts.handling():
        try:
            signal.raise_signal(signal.SIGINT)
        except interrupts.Interrupted:
            pass
        blamed = interrupts.attribute(SimulationError("component 'car': fmi2DoStep returned fatal"))
    assert isinstance(blamed, interrupts.Interrupted) and blamed.signal_name == "SIGINT"
    assert interrupts.attribute(SimulationError("x")).args == ("x",)  # none received now


def test_a_run_of_more_than_1e8_steps_says_how_many_before_it_starts(tmp_path):
    d = tmp_path / "fmus"
    ssd = faulty.system(tmp_path / "s.ssd", faulty.fmus(d))
    proc = faulty.cosim_run(ssd, "--stop", "2e5", "--step", "1e-3", "--out", "r.csv",
                            cwd=tmp_path)
    first = proc.stderr.readline()
    assert first.startswith("cosim: warning: system 's': 200,000,000 steps of 0.001 s to "
                            "t = 200000 s, more than 1e+08"), first
    assert faulty.wait_for(lambda: (tmp_path / "r.json").is_file())
    proc.send_signal(signal.SIGINT)
    code, _, err = faulty.finished(proc)
    assert code == 130 and err.strip().splitlines()[-1].startswith("cosim: interrupted by SIGINT")


#: A PythonFMU unit that signals its own process inside its constructor (that is, inside
#: fmi2Instantiate), then notes that the constructor ran to its end.
SIGNAL_IN_CONSTRUCTOR = '''
import os, signal
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class SignalInit(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        if kwargs.get("instance_name") != "dummyInstance":  # not while being built
            os.kill(os.getpid(), signal.SIGINT)
            total = sum(range(100000))  # bytecode to run after the signal
            with open(os.environ["SIGNAL_INIT_NOTE"], "a") as f:
                f.write(f"{kwargs['instance_name']} {total}\\n")

    def do_step(self, t, h):
        self.y = t + h
        return True
'''


def test_a_signal_inside_an_fmus_instantiation_is_raised_after_it(tmp_path):
    """The instantiation under way completes (PythonFMU's constructor is not cut short,
    its error path never taken because of a signal), then the run ends interrupted
    before the next one, nothing written, no temporary directory left."""
    import subprocess
    import sys

    script = tmp_path / "signalinit.py"
    script.write_text(SIGNAL_IN_CONSTRUCTOR)
    subprocess.run([str(Path(sys.executable).with_name("pythonfmu")), "build", "-f",
                    str(script), "-d", str(tmp_path)], check=True, capture_output=True,
                   cwd=tmp_path, timeout=300)
    import cosim

    s = cosim.System("s", stop_time=1.0, step=0.01)
    for name in ("a", "b"):
        s.add_component(name, str(tmp_path / "SignalInit.fmu"))
    ssd = cosim.save(s, tmp_path / "s.ssd")
    note, tmp = tmp_path / "note.txt", tmp_path / "tmp"
    tmp.mkdir()
    proc = faulty.cosim_run(ssd, "--stop", 1, "--step", 0.01, "--out", tmp_path / "r.csv",
                            env_extra={"SIGNAL_INIT_NOTE": str(note), "TMPDIR": str(tmp),
                                       "COSIM_CACHE": str(tmp_path / "cache")})
    code, _, err = faulty.finished(proc)
    assert code == 130, err
    assert err.strip().splitlines()[-1].startswith("cosim: interrupted by SIGINT"), err
    assert "Traceback" not in err and "error" not in err, err
    # a's constructor ran to its end; the signal was raised then, before b was made
    assert note.read_text().split() == ["a", "4999950000"]
    assert not (tmp_path / "r.csv").exists() and list(tmp.iterdir()) == []


def test_a_signal_while_the_masters_c_library_compiles_leaves_no_compiler_files(
        tmp_path, monkeypatch):
    """The compiler (here a script that writes a temporary file and starts a child of
    its own, as gcc's driver starts collect2) is terminated with its process group,
    and its temporary directory goes: the user's TMPDIR is as it was."""
    import tempfile
    import threading

    from cosim import clib, interrupts

    user_tmp, notes = tmp_path / "tmp", tmp_path / "notes"
    user_tmp.mkdir(), notes.mkdir()
    cc = tmp_path / "cc"
    cc.write_text("#!/bin/sh\n"
                  f"echo x > \"$TMPDIR/cc1234.cdtor.c\"\nsleep 60 &\necho $! > {notes}/child\n"
                  f"touch {notes}/ready\nwait\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.setattr(tempfile, "tempdir", str(user_tmp))
    source = tmp_path / "x.c"
    source.write_text("int x;\n")

    def signal_when_ready():
        faulty.wait_for(lambda: (notes / "ready").exists())
        os.kill(os.getpid(), signal.SIGINT)
    with interrupts.handling():
        threading.Thread(target=signal_when_ready, daemon=True).start()
        with pytest.raises(interrupts.Interrupted):
            clib._compile(tmp_path / "x.so", source)
    child = int((notes / "child").read_text())
    assert faulty.wait_for(lambda: not Path(f"/proc/{child}").exists()
                           or "Z" in Path(f"/proc/{child}/stat").read_text().split()[2],
                           timeout=10)
    assert list(user_tmp.iterdir()) == []

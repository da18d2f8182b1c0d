"""Timing helpers: medians of repeated runs, timed subprocesses, a timing slave.

The timing slave is the master's :class:`cosim.slave.FmpySlave` with every FMI entry
point wrapped in ``perf_counter`` accumulation. It is put in place only inside a
benchmark worker process (:func:`instrument_master`), so the normal hot path carries no
instrumentation at all.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def median(values):
    """Median of a non-empty sequence of numbers."""
    return statistics.median(list(values))


@dataclass
class FmiClock:
    """Accumulated time (s) and count of FMI calls, by call name, plus the step window.

    ``first_step``/``last_step`` are ``perf_counter`` readings at the entry of the first
    ``fmi2DoStep`` and the exit of the last one: the stepping phase without set-up.
    """

    seconds: dict = field(default_factory=dict)
    calls: dict = field(default_factory=dict)
    first_step: float | None = None
    last_step: float | None = None

    def add(self, name, dt):
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        self.calls[name] = self.calls.get(name, 0) + 1

    @property
    def total(self) -> float:
        """All time spent inside FMI calls, s."""
        return sum(self.seconds.values())

    def stepping(self, names=("fmi2DoStep", "fmi2GetReal", "fmi2SetReal",
                              "fmi2GetInteger", "fmi2SetInteger",
                              "fmi2GetBoolean", "fmi2SetBoolean")) -> float:
        """Time inside the per-step FMI calls (not instantiation/initialization), s."""
        return sum(self.seconds.get(n, 0.0) for n in names)


def _timed(clock, name, fn):
    """``fn`` wrapped so that each call adds its duration to ``clock[name]``."""
    pc = time.perf_counter

    def wrapper(*args):
        t0 = pc()
        try:
            return fn(*args)
        finally:
            clock.add(name, pc() - t0)
    return wrapper


def timing_slave_class(clock):
    """A subclass of the master's FmpySlave whose FMI calls all report to ``clock``."""
    from cosim.slave import FmpySlave

    class TimingSlave(FmpySlave):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._get = {t: _timed(clock, f"fmi2Get{'Integer' if t == 'Enumeration' else t}", f)
                         for t, f in self._get.items()}
            self._set = {t: _timed(clock, f"fmi2Set{'Integer' if t == 'Enumeration' else t}", f)
                         for t, f in self._set.items()}
            raw = self._do_step
            pc = time.perf_counter

            def do_step(c, t, h, flag):
                t0 = pc()
                if clock.first_step is None:
                    clock.first_step = t0
                status = raw(c, t, h, flag)
                t1 = pc()
                clock.add("fmi2DoStep", t1 - t0)
                clock.last_step = t1
                return status
            self._do_step = do_step

    for method, name in (("instantiate", "fmi2Instantiate"),
                         ("setup_experiment", "fmi2SetupExperiment"),
                         ("enter_initialization_mode", "fmi2EnterInitializationMode"),
                         ("exit_initialization_mode", "fmi2ExitInitializationMode"),
                         ("terminate", "fmi2Terminate"), ("free", "fmi2FreeInstance"),
                         ("set_string", "fmi2SetString"), ("get_string", "fmi2GetString")):
        base = getattr(FmpySlave, method)
        setattr(TimingSlave, method,
                (lambda base, name: lambda self, *a: _timed(clock, name, base)(self, *a))(base, name))
    return TimingSlave


def instrument_master(clock):
    """Make the master create timing slaves from now on (benchmark workers only)."""
    import cosim.slave

    cosim.slave.FmpySlave = timing_slave_class(clock)


def run_process(cmd, *, timeout=600, cwd=ROOT, env=None):
    """Run ``cmd``; return ``(wall s, cpu s, parsed last JSON line of stdout or None)``.

    The wall time covers the whole process: interpreter start-up, imports, FMU loading.
    The CPU time (user + system of the child, from ``wait4``) is what the process itself
    used, less sensitive than the wall time to other load on the machine. A failure
    raises ``RuntimeError`` with the last lines of stderr.
    """
    import os
    import tempfile

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=out, stderr=err, text=True, env=env)
        deadline = t0 + timeout
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                proc.kill()
                raise RuntimeError(f"{' '.join(map(str, cmd[:4]))} ... timed out after {timeout} s")
            time.sleep(0.002)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        stdout, stderr = out.read(), err.read()
    if proc.returncode != 0:
        tail = "\n".join((stderr or stdout).strip().splitlines()[-6:])
        raise RuntimeError(f"{' '.join(map(str, cmd[:4]))} ... failed ({proc.returncode}): {tail}")
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    return wall, usage.ru_utime + usage.ru_stime, (json.loads(lines[-1]) if lines else None)


def python_cmd(module, *args):
    """The command line running ``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *map(str, args)]

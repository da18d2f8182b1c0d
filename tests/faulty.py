"""Systems of the kit's Faulty FMU (tests/cfmu/faulty.c) for the reliability tests, and
``cosim run`` in a child process, watched.

:func:`system` writes an .ssd of one Faulty component (``trouble``) fed by a kit Block
(``source``, its ramp into ``trouble.u``) with the Faulty's parameters; the run's rows
are then known in closed form: ``time``, ``source.ramp`` = t, ``trouble.y`` = t and
``trouble.echo`` = the ramp as the master held it. :func:`cosim_run` starts ``cosim
run`` (``python -m cosim``) and returns the running process; :func:`finished` waits.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests import cfmu
from tests.fresh import ROOT


def fmus(directory) -> dict:
    """The Faulty and Block FMUs, built into ``directory``."""
    directory = Path(directory)
    return {name: cfmu.build(name, directory) for name in ("Faulty", "Block")}


def system(path, built: dict, *, isolate=False, stop=1.0, step=1e-3, **faulty) -> Path:
    """An .ssd at ``path``: ``source`` (Block) -> ``trouble`` (Faulty, ``faulty``
    parameters; ``isolate``: the SSD annotation that runs it in a process of its own)."""
    import cosim

    s = cosim.System(Path(path).stem, stop_time=stop, step=step)
    s.add_component("source", str(built["Block"]), parameters={"u": 1.0})
    s.add_component("trouble", str(built["Faulty"]), parameters=faulty, isolate=isolate)
    s.connect("source.ramp", "trouble.u")
    return cosim.save(s, path)


def env(**extra) -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", **extra)


def cosim_run(*args, cwd=None, env_extra=None, **popen):
    """``cosim run ARGS...`` started in a child interpreter (not waited for)."""
    return subprocess.Popen([sys.executable, "-m", "cosim", "run", *map(str, args)],
                            cwd=cwd or ROOT, env=env(**(env_extra or {})),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)


def finished(proc, timeout=120) -> tuple[int, str, str]:
    """``(exit status, stdout, stderr)`` of a process started by :func:`cosim_run`."""
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def sidecar(csv) -> dict:
    """The JSON sidecar of ``csv``, parsed strictly (no NaN or Infinity tokens)."""
    def refuse(token):
        raise ValueError(f"non-JSON token {token}")
    return json.loads(Path(csv).with_suffix(".json").read_text(), parse_constant=refuse)


def rows(csv) -> list[list[float]]:
    """The data rows of a run's CSV, every one whole (as many fields as the header)."""
    lines = Path(csv).read_text().splitlines()
    width = len(lines[0].split(","))
    out = []
    for line in lines[1:]:
        fields = line.split(",")
        assert len(fields) == width, f"a malformed row in {csv}: {line!r}"
        out.append([float(v) for v in fields])
    return out


def wait_for(predicate, timeout=60.0, every=0.02):
    """Poll ``predicate()`` until it is true; False after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(every)
    return False


def handles_sigterm(pid: int) -> bool:
    """The process has put its SIGTERM handler in place (/proc: SigCgt), i.e. cosim's
    main() runs: before that, the interpreter itself is starting."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        return False
    return False

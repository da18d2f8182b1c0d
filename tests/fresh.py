"""Run a function in a fresh Python interpreter.

FMUs built with PythonFMU share one interpreter and ``sys.modules`` with their host, and
an FMU loaded in the process that built it would see the source copy of its modules. The
tests therefore run every FMU in a new process: ``run_fresh("tests.tasks:simulate", ...)``
imports the named function in a child interpreter, calls it with the (picklable)
arguments and returns its (picklable) result. A failure in the child re-raises here with
the child's traceback in the message.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = r"""
import importlib, pickle, sys, traceback
src, dst = sys.argv[1], sys.argv[2]
with open(src, "rb") as f:
    target, args, kwargs = pickle.load(f)
mod, _, name = target.partition(":")
try:
    result = (True, getattr(importlib.import_module(mod), name)(*args, **kwargs))
except BaseException:
    result = (False, traceback.format_exc())
with open(dst, "wb") as f:
    pickle.dump(result, f)
"""


class FreshProcessError(RuntimeError):
    """The function raised in the child process."""


def run_fresh(target: str, *args, timeout: float = 300, env: dict | None = None, **kwargs):
    """Call ``module:function`` with ``args``/``kwargs`` in a new interpreter."""
    with tempfile.TemporaryDirectory(prefix="fresh_") as tmp:
        src, dst = Path(tmp) / "in.pkl", Path(tmp) / "out.pkl"
        src.write_bytes(pickle.dumps((target, args, kwargs)))
        child_env = dict(os.environ)
        child_env["PYTHONPATH"] = os.pathsep.join(
            [str(ROOT), child_env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        if env:
            child_env.update(env)
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(src), str(dst)],
                              cwd=str(ROOT), env=child_env, capture_output=True,
                              text=True, timeout=timeout)
        if not dst.exists():
            raise FreshProcessError(
                f"child for {target} died (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
        ok, value = pickle.loads(dst.read_bytes())
        if not ok:
            raise FreshProcessError(f"{target} raised in the child:\n{value}")
        return value

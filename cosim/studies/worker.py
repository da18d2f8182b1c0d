"""What runs in a Dask worker: the study's system, kept per worker, and one case.

The client ships the system as an ``.ssp`` archive (the FMUs inside) in a worker
plugin (:class:`StudyPlugin`): the scheduler hands a registered plugin to every
worker, also to one that joins or is restarted later, so no shared file system is
assumed. The plugin writes the archive into the worker's temporary directory once,
with the study's own KPI modules beside it, and keeps the loaded system, the KPI
callables and the system's instantiated FMUs (a :class:`cosim.api.Simulator`: each
case after the first is an ``fmi2Reset`` and a new initialization, not a new load);
:func:`run_case` runs one case with them and returns its row.

Workers run one thread per process (PythonFMU FMUs share their host's interpreter,
and an FMU that crashes takes its process with it: the nanny starts a new one, and
the scheduler gives the case to another worker or, the second time, reports it as
killed; the client records it failed).
"""
from __future__ import annotations

import importlib
import os
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

from distributed import WorkerPlugin

#: the prefix of the topic of the events a task sends when it starts (the client's
#: "running" count and its per-task timeout read them)
TOPIC = "cosim-study"


def load_callable(spec: str):
    """The object named ``module:function``."""
    mod, _, name = spec.partition(":")
    obj = importlib.import_module(mod)
    for part in name.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"{spec} is not callable")
    return obj


def kpi_values(kpis, callables, run) -> dict:
    """``{"kpi.NAME": float}`` of every KPI over ``run`` (a :class:`cosim.Results`);
    a KPI that raises or returns no number raises ``ValueError`` naming it."""
    out = {}
    for name, kpi in kpis.items():
        try:
            value = callables[name](run, **kpi.args)
        except Exception as exc:
            raise ValueError(f"kpi {name} ({kpi.function}): {type(exc).__name__}: "
                             f"{' '.join(str(exc).split())}") from None
        try:
            out[f"kpi.{name}"] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"kpi {name} ({kpi.function}): returned {value!r}, "
                             "not a number") from None
    return out


class StudyPlugin(WorkerPlugin):
    """A Dask worker plugin holding a study's system and run settings.

    Parameters
    ----------
    name : str
        The plugin's name (one per study and system).
    archive : bytes
        The system as an ``.ssp`` archive.
    modules : dict
        ``{file name: source bytes}`` of the KPI modules shipped with the study.
    settings : dict
        ``params`` (those of every case), ``stop``, ``step``, ``algorithm``,
        ``record``, ``kpis``, ``traces``.
    """

    def __init__(self, name: str, archive: bytes, modules: dict, settings: dict):
        self.name, self.archive, self.modules, self.settings = name, archive, modules, settings
        self.dir = None
        self._system = None
        self._callables = None
        self._simulator = None

    def setup(self, worker=None):
        self.dir = Path(tempfile.mkdtemp(prefix="cosim-study-"))
        (self.dir / "system.ssp").write_bytes(self.archive)
        if self.modules:
            mods = self.dir / "modules"
            mods.mkdir()
            for fname, source in self.modules.items():
                (mods / fname).write_bytes(source)
            sys.path.insert(0, str(mods))
        # the worker's start-up (imports, the system's model descriptions, the KPIs)
        # before its first case, so that a case's time and timeout are its own
        try:
            self.simulator()
            self.callables()
        except Exception:  # noqa: BLE001,S110 - the first case reports it, by name
            pass

    def teardown(self, worker=None):
        if self._simulator is not None:
            self._simulator.close()
        if self.dir is not None:
            mods = str(self.dir / "modules")
            if mods in sys.path:
                sys.path.remove(mods)
            shutil.rmtree(self.dir, ignore_errors=True)

    def system(self):
        if self._system is None:
            import cosim

            self._system = cosim.load(self.dir / "system.ssp")
        return self._system

    def simulator(self):
        """The worker's instances of the system's FMUs, kept from case to case."""
        if self._simulator is None:
            from cosim.api import Simulator

            s = self.settings
            self._simulator = Simulator(self.system(), stop=s["stop"], step=s["step"],
                                        record=s["record"], algorithm=s["algorithm"])
        return self._simulator

    def callables(self):
        if self._callables is None:
            self._callables = {n: load_callable(k.function)
                               for n, k in self.settings["kpis"].items()}
        return self._callables

    def run(self, case: int, params: dict) -> dict:
        """One case: its row (``status``, ``error``, ``wall_s``, KPIs) and, with
        traces kept, its time series as ``_traces`` (data, units, sidecar)."""
        from cosim.errors import CosimError

        s = self.settings
        row = {"case": case, "status": "done", "error": None}
        t0 = time.perf_counter()
        try:
            res = self.simulator().run({**s["params"], **params})
            row.update(kpi_values(s["kpis"], self.callables(), res))
            if s["traces"]:
                ended = "terminated" if res.meta.get("terminated_by") else "completed"
                row["_traces"] = (res.data, dict(res.units), {**res.meta, "status": ended})
        except (CosimError, ValueError) as exc:
            row.update(status="failed", error=" ".join(str(exc).split()) or type(exc).__name__)
        except Exception as exc:  # a bug below us: the case fails, the study goes on
            where = traceback.extract_tb(exc.__traceback__)[-1]
            row.update(status="failed", error=f"{type(exc).__name__}: {exc} "
                       f"({Path(where.filename).name}:{where.lineno})")
        row["wall_s"] = time.perf_counter() - t0
        return row


def run_case(plugin_name: str, case: int, params: dict) -> dict:
    """One case of the study whose plugin is ``plugin_name``: its row."""
    from distributed import get_worker

    return get_worker().plugins[plugin_name].run(case, params)


def run_task(topic: str, key, fn, *args):
    """A task of :class:`~cosim.studies.engine.TaskPool` on a Dask worker: tells the
    client it started (a Dask event on ``topic``: its running count and timeout read
    them), then ``fn(*args)``."""
    from distributed import get_worker

    worker = get_worker()
    worker.log_event(topic, {"key": key, "worker": worker.address, "pid": os.getpid()})
    return fn(*args)

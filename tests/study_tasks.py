"""Helpers of the study tests: the reference a study's rows are checked against (one
``cosim.simulate`` per case in a fresh interpreter, the KPIs computed there), and
the KPI module a test study ships beside its file."""
import numpy as np

#: written beside a test study as ``casekpis.py``: shipped to the workers with it
CASE_KPIS = '''
import os, time
from models.metrics import kpi_rms

def misbehave(run, column):
    """RMS of column; by the case's car.Ms: 1111 kills the worker, 2222 hangs."""
    ms = run.meta["overrides"].get("car.Ms")
    if ms == 1111.0:
        os._exit(3)
    if ms == 2222.0:
        time.sleep(600)
    return kpi_rms(run, column)
'''


def reference(system, stop, cases, kpis):
    """Each case's KPIs and samples from plain ``cosim.simulate`` in this process:
    ``[(kpis, {column: array})]``; ``kpis`` is ``{name: (module:function, args)}``."""
    import cosim
    from cosim.studies.worker import load_callable

    out = []
    for params in cases:
        res = cosim.simulate(system, stop=stop, params=params)
        values = {n: float(load_callable(f)(res, **args)) for n, (f, args) in kpis.items()}
        out.append((values, {n: np.array(res.data[n]) for n in res.data.dtype.names}))
    return out


def warm_and_fresh(system, stop, cases):
    """Each case run on one :class:`cosim.api.Simulator` (a failing case among them),
    and each as a fresh :func:`cosim.simulate`: ``[(warm bytes or error, fresh bytes or
    error)]`` and how many runs the simulator's last instances made."""
    import cosim
    from cosim.api import Simulator

    def attempt(fn):
        try:
            return fn().data.tobytes()
        except cosim.CosimError as exc:
            return str(exc)

    with Simulator(system, stop=stop) as sim:
        warm = [attempt(lambda p=p: sim.run(p)) for p in cases]
        runs = sim.runs
    fresh = [attempt(lambda p=p: cosim.simulate(system, stop=stop, params=p)) for p in cases]
    return list(zip(warm, fresh)), runs

"""Runs of the master over test FMUs, each called in a fresh interpreter (tests/fresh.py).

Every function takes plain arguments (FMU paths as str) and returns plain data, so that
the FMUs load only in the child process.
"""
from __future__ import annotations

import warnings
from fractions import Fraction

import cosim
import cosim.ssp
from cosim import System
from cosim.errors import CosimError


def _columns(res):
    return {name: res[name].copy() for name in res.columns}


def chain(fmu, algorithm, stop, step, gain=2.0):
    """``src.ramp (= t) -> gain.u``, ``gain.y (= gain·u) -> integ.u``; ``integ.x = ∫u``."""
    s = System("chain")
    s.add_component("src", fmu)
    s.add_component("gain", fmu, parameters={"a": gain})
    s.add_component("integ", fmu)
    s.connect("src.ramp", "gain.u")
    s.connect("gain.y", "integ.u")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(s, stop=stop, step=step, algorithm=algorithm,
                             record=["src.ramp", "gain.y", "integ.u", "integ.x",
                                     "integ.n_steps", "integ.last_h", "gain.positive"])
    return _columns(res)


def loop(fmu, a, b, c, d, max_iter=100, algorithm="gauss-seidel"):
    """Two feedthrough blocks in a loop: ``y1 = a·u1 + b``, ``y2 = c·u2 + d``, u1 = y2, u2 = y1.

    Returns the recorded columns, or ``("error", message)`` for a CosimError.
    """
    s = System("loop")
    s.add_component("g1", fmu, parameters={"a": a, "b": b})
    s.add_component("g2", fmu, parameters={"a": c, "b": d})
    s.connect("g1.y", "g2.u")
    s.connect("g2.y", "g1.u")
    try:
        res = cosim.simulate(s, stop=0.01, step=0.005, max_iter=max_iter, algorithm=algorithm,
                             record=["g1.y", "g2.y", "g1.u"])
    except CosimError as exc:
        return ("error", str(exc))
    return _columns(res)


def multirate(fmu, stop, step):
    """A slow (rate 4), a base-rate and two fast (rate 1/4) components.

    ``fast_src.ramp -> fast_int.u`` (both fast: they exchange at every sub-step);
    ``fast_src.ramp -> slow.u`` and ``fast_src.ramp -> base.u`` (held between their steps).
    """
    s = System("multirate")
    s.add_component("slow", fmu, rate=4)
    s.add_component("base", fmu)
    s.add_component("fast_src", fmu, rate=Fraction(1, 4))
    s.add_component("fast_int", fmu, rate=Fraction(1, 4))
    for dst in ("fast_int", "slow", "base"):
        s.connect("fast_src.ramp", f"{dst}.u")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(s, stop=stop, step=step,
                             record=[f"{c}.{v}" for c in ("slow", "base", "fast_src", "fast_int")
                                     for v in ("n_steps", "last_h", "x")])
    return _columns(res)


def failing(fmu, csv, fail_at, stop, step):
    """A chain whose integrator fails at ``fail_at``; returns the error and the CSV text."""
    s = System("failing")
    s.add_component("src", fmu)
    s.add_component("integ", fmu, parameters={"fail_at": fail_at})
    s.connect("src.ramp", "integ.u")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cosim.simulate(s, stop=stop, step=step, out=csv, record=["src.ramp", "integ.x"])
    except CosimError as exc:
        return exc.__class__.__name__, str(exc)
    return None, None


def write_system(fmu, path, kind="chain", stop=0.01, step=0.001, fail_at=None, bind=None):
    """Write a test system to ``path`` (.ssd) for the command-line tests; ``bind``: more
    bindings of ``gain``."""
    s = System(kind)
    s.stop_time, s.step = stop, step
    s.add_component("src", fmu)
    params = {"a": 2.0} if fail_at is None else {"a": 2.0, "fail_at": fail_at}
    params.update(bind or {})
    s.add_component("gain", fmu, parameters=params)
    if kind == "chain":
        s.connect("src.ramp", "gain.u")
    elif kind == "out_to_out":
        s.connect("src.ramp", "gain.y")
    return str(cosim.ssp.write(s, path))


def example(ssd, stop, step, params=None, record=None):
    """Run an example system with overrides; return the recorded columns."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(ssd, stop=stop, step=step, params=params, record=record)
    return _columns(res)


def example_steps(ssd, stop, steps, params=None, record=None):
    """:func:`example` at several steps in one process (the same FMUs, freshly loaded)."""
    return [example(ssd, stop, h, params, record) for h in steps]


def rerun(ssd, stop, overrides):
    """Runs of one system with the same instantiated slaves, each after a reset:
    with ``overrides``, without, with them again; then the same two as fresh runs
    of :func:`cosim.simulate`. Returns each run's bytes (``data.tobytes()``: bit for
    bit, NaN included), the columns, and which executor ran."""
    import copy

    from cosim.resolve import resolve
    from cosim.algorithm import FixedStepAlgorithm
    from cosim.api import _apply_params, _Slaves
    from cosim.execution import Execution
    from cosim.observers import MemoryRecorder

    base = cosim.load(ssd)
    resolve(base).raise_if_errors()
    varied = copy.deepcopy(base)
    _apply_params(varied, overrides)
    report = resolve(varied)
    models = report.models

    def parameters(system):
        return {name: dict(c.parameters) for name, c in system.components.items()}

    warm = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with _Slaves(varied, models) as slaves:
            alg = FixedStepAlgorithm(slaves, models, report.connections, base.step,
                                     rates={n: c.rate for n, c in base.components.items()})
            for k, system in enumerate((varied, base, varied)):
                if k:
                    alg.reset()
                memory = MemoryRecorder()
                Execution(alg, [memory], free_slaves=False).run(base.start_time, stop,
                                                               parameters(system))
                warm.append(memory.data.tobytes())
        fresh = [cosim.simulate(ssd, stop=stop, params=p) for p in (overrides, None)]
    return {"warm": warm, "fresh": [r.data.tobytes() for r in fresh],
            "columns": fresh[0].columns, "executor": alg.executor.kind,
            "rows": len(fresh[0].data)}

"""Tasks of ``tests/test_benchmarks.py`` that load FMUs: each runs in a fresh interpreter."""
from __future__ import annotations

import numpy as np


def minimal_vs_master(path, stop):
    """Both masters on ``path``: ``{column: max |difference|}`` and the row counts."""
    import cosim
    from benchmarks.minimal_loop import MinimalLoop

    loop = MinimalLoop(path)
    rows = loop.run(stop)
    loop.free()
    res = cosim.simulate(path, stop=stop)
    cols = [f"{c}.{v}" for c, v in loop.record]
    diff = {c: float(np.max(np.abs(rows[:, i + 1] - res[c]))) for i, c in enumerate(cols)}
    scale = {c: float(np.max(np.abs(res[c]))) for c in cols}
    return diff, scale, len(rows), len(res.data), float(rows[-1, 0])


def master_columns(path, stop, columns):
    """``{column: array}`` of a master run (``time`` included)."""
    import cosim

    res = cosim.simulate(path, stop=stop, record=columns)
    return {c: np.array(res[c]) for c in ["time", *columns]}


def instrumented(path, stop):
    """The timing worker's report of an instrumented master run."""
    from benchmarks.worker import run_master

    return run_master(path, stop, instrument=True)

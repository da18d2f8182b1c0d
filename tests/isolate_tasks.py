"""Runs of our PythonFMU units with and without isolation, in a fresh interpreter (the
in-process run loads them into it): see tests/test_isolate.py."""
from __future__ import annotations

import numpy as np


def compare_isolated(ssd: str, stop: float) -> dict:
    """For each algorithm: whether the run with every FMU isolated equals, to the last
    bit, the run in this process."""
    import cosim

    out = {}
    for algorithm in ("gauss-seidel", "jacobi"):
        here = cosim.simulate(ssd, stop=stop, algorithm=algorithm)
        apart = cosim.simulate(ssd, stop=stop, algorithm=algorithm, isolate="all")
        out[algorithm] = (here.columns == apart.columns and all(
            np.array_equal(here[c], apart[c]) for c in here.columns))
    return out

"""The cases of a study: a full grid, crossed with a sampled design.

A sampled design draws ``n`` points of the unit cube [0, 1)^d, by Latin hypercube,
Sobol or Halton (:mod:`scipy.stats.qmc`) or plain Monte Carlo (NumPy's generator),
and maps each coordinate through its factor's inverse CDF (a range, log range,
integer range, list of values, or any scipy.stats distribution:
:meth:`cosim.studies.spec.Factor.from_unit`). The grid is the cartesian product of
its lists, the first key varying slowest; every grid point gets the same ``n``
sample points (common random numbers: a difference between two grid points is not
a difference of seeds). Case ``k`` is the ``k``-th of that order, so a case's id is
stable for a given study file.
"""
from __future__ import annotations

import inspect
import itertools

import numpy as np


def unit_points(method: str, n: int, d: int, seed: int | None, scramble: bool = True):
    """``n`` points of [0, 1)^d, shape (n, d), as scipy.stats.qmc or NumPy draws them."""
    if method == "random":
        return np.random.default_rng(seed).random((n, d))
    from scipy.stats import qmc

    engine = {"lhs": qmc.LatinHypercube, "sobol": qmc.Sobol, "halton": qmc.Halton}[method]
    kwargs = {"scramble": scramble}
    # scipy >= 1.15 names the generator rng=; older ones seed=
    kwargs["rng" if "rng" in inspect.signature(engine).parameters else "seed"] = seed
    return engine(d=d, **kwargs).random(n)


def sample_rows(sample) -> list[dict]:
    """The sampled part: one ``{name: value}`` per point."""
    if sample is None:
        return [{}]
    u = unit_points(sample.method, sample.n, len(sample.factors), sample.seed, sample.scramble)
    columns = [f.from_unit(u[:, j]) for j, f in enumerate(sample.factors)]
    return [{f.name: col[i] for f, col in zip(sample.factors, columns)}
            for i in range(sample.n)]


def grid_rows(grid: dict) -> list[dict]:
    """The full factorial of ``{name: [values]}``, the first name varying slowest."""
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*grid.values())]


def cases(study) -> list[dict]:
    """Every case of a grid/sample study, in case-id order (an optimisation makes its
    cases as it goes: :mod:`cosim.studies.optimize`)."""
    samples = sample_rows(study.sample)
    return [{**g, **s} for g in grid_rows(study.grid) for s in samples]

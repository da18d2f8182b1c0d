"""The figure of a study (``--plot``): the study's own, or a generic one.

A study file may name its figure, ``plot = "module:function"``, called as
``function(table, info, path)`` with the results table (pyarrow), its
``pneusim.study`` metadata and the PNG to write; the examples' figures are such
functions (examples/studies/figures.py). Without one: with two objectives or more,
the cases in the plane of the first two with their Pareto front; else each KPI
against the first case parameter.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..figures import save
from ..view.study import pareto


def column(table, name) -> np.ndarray:
    """A numeric column as float64 (None as NaN)."""
    return np.array([np.nan if v is None else float(v) for v in table.column(name).to_pylist()])


def label(info, name) -> str:
    """``kpi.a_w`` -> ``a_w [m/s2]``, from the metadata's units."""
    kind, _, short = name.partition(".")
    unit = ((info.get("kpis" if kind == "kpi" else "params") or {}).get(short) or {}).get("unit")
    return f"{short} [{unit}]" if unit else short


def plot(table, info, path, function: str | None = None) -> Path:
    """Write the study's figure to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    if function:
        from .worker import load_callable

        load_callable(function)(table, info, path)
        return Path(path)
    import matplotlib.pyplot as plt

    done = np.array([s == "done" for s in table.column("status").to_pylist()])
    objectives = info.get("objectives") or []
    kpis = [n for n in table.column_names if n.startswith("kpi.")]
    params = [n for n in table.column_names if n.startswith("param.")]
    title = f"{info.get('name', '')}: {int(done.sum())} cases done, {int((~done).sum())} failed"
    if len(objectives) >= 2:
        fig, ax = plt.subplots(figsize=(6.5, 5))
        names = [f"kpi.{o['kpi']}" for o in objectives[:2]]
        xy = np.column_stack([column(table, n) for n in names])
        xy[~done] = np.nan
        front = pareto(xy, [o["direction"] for o in objectives[:2]])
        ax.plot(xy[:, 0], xy[:, 1], ".", color="0.6", label="cases")
        order = np.argsort(xy[front, 0])
        ax.plot(xy[front, 0][order], xy[front, 1][order], "o-", color="C3", label="Pareto front")
        ax.set_xlabel(label(info, names[0]))
        ax.set_ylabel(label(info, names[1]))
        ax.legend()
        ax.grid(True, alpha=0.3)
        ax.set_title(title, fontsize=9)
    else:
        shown = kpis[:4] or ["wall_s"]
        fig, axes = plt.subplots(len(shown), 1, figsize=(6.5, 2.4 * len(shown) + 0.6),
                                 squeeze=False)
        x = column(table, params[0]) if params else column(table, "case")
        for ax, name in zip(axes[:, 0], shown):
            ax.plot(x[done], column(table, name)[done], "o", ms=4)
            ax.set_ylabel(label(info, name), fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel(label(info, params[0]) if params else "case")
        axes[0, 0].set_title(title, fontsize=9)
    fig.tight_layout()
    save(fig, path)
    return Path(path)

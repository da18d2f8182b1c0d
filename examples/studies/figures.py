"""The figures of the example studies: ``function(table, info, path)`` as a study's
``plot`` key names it (cosim.studies.plot), from the results table only."""
from __future__ import annotations

import numpy as np

from cosim.figures import save
from cosim.view.study import pareto
from models.pneumatic import PneumaticParams

#: the paper's Table I weights of the quarter car's LQR
TABLE_I = {"lqr.rho1": 1e4, "lqr.rho3": 1.5e5}


def _columns(table, *names):
    rows = [r for r in table.to_pylist() if r["status"] == "done"]
    return [np.array([r[n] for r in rows]) for n in names]


def lqr_front(table, info, path):
    """(a) a_w against dynamic tyre load of every case, the Pareto front, Table I."""
    import matplotlib.pyplot as plt

    rho1, rho3, aw, dtl = _columns(table, "param.lqr.rho1", "param.lqr.rho3", "kpi.a_w",
                                   "kpi.dtl")
    front = pareto(np.column_stack([aw, dtl]), ["minimize", "minimize"])
    fig, ax = plt.subplots(figsize=(7, 5))
    sc = ax.scatter(aw, dtl, c=np.log10(rho1), s=14, cmap="viridis", label="cases")
    fig.colorbar(sc, ax=ax, label="log10 rho1 [s^-4]")
    order = np.argsort(aw[front])
    ax.plot(aw[front][order], dtl[front][order], "-o", color="C3", ms=4, label="Pareto front")
    paper = (rho1 == TABLE_I["lqr.rho1"]) & (rho3 == TABLE_I["lqr.rho3"])
    if paper.any():
        ax.plot(aw[paper], dtl[paper], "*", color="k", ms=16, label="Table I (rho1 = 1e4, rho3 = 1.5e5)")
    ax.set_xlabel("a_w, Wk-weighted RMS body acceleration [m/s2]")
    ax.set_ylabel("RMS dynamic tyre load / static load [-]")
    ax.set_title(f"LQR weights, ISO 8608 class C at 60 km/h: {len(aw)} cases, "
                 f"{int(front.sum())} on the front", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, path)


def road_classes(table, info, path):
    """(b) a_w and dynamic tyre load against speed, one line per ISO class: the mean
    over the road profiles and their range."""
    import matplotlib.pyplot as plt

    cls, speed, aw, dtl = _columns(table, "param.road.iso_class", "param.road.speed",
                                   "kpi.a_w", "kpi.dtl")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, y, label in ((axes[0], aw, "a_w [m/s2]"), (axes[1], dtl, "dynamic tyre load [-]")):
        for i, c in enumerate(sorted(set(cls))):
            v = sorted(set(speed[cls == c]))
            m = np.array([y[(cls == c) & (speed == s)] for s in v], dtype=object)
            mean = [np.mean(k) for k in m]
            ax.fill_between(np.array(v) * 3.6, [np.min(k) for k in m], [np.max(k) for k in m],
                            color=f"C{i}", alpha=0.2)
            ax.plot(np.array(v) * 3.6, mean, "o-", color=f"C{i}", label=f"class {c}")
        ax.set_xlabel("speed [km/h]")
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    n = len(set(table.column("param.road.seed").to_pylist()))
    fig.suptitle(f"Quarter car with LQR (ideal actuator): mean and range over {n} road profiles",
                 fontsize=10)
    fig.tight_layout()
    save(fig, path)


def smallest_delivery(m_dot, p_min, threshold):
    """The smallest delivery whose lowest supply pressure stays above ``threshold``,
    interpolated linearly between the two grid points around the crossing; NaN if
    none on the grid holds, the smallest on the grid if all do."""
    order = np.argsort(m_dot)
    m, p = np.asarray(m_dot)[order], np.asarray(p_min)[order] - threshold
    ok = p > 0
    if not ok.any():
        return float("nan")
    i = int(np.argmax(ok))
    if i == 0:
        return float(m[0])
    return float(m[i - 1] + (m[i] - m[i - 1]) * (0 - p[i - 1]) / (p[i] - p[i - 1]))


def reservoir_sizing(table, info, path):
    """(c) the lowest supply pressure against delivery per volume, and the smallest
    delivery that holds the bias pressure per volume."""
    import matplotlib.pyplot as plt

    V, m_dot, p_min = _columns(table, "param.reservoir.V", "param.reservoir.m_dot_compressor",
                               "kpi.p_min")
    pp = PneumaticParams()
    bias = pp.p_atm + pp.p_bias
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    need = []
    for i, v in enumerate(sorted(set(V))):
        k = V == v
        order = np.argsort(m_dot[k])
        axes[0].plot(m_dot[k][order] * 1e3, p_min[k][order] / 1e5, "o-", color=f"C{i}",
                     label=f"V = {v * 1e3:.0f} l")
        need.append(smallest_delivery(m_dot[k], p_min[k], bias))
    axes[0].axhline(bias / 1e5, color="k", ls="--", label="bias pressure (abs)")
    axes[0].set_xlabel("compressor delivery [g/s]")
    axes[0].set_ylabel("lowest supply pressure over 60 s [bar abs]")
    axes[0].legend(fontsize=8)
    axes[1].plot(np.array(sorted(set(V))) * 1e3, np.array(need) * 1e3, "o-")
    axes[1].set_xlabel("reservoir volume [l]")
    axes[1].set_ylabel("smallest delivery holding the bias pressure [g/s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("Pneumatic quarter car, ISO 8608 class C at 60 km/h, 60 s", fontsize=10)
    fig.tight_layout()
    save(fig, path)

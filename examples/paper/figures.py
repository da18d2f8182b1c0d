"""The report's figures (PNG), drawn from co-simulation results only.

Each function takes result dicts (``"time"`` and ``"component.variable"`` arrays) and
writes one file; the captions are in :mod:`examples.paper.report`.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # no display in make demo / CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.units import P_ATM  # noqa: E402

from . import freqresp  # noqa: E402

_COLOURS = {"passive": "tab:gray", "lqr": "tab:blue", "pneumatic": "tab:red"}
_LABELS = {"passive": "passive", "lqr": "LQR, ideal actuator", "pneumatic": "LQR, pneumatic"}


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def frequency_response(path, output, ms, measured, ylabel, title):
    """Figs 3-4: |output / z_r| measured (markers) over the state-space curve (line).

    Parameters
    ----------
    path : Path
        PNG to write.
    output : str
        ``"a_s"`` or ``"defl_tyre"``.
    ms : freqresp.Multisine
    measured : dict
        ``{"passive": {...}, "lqr": {...}}`` from ``analysis.measured_frf``.
    ylabel, title : str
    """
    f = np.geomspace(0.1, 30.0, 600)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for variant, controlled in (("passive", False), ("lqr", True)):
        model = freqresp.model_frf(f, controlled)[output]
        c = _COLOURS[variant]
        ax.loglog(f, np.abs(model), color=c, lw=1.5, label=f"{_LABELS[variant]}: state space")
        ax.loglog(ms.freqs, np.abs(measured[variant][output]), "o", ms=4, mfc="none",
                  color=c, label=f"{_LABELS[variant]}: co-simulation")
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def roll(path, runs, var, title):
    """Figs 5-6: a roll angle (deg) against time for passive / LQR / pneumatic runs.

    Parameters
    ----------
    runs : dict
        Variant (``"passive"``, ``"lqr"``, ``"pneumatic"``) -> results.
    var : str
        ``"car.alpha_s"`` (body) or ``"car.alpha_u"`` (axle).
    """
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    for variant, res in runs.items():
        ax.plot(res["time"], np.degrees(res[var]), color=_COLOURS[variant],
                label=_LABELS[variant])
    first = next(iter(runs.values()))
    ax2.plot(first["time"], first["manoeuvre.a_y"], color="k")
    ax.set_ylabel("roll angle, deg")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax2.set_ylabel("a_y, m/s²")
    ax2.set_xlabel("time, s")
    ax2.grid(True, alpha=0.3)
    return _save(fig, path)


def _pressure_panel(ax, res, title):
    sides = [""] if "controller.p_des" in res else ["_r", "_l"]
    for s, c in zip(sides, ("tab:blue", "tab:green")):
        name = {"": "", "_r": " right", "_l": " left"}[s]
        t = res["time"]
        ax.plot(t, (res[f"controller{s}.p_des"] - P_ATM) / 1e3, color=c, ls="--",
                label=f"desired{name}")
        ax.plot(t, (res[f"actuator{s}.p"] - P_ATM) / 1e3, color=c, label=f"actual{name}")
    ax.set_ylabel("chamber pressure, kPa gauge")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)


def pressure(path, replayed, closed_loop, title):
    """Figs 8-13: desired and actual chamber pressure, replay (paper's method) and loop.

    Parameters
    ----------
    replayed : dict
        Results of the replay system (recorded demand into controller + actuator).
    closed_loop : dict
        Results of the pneumatic vehicle system (actuator in the loop).
    """
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _pressure_panel(a1, replayed, f"{title}: ideal-actuator demand replayed (paper's method)")
    _pressure_panel(a2, closed_loop, f"{title}: pneumatic actuator in the closed loop")
    a2.set_xlabel("time, s")
    return _save(fig, path)

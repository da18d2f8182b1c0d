"""The report's figures (PNG), drawn from co-simulation results only, and their manifest.

Each function takes result dicts (``"time"`` and ``"component.variable"`` arrays) and
draws one figure through a :class:`Recorder`, which keeps every series as it is plotted
and every panel's labels, scales and limits as they are drawn: ``figures.json`` and
``figdata.npz`` (the manifest of docs/viewer.md, from which ``cosim view`` draws the
report's figures interactively) are what the PNGs show, by construction. The captions'
words are in :mod:`examples.paper.report`.
"""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display in make demo / CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.units import P_ATM  # noqa: E402

from . import freqresp  # noqa: E402

_COLOURS = {"passive": "tab:gray", "lqr": "tab:blue", "pneumatic": "tab:red"}
_LABELS = {"passive": "passive", "lqr": "LQR, ideal actuator", "pneumatic": "LQR, pneumatic"}
#: desired, actual and unclipped demand of a chamber: distinct colours and line styles
_SIDES = {"": ("desired", "k", "tab:blue", "tab:purple"),
          "_r": ("right", "k", "tab:blue", "tab:purple"),
          "_l": ("left", "tab:gray", "tab:orange", "tab:pink")}

MANIFEST, ARRAYS = "figures.json", "figdata.npz"


class Recorder:
    """Draws figures and records what they show, for the manifest.

    :meth:`figure` opens a figure, :meth:`plot` draws a series on one of its axes and
    records it, :meth:`save` writes the PNG and records each panel (title, labels,
    scales and limits read back from the axes), :meth:`write` writes the manifest.

    Parameters
    ----------
    out : Path
        Report directory.
    """

    def __init__(self, out):
        self.out = Path(out)
        self.figures, self.arrays = [], {}
        self._series = {}          # id(axes) -> list of series dicts

    def figure(self, nrows=1, ncols=1, **kw):
        """``plt.subplots`` with ``squeeze=False``: (fig, 2-D array of axes)."""
        return plt.subplots(nrows, ncols, squeeze=False, **kw)

    def plot(self, ax, x, y, label, color=None, linestyle="-", **kw):
        """``ax.plot`` of one series, recorded with the colour and style drawn."""
        (line,) = ax.plot(x, y, label=label, color=color, linestyle=linestyle, **kw)
        ls = line.get_linestyle()
        self._series.setdefault(id(ax), []).append({
            "label": label, "x": np.asarray(x, dtype=float), "y": np.asarray(y, dtype=float),
            "color": matplotlib.colors.to_hex(line.get_color()),
            "linestyle": "none" if ls in ("None", "none", "") else ls})
        return line

    def save(self, fig, fid, png, title, caption="", zoom=None, rect=None):
        """Write ``out/png`` and record the figure ``fid`` with its panels (``rect``:
        the part of the figure the panels fill, room left for a legend)."""
        fig.tight_layout(rect=rect)
        fig.savefig(self.out / png, dpi=110)
        panels = []
        for i, ax in enumerate(a for a in fig.axes if id(a) in self._series):
            series = []
            for j, s in enumerate(self._series.pop(id(ax))):
                key = f"{fid}/{i}/{j}"
                self.arrays[f"{key}/x"], self.arrays[f"{key}/y"] = s["x"], s["y"]
                series.append({**{k: s[k] for k in ("label", "color", "linestyle")},
                               "x": f"{key}/x", "y": f"{key}/y"})
            panels.append({"title": ax.get_title(), "xlabel": ax.get_xlabel(),
                           "ylabel": ax.get_ylabel(), "xscale": ax.get_xscale(),
                           "yscale": ax.get_yscale(),
                           "xlim": [float(v) for v in ax.get_xlim()],
                           "ylim": [float(v) for v in ax.get_ylim()], "series": series})
        self.figures.append({"id": fid, "png": png, "title": title, "caption": caption,
                             "panels": panels,
                             "zoom": None if zoom is None else [float(z) for z in zoom]})
        plt.close(fig)
        return self.out / png

    def write(self):
        """Write ``figures.json`` and ``figdata.npz`` beside the PNGs; return the json path."""
        np.savez(self.out / ARRAYS, **self.arrays)
        path = self.out / MANIFEST
        path.write_text(json.dumps({"figures": self.figures}, indent=1))
        return path


def _legend_below(fig, ax, ncol=4):
    """One legend for the figure, under its panels, off the data."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)


def frequency_response(rec, fid, png, output, ms, measured, ylabel, title):
    """Figs 3-4: |output / z_r| measured (markers) over the state-space curve (line),
    and below, the measured over the model minus one at every excited bin up to 30 Hz.

    Parameters
    ----------
    rec : Recorder
    output : str
        ``"a_s"`` or ``"defl_tyre"``.
    ms : freqresp.Multisine
    measured : dict
        ``{"passive": {...}, "lqr": {...}}`` from ``analysis.measured_frf``.

    Returns
    -------
    dict
        Variant -> (largest |measured / model − 1|, its frequency in Hz).
    """
    f = np.geomspace(0.1, 30.0, 600)
    fig, axes = rec.figure(2, 1, figsize=(7, 6), sharex=True,
                           gridspec_kw={"height_ratios": [3, 2]})
    ax, dax = axes[:, 0]
    worst = {}
    for variant, controlled in (("passive", False), ("lqr", True)):
        c = _COLOURS[variant]
        rec.plot(ax, f, np.abs(freqresp.model_frf(f, controlled)[output]), color=c,
                 label=f"{_LABELS[variant]}: state space", lw=1.5)
        got = np.abs(measured[variant][output])
        rec.plot(ax, ms.freqs, got, color=c, linestyle="none", marker="o", ms=4, mfc="none",
                 label=f"{_LABELS[variant]}: co-simulation")
        diff = 100 * (got / np.abs(freqresp.model_frf(ms.freqs, controlled)[output]) - 1)
        rec.plot(dax, ms.freqs, diff, color=c, marker="o", ms=3, label=_LABELS[variant])
        i = int(np.argmax(np.abs(diff)))
        worst[variant] = (float(diff[i]) / 100, float(ms.freqs[i]))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    dax.axhline(0.0, color="k", lw=0.5)
    dax.set_xlabel("frequency, Hz")
    dax.set_ylabel("co-simulation / model − 1, %")
    dax.set_title("difference at every excited frequency", fontsize=9)
    dax.grid(True, which="both", alpha=0.3)
    dax.set_xlim(0.1, 30.0)
    rec.save(fig, fid, png, title, "state space (lines) and co-simulation (circles)")
    return worst


def roll(rec, fid, png, runs, var, title, scale):
    """Figs 5-6: a roll angle (deg) against time for passive / LQR / pneumatic runs, and
    the lateral acceleration that drives them (the car's, times ``scale``).

    Parameters
    ----------
    runs : dict
        Variant (``"passive"``, ``"lqr"``, ``"pneumatic"``) -> results.
    var : str
        ``"car.alpha_s"`` (body) or ``"car.alpha_u"`` (axle).
    scale : float
        The factor on the car's lateral acceleration (the paper's 1/10).
    """
    fig, axes = rec.figure(2, 1, figsize=(7, 5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 1]})
    ax, ax2 = axes[:, 0]
    for variant, res in runs.items():
        rec.plot(ax, res["time"], np.degrees(res[var]), color=_COLOURS[variant],
                 label=_LABELS[variant])
    longest = max(runs.values(), key=lambda r: r["time"][-1])
    rec.plot(ax2, longest["time"], longest["manoeuvre.a_y"], color="k", label="a_y")
    ax.set_ylabel("roll angle, deg")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax2.set_ylabel(f"a_y ×{scale:g}, m/s²")
    ax2.set_title(f"lateral acceleration: the car's, scaled ×{scale:g} (1/{1 / scale:g})",
                  fontsize=9)
    ax2.set_xlabel("time, s")
    ax2.grid(True, alpha=0.3)
    return rec.save(fig, fid, png, title, "roll against time; below, the lateral "
                    f"acceleration (×{scale:g})")


def event_window(res, before=0.03, after=0.07):
    """The window around a run's largest tracking error, s: ``[t* − before, t* + after]``.

    Where the demand changes fastest, that is where the lag of pneumatic actuation
    shows; where the demand leaves the chamber's range, where the chamber saturates.
    """
    t, sides = res["time"], _sides(res)
    err = np.max([np.abs(res[f"controller{s}.p_des"] - res[f"actuator{s}.p"])
                  for s in sides], axis=0)
    t_star = float(t[int(np.argmax(err))])
    return (max(t[0], t_star - before), min(t[-1], t_star + after))


def _sides(res):
    return [""] if "controller.p_des" in res else ["_r", "_l"]


def _kpa(p):
    return (np.asarray(p) - P_ATM) / 1e3


def _pressure_panels(rec, axes, res, unclipped):
    """Desired and actual chamber pressure (full run, zoom) and the error, one run;
    where the demand is beyond the chamber's range, the span is shaded."""
    t = res["time"]
    full, zoom, err = axes
    if unclipped is not None:
        p_sup = res["reservoir.p_supply"]
        out = np.zeros(t.shape, bool)
        for raw in unclipped.values():
            out |= (raw < P_ATM) | (raw > p_sup)
        for ax in axes:
            ax.fill_between(t, 0, 1, where=out, transform=ax.get_xaxis_transform(),
                            color="tab:red", alpha=0.08, lw=0)
    for s in _sides(res):
        name, c_des, c_act, c_raw = _SIDES[s]
        side = f" {name}" if s else ""
        for ax in (full, zoom):
            if unclipped is not None:
                rec.plot(ax, t, _kpa(unclipped[s]), color=c_raw, linestyle=":",
                         label=f"demand{side}, unclipped")
            rec.plot(ax, t, _kpa(res[f"controller{s}.p_des"]), color=c_des, linestyle="--",
                     label=f"desired{side}")
            rec.plot(ax, t, _kpa(res[f"actuator{s}.p"]), color=c_act, label=f"actual{side}")
        rec.plot(err, t, (res[f"controller{s}.p_des"] - res[f"actuator{s}.p"]) / 1e3,
                 color=c_act, label=f"desired − actual{side}")


def pressure(rec, fid, png, replayed, closed_loop, title, window, unclipped=None,
             caption=""):
    """Figs 8-13: desired and actual chamber pressure, replay (paper's method, left) and
    closed loop (right): the whole run, a zoom on the event, and the tracking error
    over the zoom; panels compared side by side share their y-limits.

    Parameters
    ----------
    replayed : dict
        Results of the replay system (recorded demand into controller + actuator).
    closed_loop : dict
        Results of the pneumatic vehicle system (actuator in the loop).
    window : (float, float)
        The zoom, s (:func:`event_window`).
    unclipped : (dict, dict) or None
        Per run, side suffix -> the demand as a pressure before clipping to the
        chamber's range, Pa (drawn dotted).
    """
    fig, axes = rec.figure(3, 2, figsize=(11, 8.5), gridspec_kw={"height_ratios": [2, 2, 1.3]})
    for col, (res, raw, name) in enumerate(((replayed, unclipped and unclipped[0],
                                             "ideal-actuator demand replayed"),
                                            (closed_loop, unclipped and unclipped[1],
                                             "pneumatic actuator in the loop"))):
        _pressure_panels(rec, axes[:, col], res, raw)
        axes[0, col].set_title(f"{title}: {name}", fontsize=9)
        axes[1, col].set_title(f"zoom on the event, {window[0]:.2f}–{window[1]:.2f} s",
                               fontsize=9)
        axes[2, col].set_title("tracking error", fontsize=9)
        axes[1, col].set_xlim(*window)
        axes[2, col].set_xlim(*window)
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
        axes[2, col].set_xlabel("time, s")
    for row, label in enumerate(("chamber pressure, kPa gauge", "chamber pressure, kPa gauge",
                                 "error, kPa")):
        axes[row, 0].set_ylabel(label)
        _share_ylim(axes[row], window if row else None, skip=":")
    _legend_below(fig, axes[1, 1], ncol=3 if unclipped is None else 6)
    return rec.save(fig, fid, png, title, caption, zoom=window, rect=(0, 0.06, 1, 1))


def _share_ylim(row, window=None, skip=None):
    """The same y-limits on the panels of a row: those of the data inside ``window``,
    leaving out lines of style ``skip`` (the unclipped demand runs off the chamber's
    range, and off the panel)."""
    lo, hi = np.inf, -np.inf
    for ax in row:
        for line in ax.get_lines():
            if skip is not None and line.get_linestyle() == skip:
                continue
            x, y = (np.asarray(v, dtype=float) for v in line.get_data())
            keep = np.ones(x.shape, bool) if window is None else (
                (x >= window[0]) & (x <= window[1]))
            if keep.any() and np.isfinite(y[keep]).any():
                lo, hi = min(lo, np.nanmin(y[keep])), max(hi, np.nanmax(y[keep]))
    if np.isfinite(lo) and np.isfinite(hi):
        pad = 0.05 * (hi - lo) or 1.0
        for ax in row:
            ax.set_ylim(lo - pad, hi + pad)


def moving_mean(t, x, span):
    """Mean of ``x`` over a centred window of ``span`` s (shorter at the ends)."""
    n = max(1, int(round(span / float(np.median(np.diff(t))))))
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(len(x))
    lo, hi = np.maximum(i - n // 2, 0), np.minimum(i + n - n // 2, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def air(rec, fid, png, res, budget, p_min, m_dot_compressor, title):
    """The air budget: supply pressure against the chambers' bias pressure, air drawn
    against what a compressor delivers, and the suspension's mean deflection (how far
    the body sinks) as the supply fails.

    Parameters
    ----------
    res : dict
        A pneumatic run with ``reservoir.p_supply``, ``reservoir.m_used``, ``car.defl``.
    budget : dict
        ``models.metrics.air_budget`` of it.
    p_min : float
        The chambers' bias pressure, Pa (absolute).
    m_dot_compressor : float
        A truck compressor's delivery, kg/s.
    """
    t = res["time"]
    fig, axes = rec.figure(3, 1, figsize=(7, 7.5), sharex=True,
                           gridspec_kw={"height_ratios": [2, 2, 1.3]})
    ps, used, zs = axes[:, 0]
    rec.plot(ps, t, _kpa(res["reservoir.p_supply"]), color="tab:blue", label="supply")
    rec.plot(ps, t[[0, -1]], _kpa([p_min, p_min]), color="k", linestyle="--",
             label="chambers' bias pressure")
    rec.plot(used, t, 1e3 * res["reservoir.m_used"], color="tab:red", label="air drawn")
    rec.plot(used, t, 1e3 * m_dot_compressor * (t - t[0]), color="k", linestyle="--",
             label=f"a truck compressor, {1e3 * m_dot_compressor:g} g/s")
    rec.plot(used, t, 1e3 * budget["needed"] * (t - t[0]), color="tab:red", linestyle=":",
             label=f"needed, {1e3 * budget['needed']:.1f} g/s")
    rec.plot(zs, t, 1e3 * moving_mean(t, res["car.defl"], 2.0), color="tab:green",
             label="suspension deflection, 2 s mean")
    if budget["t_low"] is not None:
        for ax in (ps, used, zs):
            ax.axvline(budget["t_low"], color="tab:gray", lw=0.8)
    ps.set_ylabel("pressure, kPa gauge")
    ps.set_title(title, fontsize=10)
    ps.legend(fontsize=8, loc="upper right")
    used.set_ylabel("air, g")
    used.legend(fontsize=8, loc="upper left")
    zs.set_ylabel("z_s − z_u, mm")
    zs.set_xlabel("time, s")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
    low = ("never" if budget["t_low"] is None else f"at {budget['t_low']:.1f} s")
    return rec.save(fig, fid, png, title, f"supply below the bias pressure {low}")

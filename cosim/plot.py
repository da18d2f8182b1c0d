"""``cosim run --plot``: a run's signals as PNGs an engineer reads at a glance.

The recorded variables (or those ``--plot-vars`` chooses) are grouped by physical unit,
so that quantities that compare share a panel (all pressures in one, all forces in
another), one panel per unit and at most :data:`PER_PANEL` signals in it; at most
:data:`PER_FIGURE` panels go in one PNG, the rest in ``<name>_2.png``, ``<name>_3.png``,
... Angles are drawn in degrees. A signal that does not change over the run says
nothing a line can show: it is left out and listed, with its value, in the caption.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import UsageError
from .figures import save

PER_FIGURE = 8
PER_PANEL = 6
#: units drawn in other units: name -> (drawn unit, factor)
_SHOWN_AS = {"rad": ("deg", 180.0 / np.pi), "rad/s": ("deg/s", 180.0 / np.pi),
             "rad/s2": ("deg/s2", 180.0 / np.pi)}


@dataclass
class Panel:
    """One panel: a unit and the variables drawn in it."""

    unit: str
    names: list[str] = field(default_factory=list)


@dataclass
class Plan:
    """What goes where: figures of panels, and the constant signals left out."""

    figures: list[list[Panel]]
    constant: dict[str, float]


def choose(columns, patterns) -> list[str]:
    """The columns named by ``patterns`` (``fnmatch`` globs, e.g. ``actuator*.p``), in
    the order given; all of them without patterns. A pattern that names nothing is the
    user's error (one line, with the columns there are)."""
    if not patterns:
        return list(columns)
    out = []
    for pat in patterns:
        hit = [c for c in columns if fnmatch.fnmatchcase(c, pat)]
        if not hit:
            raise UsageError(f"--plot-vars {pat!r}: no recorded variable matches; recorded: "
                             + ", ".join(columns[:12]) + (" ..." if len(columns) > 12 else ""))
        out += [c for c in hit if c not in out]
    return out


def plan(names, units, data) -> Plan:
    """Group ``names`` by unit into panels, panels into figures; constants apart.

    Parameters
    ----------
    names : list of str
        Variables to draw, ``component.variable``.
    units : dict
        Name -> unit ('' or missing: none).
    data : mapping
        Name -> samples.
    """
    constant, panels, by_unit = {}, [], {}
    for name in names:
        x = np.asarray(data[name], dtype=float)
        finite = x[np.isfinite(x)]
        if finite.size == 0 or np.ptp(finite) == 0.0:
            constant[name] = float(finite[0]) if finite.size else float("nan")
            continue
        unit = units.get(name) or ""
        if unit not in by_unit:
            by_unit[unit] = []
        by_unit[unit].append(name)
    for unit, group in by_unit.items():
        for i in range(0, len(group), PER_PANEL):
            panels.append(Panel(unit, group[i:i + PER_PANEL]))
    figures = [panels[i:i + PER_FIGURE] for i in range(0, len(panels), PER_FIGURE)]
    return Plan(figures, constant)


def shown(unit):
    """The unit a signal of ``unit`` is drawn in, and the factor to it (rad -> deg)."""
    return _SHOWN_AS.get(unit, (unit, 1.0))


def paths(path, n) -> list[Path]:
    """``path`` for the first figure, ``<stem>_2<suffix>``... for the others."""
    path = Path(path)
    return [path] + [path.with_name(f"{path.stem}_{k}{path.suffix}") for k in range(2, n + 1)]


def _caption(constant) -> str:
    if not constant:
        return ""
    items = [f"{n} = {v:.6g}" for n, v in constant.items()]
    text = "constant over the run, not drawn: " + ", ".join(items[:10])
    return text + (f", ... ({len(items) - 10} more)" if len(items) > 10 else "")


def write(res, path, patterns=None) -> tuple[list[Path], dict[str, float]]:
    """Draw the run ``res`` (``cosim.api.Results``) into ``path`` (and its siblings).

    Returns
    -------
    (list of Path, dict)
        The PNGs written, and the constant signals left out (name -> value).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = [c for c in res.columns[1:] if res[c].dtype != object]  # Strings: no curve
    p = plan(choose(columns, patterns), res.units, {c: res[c] for c in columns})
    if not p.figures:
        raise UsageError("--plot: every variable chosen is constant over the run: "
                         + _caption(p.constant).split(": ", 1)[1])
    t = res["time"]
    written = []
    for target, panels in zip(paths(path, len(p.figures)), p.figures):
        fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                                 figsize=(8, 1.9 * len(panels) + 1.2))
        for ax, panel in zip(axes[:, 0], panels):
            label, factor = shown(panel.unit)
            for name in panel.names:
                ax.plot(t, factor * np.asarray(res[name], dtype=float), label=name, lw=1.0)
            ax.set_ylabel(label or "–")
            ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5),
                      frameon=False)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("time, s")
        caption = _caption(p.constant)
        if caption:
            fig.text(0.01, 0.005, caption, fontsize=7, va="bottom", wrap=True)
        fig.tight_layout(rect=(0, 0.04 if caption else 0, 1, 1))
        save(fig, target)
        written.append(target)
    return written, p.constant

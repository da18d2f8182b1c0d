"""Lateral-acceleration inputs ay(t) of the half car (eqs 5–6, docs/physics.md §6).

The paper drove its roll model with a car's measured double lane change scaled by
1/10; without those data we use the ISO 3888-1 course: lanes of 15 m, 25 m and
15 m joined by transitions of 30 m and 25 m, offset Y = 3.5 m, each transition a
cycloid y = Y[ξ/L − sin(2πξ/L)/(2π)], whose ay = V² y'' = V² (2πY/L²) sin(2πξ/L)
is zero, with zero slope of y, at both ends, so ay is continuous everywhere.

Sign: ``a_y`` > 0 is toward the right (docs/interfaces.md). The first lane change goes
to the **left** (the ISO 3888-1 overtaking manoeuvre in right-hand traffic), so
the first transition starts with ay < 0; the second, back to the right, starts
with ay > 0.

Kinds (``ManoeuvreParams.kind``): ``"none"``; ``"dlc"``; ``"step"``: ay =
``amplitude`` from ``t0`` on (an ideal step: ay enters the half car as a force,
so a jump is harmless); ``"pulse"``: ay = ``amplitude`` on [t0, t0 + duration).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import require_finite

KINDS = ("none", "dlc", "step", "pulse")


@dataclass(frozen=True)
class ManoeuvreParams:
    """Parameters of a manoeuvre; the field names are the Manoeuvre FMU's parameters.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    speed : float
        Vehicle speed V, m/s (default 50 km/h).
    scale : float
        Factor on the car's ay (the paper's 1/10), dimensionless.
    offset : float
        Lateral offset Y of the lane change, m.
    lane_1, transition_1, lane_2, transition_2, lane_3 : float
        Lengths of the course's sections, m (ISO 3888-1).
    t0 : float
        Time the vehicle enters the first lane (dlc) or start of step/pulse, s.
    amplitude : float
        Height of step and pulse, m/s² (positive: toward the right).
    duration : float
        Length of the pulse, s.
    """

    kind: str = "none"
    speed: float = 50.0 / 3.6
    scale: float = 0.1
    offset: float = 3.5
    lane_1: float = 15.0
    transition_1: float = 30.0
    lane_2: float = 25.0
    transition_2: float = 25.0
    lane_3: float = 15.0
    t0: float = 0.5
    amplitude: float = 1.0
    duration: float = 1.0

    def __post_init__(self):
        # the other checks depend on the kind and are made by Manoeuvre (``_check``)
        require_finite(self)


def _cycloid_ay(xi, length, offset, speed):
    """ay (m/s²) of a cycloid transition of `length` m and `offset` m, 0 outside it."""
    inside = (xi >= 0.0) & (xi <= length)
    a = speed**2 * 2 * np.pi * offset / length**2 * np.sin(2 * np.pi * xi / length)
    return np.where(inside, a, 0.0)


def double_lane_change(t, speed=50.0 / 3.6, scale=0.1, offset=3.5, t0=0.5,
                       lanes=(15.0, 30.0, 25.0, 25.0, 15.0)):
    """Lateral acceleration of the ISO 3888-1 double lane change, closed form.

    Parameters
    ----------
    t : float or array_like
        Time, s.
    speed : float
        Constant vehicle speed V, m/s.
    scale : float
        Factor on the car's ay, dimensionless (the paper's 1/10).
    offset : float
        Lateral offset Y, m.
    t0 : float
        Time of entry into the first lane, s; ay = 0 before it.
    lanes : sequence of 5 floats
        Lane 1, transition 1, lane 2, transition 2, lane 3 lengths, m.

    Returns
    -------
    float or ndarray
        ay, m/s², positive toward the right; peaks ∓scale·V²·2πY/L² at a quarter and
        three quarters of each transition of length L.
    """
    l1, t1, l2, t2, _ = (float(x) for x in lanes)
    xi = speed * (np.asarray(t, dtype=float) - t0)
    to_left = _cycloid_ay(xi - l1, t1, offset, speed)
    back_right = _cycloid_ay(xi - (l1 + t1 + l2), t2, offset, speed)
    a = scale * (back_right - to_left)
    return float(a) if a.ndim == 0 else a


def _check(p):
    """Raise a one-line ValueError naming the ManoeuvreParams field that is wrong."""
    if p.kind not in KINDS:
        raise ValueError(f"ManoeuvreParams.kind: '{p.kind}' is not one of {', '.join(KINDS)}")
    positive = {"dlc": ("speed", "transition_1", "transition_2"), "pulse": ("duration",)}
    for name in positive.get(p.kind, ()):
        if not getattr(p, name) > 0:
            raise ValueError(f"ManoeuvreParams.{name} must be positive, got {getattr(p, name)}")
    if p.kind == "dlc":
        for name in ("lane_1", "lane_2", "lane_3"):
            if not getattr(p, name) >= 0:
                raise ValueError(f"ManoeuvreParams.{name} must not be negative")


class Manoeuvre:
    """Lateral acceleration input selected by :class:`ManoeuvreParams`; stateless.

    Parameters
    ----------
    params : ManoeuvreParams, optional
        Defaults to no manoeuvre (ay = 0).
    """

    def __init__(self, params=None):
        self.params = params if params is not None else ManoeuvreParams()
        _check(self.params)

    def a_y(self, t):
        """Lateral acceleration ay, m/s² (positive toward the right), at time t (s)."""
        p = self.params
        if p.kind == "dlc":
            lanes = (p.lane_1, p.transition_1, p.lane_2, p.transition_2, p.lane_3)
            return double_lane_change(t, p.speed, p.scale, p.offset, p.t0, lanes)
        t_arr = np.asarray(t, dtype=float)
        if p.kind == "step":
            a = np.where(t_arr >= p.t0, p.amplitude, 0.0)
        elif p.kind == "pulse":
            a = np.where((t_arr >= p.t0) & (t_arr < p.t0 + p.duration), p.amplitude, 0.0)
        else:
            a = np.zeros_like(t_arr)
        return float(a) if a.ndim == 0 else a

    @property
    def end_time(self):
        """Time at which the double lane change course ends, s (t0 for other kinds)."""
        p = self.params
        if p.kind != "dlc":
            return p.t0 + (p.duration if p.kind == "pulse" else 0.0)
        length = p.lane_1 + p.transition_1 + p.lane_2 + p.transition_2 + p.lane_3
        return p.t0 + length / p.speed

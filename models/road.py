"""Road profiles zr(t) and their exact rates żr(t) (docs/physics.md §6).

The quarter car's disturbance is the road *velocity* żr (L = [0, 0, −1, 0]ᵀ in
eqs 9–11) and the tyre damping needs it too, so every profile comes with its
analytic derivative rather than a finite difference.

Kinds (``RoadParams.kind``):

- ``"none"``: flat road.
- ``"impulse"``: a narrow half-cosine pulse of **height** ``amplitude`` and width
  ``width`` starting at ``t0`` (area amplitude·width/2).
- ``"step"``: rise by ``amplitude`` at ``t0`` along a raised cosine of ``ramp``
  seconds; ``ramp = 0`` gives the ideal step, whose żr is taken as 0 (its delta
  is dropped: a sampled delta has no meaning for a unit that is stepped).
- ``"pulse"``: rectangular, height ``amplitude``, from ``t0`` for ``duration``
  seconds, each edge a raised cosine of ``ramp`` seconds (0: ideal edges).
- ``"bump"``: zr = (A/2)(1 − cos(2π(t − t0)/T)) on [t0, t0 + T], T = ``duration``.
- ``"sweep"``: exponential (log) sine sweep A sin φ(t) from ``f_start`` to
  ``f_end`` in ``sweep_time`` seconds, faded in and out over ``fade`` seconds.
- ``"iso8608"``: random road of class ``iso_class`` driven at ``speed``, a sum of
  sinusoids, faded in over ``fade`` seconds from t0 (so zr and żr start at 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .iso8608 import (ISO_CLASSES, N0, SineGrid, SineSum, iso8608_profile,  # noqa: F401
                      iso8608_psd)
from .units import require_finite

KINDS = ("none", "impulse", "step", "pulse", "bump", "sweep", "iso8608")

@dataclass(frozen=True)
class RoadParams:
    """Parameters of a road input; the field names are the Road FMU's parameters.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    amplitude : float
        Height of impulse/step/pulse/bump, amplitude of the sweep, m.
    t0 : float
        Start time of the event, s.
    duration : float
        Bump length T and pulse length, s.
    ramp : float
        Raised-cosine edge time of step and pulse, s (0: ideal edges).
    width : float
        Width of the impulse, s.
    speed : float
        Vehicle speed over the ISO 8608 road, m/s.
    iso_class : str
        ISO 8608 class, "A" .. "H".
    seed : int
        Seed of the random phases (numpy ``default_rng``).
    n_min, n_max : float
        Band of the ISO 8608 road, cycles/m.
    n_waves : int
        Number of sinusoids of the ISO 8608 road (cost per call is linear in it).
    f_start, f_end : float
        Sweep start and end frequency, Hz.
    sweep_time : float
        Length of the sweep, s.
    fade : float
        Fade-in (ISO road, sweep) and fade-out (sweep) time, s.
    """

    kind: str = "none"
    amplitude: float = 0.05
    t0: float = 0.5
    duration: float = 0.25
    ramp: float = 0.01
    width: float = 0.01
    speed: float = 60.0 / 3.6
    iso_class: str = "C"
    seed: int = 0
    n_min: float = 0.011
    n_max: float = 2.83
    n_waves: int = 2000
    f_start: float = 0.1
    f_end: float = 30.0
    sweep_time: float = 20.0
    fade: float = 1.0

    def __post_init__(self):
        # the other checks depend on the kind and are made by Road (``_check``)
        require_finite(self)


def half_cosine_bump(t, amplitude=0.05, t0=0.5, duration=0.25):
    """Half-cosine bump zr = (A/2)(1 − cos(2π(t − t0)/T)) on [t0, t0 + T], 0 elsewhere.

    Parameters
    ----------
    t : float or array_like
        Time, s.
    amplitude, t0, duration : float
        Height A (m), start t0 (s) and length T (s).

    Returns
    -------
    (ndarray, ndarray)
        zr in m and żr = (πA/T) sin(2π(t − t0)/T) in m/s.
    """
    t = np.asarray(t, dtype=float)
    inside = (t >= t0) & (t <= t0 + duration)
    w = 2 * np.pi / duration
    arg = w * (t - t0)
    z = np.where(inside, 0.5 * amplitude * (1 - np.cos(arg)), 0.0)
    v = np.where(inside, 0.5 * amplitude * w * np.sin(arg), 0.0)
    return z, v


def smooth_step(t, t0, ramp):
    """Raised-cosine step from 0 to 1 over [t0, t0 + ramp] and its rate, 1/s.

    ``ramp = 0`` is the ideal step with rate 0 (the delta is dropped).
    """
    t = np.asarray(t, dtype=float)
    if ramp <= 0.0:
        return (t >= t0).astype(float), np.zeros_like(t)
    u = np.clip((t - t0) / ramp, 0.0, 1.0)
    rate = np.where((u > 0) & (u < 1), 0.5 * np.pi / ramp * np.sin(np.pi * u), 0.0)
    return 0.5 * (1 - np.cos(np.pi * u)), rate


def log_sweep_phase(t, f_start, f_end, sweep_time):
    """Phase φ(t) (rad) and frequency φ'(t)/2π (Hz) of an exponential sine sweep.

    f(t) = f_start r^(t/T), r = f_end/f_start, so φ = 2π f_start T (r^(t/T) − 1)/ln r.
    """
    t = np.asarray(t, dtype=float)
    lr = np.log(f_end / f_start)
    growth = np.exp(lr * t / sweep_time)
    return 2 * np.pi * f_start * sweep_time * (growth - 1) / lr, f_start * growth


def _check(params):
    """Raise a one-line ValueError naming the RoadParams field that is wrong."""
    p = params
    if p.kind not in KINDS:
        raise ValueError(f"RoadParams.kind: '{p.kind}' is not one of {', '.join(KINDS)}")
    need_positive = {"impulse": ("width",), "bump": ("duration",), "pulse": ("duration",),
                     "sweep": ("f_start", "f_end", "sweep_time"), "iso8608": ("speed",)}
    for name in need_positive.get(p.kind, ()):
        if not getattr(p, name) > 0:
            raise ValueError(f"RoadParams.{name} must be positive, got {getattr(p, name)}")
    for name in ("ramp", "fade"):
        if not getattr(p, name) >= 0:
            raise ValueError(f"RoadParams.{name} must not be negative, got {getattr(p, name)}")
    if p.kind == "sweep" and not p.f_end > p.f_start:
        raise ValueError(f"RoadParams.f_end ({p.f_end}) must exceed f_start ({p.f_start})")
    if p.kind == "sweep" and 2 * p.fade > p.sweep_time:
        raise ValueError(f"RoadParams.fade ({p.fade}) exceeds half of sweep_time")


class Road:
    """Road input zr(t), żr(t) selected by :class:`RoadParams` (docs/physics.md §6).

    Stateless apart from the precomputed ISO 8608 waves, so an FMU may call it at
    any time and save its state with ``copy.deepcopy``. A unit stepped at a fixed
    step h calls :meth:`use_step`: the ISO 8608 road is then evaluated at the times
    j h through a :class:`SineGrid` (≈ 15× cheaper than the direct sum of its waves,
    and within a few ulp of it), still a function of t alone.

    Parameters
    ----------
    params : RoadParams, optional
        Defaults to a flat road.
    """

    def __init__(self, params=None):
        self.params = params if params is not None else RoadParams()
        _check(self.params)
        self.profile = None
        if self.params.kind == "iso8608":
            p = self.params
            self.profile = iso8608_profile(p.iso_class, p.n_min, p.n_max, p.n_waves, p.seed)
        self.step = None     # the grid of times of use_step, s
        self._grid = None

    def use_step(self, h):
        """Evaluate the ISO 8608 road at the float times t = j h (j integer, within
        1e-6 h) through a :class:`SineGrid` over x_j = speed (j h − t0); other times,
        arrays and the other kinds as before. The first call sets h (a unit calls it
        with its communication step); later ones change nothing."""
        if self.step is not None or not h > 0:
            return
        self.step = float(h)
        if self.profile is not None:
            p = self.params
            self._grid = SineGrid(self.profile, -p.speed * p.t0, p.speed * self.step)

    def z(self, t):
        """Road height zr, m, at time t (s); float for a scalar t."""
        return _out(self.zv(t)[0], t)

    def v(self, t):
        """Road rate żr = dzr/dt, m/s, at time t (s), exact; float for a scalar t."""
        return _out(self.zv(t)[1], t)

    def zv(self, t):
        """Both zr (m) and żr (m/s) at time t (s): floats for a Python float t of the
        kinds none/impulse/step/pulse/bump, or of an ISO 8608 road at a time of the
        grid of :meth:`use_step` (the FMU's per-step calls), else arrays of the shape
        of t."""
        p = self.params
        if isinstance(t, float):
            if p.kind in _SCALAR_KINDS:
                return _scalar_zv(p, t)
            if self._grid is not None:
                j = round(t / self.step)
                if abs(t - j * self.step) <= 1e-6 * self.step:
                    return self._iso_on_grid(t, j)
        t = np.asarray(t, dtype=float)
        if p.kind == "none":
            return np.zeros_like(t), np.zeros_like(t)
        if p.kind == "impulse":
            return half_cosine_bump(t, p.amplitude, p.t0, p.width)
        if p.kind == "bump":
            return half_cosine_bump(t, p.amplitude, p.t0, p.duration)
        if p.kind == "step":
            s, ds = smooth_step(t, p.t0, p.ramp)
            return p.amplitude * s, p.amplitude * ds
        if p.kind == "pulse":
            # Edges start at t0 and t0 + duration: the width at half height is `duration`.
            s1, ds1 = smooth_step(t, p.t0, p.ramp)
            s2, ds2 = smooth_step(t, p.t0 + p.duration, p.ramp)
            return p.amplitude * (s1 - s2), p.amplitude * (ds1 - ds2)
        if p.kind == "sweep":
            return self._sweep(t)
        return self._iso(t)

    def _sweep(self, t):
        p = self.params
        tau = np.clip(t - p.t0, 0.0, p.sweep_time)
        phi, f = log_sweep_phase(tau, p.f_start, p.f_end, p.sweep_time)
        w_in, dw_in = smooth_step(tau, 0.0, p.fade)
        w_out, dw_out = smooth_step(tau, p.sweep_time - p.fade, p.fade)
        w, dw = w_in * (1 - w_out), dw_in * (1 - w_out) - w_in * dw_out
        inside = (t >= p.t0) & (t <= p.t0 + p.sweep_time)
        z = p.amplitude * w * np.sin(phi)
        v = p.amplitude * (dw * np.sin(phi) + w * 2 * np.pi * f * np.cos(phi))
        return np.where(inside, z, 0.0), np.where(inside, v, 0.0)

    def _iso(self, t):
        p = self.params
        x = p.speed * np.maximum(t - p.t0, 0.0)
        if t.ndim == 0:
            h, dh = self.profile.height_slope(x)
        else:
            h, dh = self.profile.height(x), self.profile.slope(x)
        # Fading in keeps zr and żr continuous at t0 (h(0) is not zero).
        w, dw = smooth_step(t, p.t0, p.fade)
        return w * h, dw * h + w * p.speed * dh

    def _iso_on_grid(self, t, j):
        p = self.params
        w, dw = _step1(t, p.t0, p.fade)
        if w == 0.0 and dw == 0.0:   # before t0
            return 0.0, 0.0
        h, dh = self._grid.height_slope(j)
        return w * h, dw * h + w * p.speed * dh


_SCALAR_KINDS = frozenset({"none", "impulse", "step", "pulse", "bump"})


def _bump1(t, amplitude, t0, duration):
    """:func:`half_cosine_bump` at one float time, with ``math`` (~1 µs against ~10)."""
    if not t0 <= t <= t0 + duration:
        return 0.0, 0.0
    w = 2.0 * math.pi / duration
    arg = w * (t - t0)
    return 0.5 * amplitude * (1.0 - math.cos(arg)), 0.5 * amplitude * w * math.sin(arg)


def _step1(t, t0, ramp):
    """:func:`smooth_step` at one float time."""
    if ramp <= 0.0:
        return (1.0 if t >= t0 else 0.0), 0.0
    u = min(max((t - t0) / ramp, 0.0), 1.0)
    rate = 0.5 * math.pi / ramp * math.sin(math.pi * u) if 0.0 < u < 1.0 else 0.0
    return 0.5 * (1.0 - math.cos(math.pi * u)), rate


def _scalar_zv(p, t):
    """``Road.zv`` of the event kinds at one float time, as two floats."""
    if p.kind == "none":
        return 0.0, 0.0
    if p.kind in ("impulse", "bump"):
        return _bump1(t, p.amplitude, p.t0, p.width if p.kind == "impulse" else p.duration)
    s1, ds1 = _step1(t, p.t0, p.ramp)
    if p.kind == "step":
        return p.amplitude * s1, p.amplitude * ds1
    s2, ds2 = _step1(t, p.t0 + p.duration, p.ramp)
    return p.amplitude * (s1 - s2), p.amplitude * (ds1 - ds2)


def _out(a, t):
    """Return a float for a scalar time, else the array."""
    return float(a) if np.ndim(t) == 0 else a

"""Ride, road-holding, roll and tracking metrics (docs/physics.md §7).

The paper judges its controllers by the sprung-mass acceleration (index (4)), the
tyre deflection and the body roll (index (8)); it notes that the unweighted RMS of
vertical acceleration correlates well with subjective comfort. This module gives
both the unweighted and the ISO 2631-1 Wk-weighted figures, plus the road-holding,
working-space, roll, pressure-tracking and saturation numbers of the reports, and the
air budget of the pneumatic actuators (:func:`air_budget`).

All functions take plain 1-D arrays sampled at a constant step.
"""
from __future__ import annotations

import numpy as np

from .units import free_air_l_per_min

# scipy.signal (0.5 s to import) is imported in the functions that filter: a study's
# client imports this module to check its KPIs by name and filters nothing

# ISO 2631-1:1997 Table 3, weighting Wk (vertical, seated/standing/recumbent).
_F1, _F2 = 0.4, 100.0          # band limits, Hz (Butterworth, Q = 1/sqrt(2))
_F3, _F4, _Q4 = 12.5, 12.5, 0.63   # acceleration-velocity transition
_F5, _Q5 = 2.37, 0.91          # upward step, numerator
_F6, _Q6 = 3.35, 0.91          # upward step, denominator
_Q1 = 1.0 / np.sqrt(2.0)


def _as_signal(x, name):
    """Return `x` as a non-empty 1-D float array, or raise naming the argument."""
    a = np.asarray(x, dtype=float).ravel()
    if a.size == 0:
        raise ValueError(f"metrics: signal '{name}' is empty")
    return a


def wk_gain(f):
    """Analog magnitude of the ISO 2631-1 Wk frequency weighting.

    |Hh Hl Ht Hs| evaluated at s = j 2π f from the standard's transfer functions
    (not from :func:`wk_weighting`, so the two can check each other).

    Parameters
    ----------
    f : float or array_like
        Frequency, Hz.

    Returns
    -------
    float or ndarray
        Gain, dimensionless (0.418 at 0.5 Hz, 1.054 at 6.3 Hz, 0.132 at 80 Hz).
    """
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * fi for fi in (_F1, _F2, _F3, _F4, _F5, _F6))
    hh = s**2 / (s**2 + w1 * s / _Q1 + w1**2)
    hl = w2**2 / (s**2 + w2 * s / _Q1 + w2**2)
    ht = (1 + s / w3) / (1 + s / (_Q4 * w4) + (s / w4) ** 2)
    # Upward step: gain (f5/f6)² ≈ 0.5 below f5, rising to 1 above f6.
    hs = (s**2 + w5 * s / _Q5 + w5**2) / (s**2 + w6 * s / _Q6 + w6**2)
    g = np.abs(hh * hl * ht * hs)
    return float(g) if g.ndim == 0 else g


def _quadratic_roots(w, q):
    """Roots of s² + (w/q) s + w², rad/s (complex pair for q > 1/2)."""
    return np.roots([1.0, w / q, w**2])


def wk_weighting(fs):
    """Digital Wk weighting filter, bilinear transform of the ISO 2631-1 analog filter.

    Parameters
    ----------
    fs : float
        Sampling frequency, Hz. Above about 1 kHz the digital gain follows
        :func:`wk_gain` within a few per cent below 50 Hz; at low rates the
        100 Hz band limit is warped (it must stay below fs/2).

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Second-order sections for :func:`scipy.signal.sosfilt`.
    """
    from scipy import signal

    if not fs > 2 * _F1:
        raise ValueError(f"metrics: sampling frequency fs={fs} Hz is too low for Wk")
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * fi for fi in (_F1, _F2, _F3, _F4, _F5, _F6))
    zeros = np.concatenate([[0.0, 0.0], [-w3], _quadratic_roots(w5, _Q5)])
    poles = np.concatenate([_quadratic_roots(w1, _Q1), _quadratic_roots(w2, _Q1),
                            _quadratic_roots(w4, _Q4), _quadratic_roots(w6, _Q6)])
    # Leading coefficients of Hl and Ht written in monic (zeros, poles) form;
    # Hh and Hs are already monic.
    gain = w2**2 * (w4**2 / w3)
    zd, pd, kd = signal.bilinear_zpk(zeros, poles, gain, fs)
    return signal.zpk2sos(zd, pd, kd)


def wk_filter(a, fs):
    """Apply the Wk weighting to an acceleration record.

    Parameters
    ----------
    a : array_like
        Acceleration, m/s², sampled at `fs`, starting at rest (zero filter state).
    fs : float
        Sampling frequency, Hz.

    Returns
    -------
    ndarray
        Weighted acceleration aw, m/s².
    """
    from scipy import signal

    return signal.sosfilt(wk_weighting(fs), _as_signal(a, "a"))


def rms(x):
    """Root mean square, in the unit of `x`."""
    a = _as_signal(x, "x")
    return float(np.sqrt(np.mean(a * a)))


def weighted_rms(a, fs):
    """Wk-weighted RMS acceleration aw (ISO 2631-1 eq. 1), m/s².

    Parameters
    ----------
    a : array_like
        Vertical acceleration, m/s², e.g. the sprung mass's z̈s of index (4).
    fs : float
        Sampling frequency, Hz.
    """
    return rms(wk_filter(a, fs))


def vdv(a, fs, weighted=True):
    """Vibration dose value VDV = (∫ aw⁴ dt)^(1/4), m/s^1.75 (ISO 2631-1 eq. 8).

    Parameters
    ----------
    a : array_like
        Acceleration, m/s².
    fs : float
        Sampling frequency, Hz (the integral is the rectangle rule, dt = 1/fs).
    weighted : bool
        Apply the Wk weighting first (the standard's definition); False gives the
        dose of the unweighted signal.
    """
    aw = wk_filter(a, fs) if weighted else _as_signal(a, "a")
    return float((np.sum(aw**4) / fs) ** 0.25)


def crest_factor(a, fs=None):
    """Crest factor max|a| / RMS(a), dimensionless.

    Parameters
    ----------
    a : array_like
        Acceleration, m/s².
    fs : float, optional
        If given, the signal is first Wk weighted, as ISO 2631-1 defines the crest
        factor on aw; without it, the factor of `a` as given.
    """
    aw = wk_filter(a, fs) if fs is not None else _as_signal(a, "a")
    r = rms(aw)
    if r == 0.0:
        raise ValueError("metrics: crest factor of an all-zero signal is undefined")
    return float(np.max(np.abs(aw)) / r)


def dynamic_tyre_load(F_tyre, F_static):
    """Dynamic tyre load coefficient RMS(F_tyre) / F_static, dimensionless.

    Parameters
    ----------
    F_tyre : array_like
        Dynamic tyre force (deviation from the static load), N.
    F_static : float
        Static wheel load, N (> 0).
    """
    if not F_static > 0:
        raise ValueError(f"metrics: F_static must be positive, got {F_static}")
    return rms(F_tyre) / float(F_static)


def working_space(defl):
    """Suspension working space of zs − zu: (RMS, peak |defl|), both in m."""
    d = _as_signal(defl, "defl")
    return rms(d), float(np.max(np.abs(d)))


def roll_stats(alpha):
    """Roll angle statistics of α2 (or α1): (peak |α|, RMS), both in rad (eq. 8)."""
    a = _as_signal(alpha, "alpha")
    return float(np.max(np.abs(a))), rms(a)


def tracking_error(p_des, p):
    """RMS of the pressure tracking error e = Pbdes − Pb (eq. 20), Pa."""
    d = _as_signal(p_des, "p_des")
    m = _as_signal(p, "p")
    if d.size != m.size:
        raise ValueError(f"metrics: p_des has {d.size} samples but p has {m.size}")
    return rms(d - m)


def lag(p_des, p, dt, max_lag=None):
    """Time lag of `p` behind `p_des` at the peak of their cross-correlation, s.

    The means are removed first (pressures carry a large static part); the peak is
    refined by a parabola through its neighbours, so the answer is not limited to
    whole samples. Each lag's value is the correlation coefficient of the two
    overlapping parts (the raw sum shrinks with the overlap and would pull the peak
    toward zero lag), over lags up to half the record.

    Parameters
    ----------
    p_des, p : array_like
        Demanded and achieved signal, same length and step.
    dt : float
        Sample step, s.
    max_lag : float, optional
        Search only lags with |lag| ≤ max_lag, s.

    Returns
    -------
    float
        Lag, s; positive when `p` follows `p_des` late.
    """
    d = _as_signal(p_des, "p_des")
    m = _as_signal(p, "p")
    if d.size != m.size:
        raise ValueError(f"metrics: p_des has {d.size} samples but p has {m.size}")
    lags, c = _pearson_by_lag(d, m)
    if max_lag is not None:
        keep = np.abs(lags) * dt <= max_lag
        c, lags = c[keep], lags[keep]
    i = int(np.argmax(c))
    shift = 0.0
    if 0 < i < c.size - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den != 0.0:
            shift = 0.5 * (c[i - 1] - c[i + 1]) / den
    return float((lags[i] + shift) * dt)


def _pearson_by_lag(d, m):
    """Correlation coefficient of d[n] and m[n + k] over their overlap, per lag k."""
    from scipy import signal

    n_all = d.size
    d = d - d.mean()
    m = m - m.mean()
    lags = signal.correlation_lags(n_all, n_all, mode="full")
    keep = np.abs(lags) <= n_all // 2
    lags = lags[keep]
    s_dm = signal.correlate(m, d, mode="full")[keep]
    d_lo, d_hi = np.maximum(0, -lags), np.minimum(n_all, n_all - lags)
    m_lo, m_hi = np.maximum(0, lags), np.minimum(n_all, n_all + lags)
    n = n_all - np.abs(lags)

    def window_sums(x, lo, hi):
        c1 = np.concatenate([[0.0], np.cumsum(x)])
        c2 = np.concatenate([[0.0], np.cumsum(x * x)])
        return c1[hi] - c1[lo], c2[hi] - c2[lo]

    sd, sdd = window_sums(d, d_lo, d_hi)
    sm, smm = window_sums(m, m_lo, m_hi)
    cov = s_dm - sd * sm / n
    var = np.maximum((sdd - sd**2 / n) * (smm - sm**2 / n), 1e-300)
    return lags, cov / np.sqrt(var)


def time_saturated(x, lo, hi, dt, tol=0.0):
    """Time a signal spends at (or within `tol` of) either of its limits, s.

    Parameters
    ----------
    x : array_like
        Signal, e.g. the regulator voltage (0–10 V) or a pressure.
    lo, hi : float
        Lower and upper limit, in the unit of `x`.
    dt : float
        Sample step, s; each sample counts for dt.
    tol : float
        Absolute tolerance, in the unit of `x`.
    """
    a = _as_signal(x, "x")
    at_limit = (a <= lo + tol) | (a >= hi - tol)
    return float(np.count_nonzero(at_limit) * dt)


# -- KPIs of a run ---------------------------------------------------------------------
# Named callables for design studies (`[kpis.NAME] function = "models.metrics:kpi_..."`):
# each takes a run, any mapping of column name -> samples with a "time" column (a
# `cosim.Results` is one), plus keyword arguments from the study file, and returns one
# number. `t0` drops the samples before it (a start-up transient, a road's fade-in).


def _window(run, column, t0=0.0):
    """The samples of `column` from `t0` on, and the sampling frequency, Hz."""
    t = np.asarray(run["time"], dtype=float)
    x = np.asarray(run[column], dtype=float)
    if t.size < 2:
        raise ValueError("metrics: a run needs at least two samples")
    keep = t >= t0
    if not keep.any():
        raise ValueError(f"metrics: no samples after t0 = {t0} s")
    return x[keep], 1.0 / (t[1] - t[0])


def kpi_weighted_rms(run, column="car.a_s", t0=0.0):
    """ISO 2631-1 Wk-weighted RMS a_w of an acceleration column, m/s² (filtered over the
    whole run, so the filter has settled by `t0`)."""
    a, fs = _window(run, column, 0.0)
    t = np.asarray(run["time"], dtype=float)
    return rms(wk_filter(a, fs)[t >= t0])


def kpi_vdv(run, column="car.a_s", t0=0.0):
    """Vibration dose value of an acceleration column, Wk weighted, m/s^1.75."""
    a, fs = _window(run, column, t0)
    return vdv(a, fs)


def kpi_rms(run, column, t0=0.0):
    """RMS of a column, in its unit."""
    return rms(_window(run, column, t0)[0])


def kpi_peak(run, column, t0=0.0):
    """Peak |x| of a column (the peak roll of `car.alpha_s`, say), in its unit."""
    return float(np.max(np.abs(_window(run, column, t0)[0])))


def kpi_dynamic_tyre_load(run, column="tyre.F_tyre", F_static=None, t0=0.0):
    """RMS dynamic tyre load over the static load, dimensionless (road holding);
    `F_static` defaults to the tyre's (:class:`~models.tyre.TyreParams`)."""
    from .tyre import TyreParams

    F_static = TyreParams().F_static if F_static is None else F_static
    return dynamic_tyre_load(_window(run, column, t0)[0], F_static)


def kpi_last(run, column):
    """The last value of a column (the air used, `reservoir.m_used`, say)."""
    return float(np.asarray(run[column], dtype=float)[-1])


def kpi_min(run, column, t0=0.0):
    """The smallest value of a column from `t0` on (the lowest supply pressure)."""
    return float(np.min(_window(run, column, t0)[0]))


def kpi_time_saturated(run, column, lo, hi, tol=0.0, t0=0.0):
    """Time a column spends at either limit (the regulator voltage at 0 or 10 V), s."""
    x, fs = _window(run, column, t0)
    return time_saturated(x, lo, hi, 1.0 / fs, tol)


def air_budget(t, m_used, p_supply, p_min, window=1.0):
    """Air drawn from the supply over a run, against what a compressor must deliver.

    Parameters
    ----------
    t : array_like
        Sample times, s (increasing).
    m_used : array_like
        Air drawn from the reservoir since the start, kg (the reservoir's ``m_used``).
    p_supply : array_like
        Supply pressure, Pa (absolute).
    p_min : float
        Lowest useful supply pressure, Pa (absolute): the chambers' bias pressure
        ``p_atm + p_bias``, below which an actuator cannot even hold its preload.
    window : float
        Length of the moving mean of the peak, s.

    Returns
    -------
    dict
        ``mean`` and ``peak`` draw (kg/s; the peak of one sample step) and
        ``peak_window`` (the largest mean over `window` s); the same as free air
        (1.013 bar, 20 °C), L/min, under ``*_l_min``; ``t_low``: the first sample time
        with the supply below `p_min`, s, or None if it never was; ``needed``: the mean
        draw while the supply was still above `p_min` (kg/s, and ``needed_l_min``), the
        delivery a compressor needs to sustain the scenario (less, and the supply falls
        however large the reservoir; after ``t_low`` the actuators are starved and draw
        less than the scheme asks); ``p_supply_min``, Pa.
    """
    t, m = _as_signal(t, "t"), _as_signal(m_used, "m_used")
    p = _as_signal(p_supply, "p_supply")
    dt = np.diff(t)
    draw = np.diff(m) / dt
    span = t[-1] - t[0]
    mean = float((m[-1] - m[0]) / span)
    n = max(1, int(round(window / float(np.median(dt)))))
    windowed = (m[n:] - m[:-n]) / (t[n:] - t[:-n]) if m.size > n else np.array([mean])
    low = np.flatnonzero(p < p_min)
    t_low = float(t[low[0]]) if low.size else None
    needed = mean if t_low is None or t_low <= t[0] else float(
        (m[low[0]] - m[0]) / (t_low - t[0]))
    out = {"mean": mean, "peak": float(draw.max()), "peak_window": float(windowed.max()),
           "t_low": t_low, "needed": needed, "p_supply_min": float(p.min())}
    for k in ("mean", "peak", "peak_window", "needed"):
        out[f"{k}_l_min"] = float(free_air_l_per_min(out[k]))
    return out

"""Numbers of the report, computed from the co-simulation results (docs/physics.md §7).

Every function takes the result dicts of :mod:`examples.paper.runner` (``"time"`` and
``"component.variable"`` arrays) and returns plain floats, so the report text never
holds a typed-in number.
"""
from __future__ import annotations

import numpy as np

from models import half_car, metrics
from models.pneumatic import PneumaticParams
from models.reservoir import ReservoirParams
from models.tyre import TyreParams
from models.units import FREE_AIR_P, FREE_AIR_T, G, R_AIR

from . import freqresp

#: Density of free air (1.013 bar, 20 °C), kg/m³: to quote air used as free air.
_PP = PneumaticParams()
RHO_FREE_AIR = FREE_AIR_P / (R_AIR * FREE_AIR_T)


def _dt(res):
    t = res["time"]
    return float(np.median(np.diff(t)))


def ride_metrics(res, skip):
    """Ride and road-holding figures of one ISO 8608 run of the quarter car.

    Parameters
    ----------
    res : dict
        Results with ``car.a_s`` (m/s²), ``car.defl`` (m), ``tyre.F_tyre`` (N).
    skip : float
        Leading time left out (the road's fade-in), s; the Wk filter runs over the
        whole record so that its own start-up is left out too.

    Returns
    -------
    dict
        ``aw`` Wk-weighted RMS and ``a_rms`` unweighted RMS of z̈s (m/s²),
        ``travel_rms``/``travel_peak`` of zs − zu (m), ``dtl`` dynamic tyre
        load coefficient (-), ``lift_off`` time without contact (s).
    """
    dt = _dt(res)
    keep = res["time"] >= skip
    a = res["car.a_s"]
    aw = metrics.wk_filter(a, 1.0 / dt)
    travel_rms, travel_peak = metrics.working_space(res["car.defl"][keep])
    out = {
        "aw": metrics.rms(aw[keep]),
        "a_rms": metrics.rms(a[keep]),
        "travel_rms": travel_rms,
        "travel_peak": travel_peak,
        "dtl": metrics.dynamic_tyre_load(res["tyre.F_tyre"][keep], TyreParams().F_static),
        "lift_off": 0.0,
    }
    if "tyre.contact" in res:
        out["lift_off"] = float(np.count_nonzero(~res["tyre.contact"][keep].astype(bool)) * dt)
    return out


def iso_gd0(iso_class):
    """ISO 8608 class centre Gd(n0), m³ (for the report's scaling check)."""
    from models.road import ISO_CLASSES

    return ISO_CLASSES[iso_class]


def roll_metrics(res):
    """Peak and RMS of body (α2) and axle (α1) roll, degrees (index 8)."""
    ps, rs = metrics.roll_stats(res["car.alpha_s"])
    pu, ru = metrics.roll_stats(res["car.alpha_u"])
    return {k: float(np.degrees(v)) for k, v in
            (("body_peak", ps), ("body_rms", rs), ("axle_peak", pu), ("axle_rms", ru))}


def _sides(res):
    """Suffixes of the chambers present: ``[""]`` (quarter car) or ``["_r", "_l"]``."""
    return [""] if "controller.p_des" in res else ["_r", "_l"]


#: Largest lag searched, s: pneumatic lags are milliseconds; a longer window lets the
#: cross-correlation of step-like records wander.
MAX_LAG = 0.05


def _lag(p_des, p, dt):
    """Cross-correlation lag (s), NaN if the demand is constant or the peak is at the edge."""
    if np.ptp(p_des) == 0:
        return float("nan")
    lag = metrics.lag(p_des, p, dt, max_lag=MAX_LAG)
    return lag if abs(lag) < MAX_LAG - dt else float("nan")


def pressure_metrics(res, v_max=10.0):
    """Tracking of the chamber pressure, per chamber and for the whole run.

    Returns
    -------
    dict
        ``err_rms`` RMS of Pbdes − Pb (kPa, worst chamber), ``lag`` cross-correlation
        lag of Pb behind Pbdes (ms, worst chamber; NaN where it is not defined), ``t_sat`` time with the regulator
        command at 0 or `v_max` V (s, summed over chambers), ``air`` air used from the
        reservoir (g) and ``air_litres`` the same as free air at (P_ATM, T0), L.
    """
    dt = _dt(res)
    err, lags, t_sat = [], [], 0.0
    for s in _sides(res):
        pd, p = res[f"controller{s}.p_des"], res[f"actuator{s}.p"]
        err.append(metrics.tracking_error(pd, p))
        lags.append(_lag(pd, p, dt))
        t_sat += metrics.time_saturated(res[f"controller{s}.v_reg"], 0.0, v_max, dt, tol=1e-6)
    m = float(res["reservoir.m_used"][-1] - res["reservoir.m_used"][0])
    lag = max((x for x in lags if not np.isnan(x)), default=float("nan"))
    return {"err_rms": max(err) / 1e3, "lag": lag * 1e3, "t_sat": t_sat,
            "air": m * 1e3, "air_litres": m / RHO_FREE_AIR * 1e3}


def air_budget(res):
    """``models.metrics.air_budget`` of a pneumatic run, against the chambers' bias
    pressure ``p_atm + p_bias``."""
    return metrics.air_budget(res["time"], res["reservoir.m_used"], res["reservoir.p_supply"],
                              _PP.p_init)


#: A truck compressor's delivery, kg/s (the reservoir's default, ≈ 400 L/min free air).
COMPRESSOR = ReservoirParams().m_dot_compressor


def roll_gradient(p=None):
    """Static roll gradient of the half car's body, rad per m/s² (steady state of eqs
    5–6 under a constant lateral acceleration: ``A x + E a_y = 0``)."""
    A, _, E = half_car.state_space(p or half_car.HalfCarParams())
    return float(-np.linalg.solve(A, E[:, 0])[2])


def deg_per_g(gradient):
    """A roll gradient in rad per m/s² as degrees per g."""
    return float(np.degrees(gradient) * G)


def settling_time(t, x, band=0.05):
    """Last time ``|x|`` exceeds ``band`` times its peak, s: after it the signal stays
    within the band. The end of the record if it is still outside then."""
    a = np.abs(np.asarray(x))
    out = np.flatnonzero(a > band * a.max())
    return float(t[out[-1]]) if out.size else float(t[0])


def until(res, stop):
    """The samples of a run up to ``stop`` s (to compare runs of different lengths)."""
    keep = res["time"] <= stop + 1e-9
    return {k: (v[keep] if isinstance(v, np.ndarray) and v.shape == keep.shape else v)
            for k, v in res.items()}


def unclipped_demand(res, car):
    """The ideal actuator's demand as a chamber pressure before clipping to
    ``[Patm, P_supply]``: side suffix -> ``Patm + Pbias + F_des/Ab``, Pa."""
    names = {"": "lqr.F_des"} if car == "quarter" else {"_r": "lqr.F_r_des",
                                                         "_l": "lqr.F_l_des"}
    return {s: _PP.p_atm + _PP.p_bias + res[n] / _PP.Ab for s, n in names.items()}


def demand_beyond_range(res, car):
    """Time the ideal actuator's demand lies outside what the chamber can give, s.

    The pneumatic force is ``(Pb − Patm − Pbias) Ab`` with Patm ≤ Pb ≤ P_supply, so a
    demand below ``−Pbias Ab`` or above ``(P_supply − Patm − Pbias) Ab`` cannot be met.
    """
    dt = _dt(res)
    p_sup = float(res["reservoir.p_supply"][0]) if "reservoir.p_supply" in res else (
        _PP.p_atm + 900e3)
    lo, hi = -_PP.p_bias * _PP.Ab, (p_sup - _PP.p_atm - _PP.p_bias) * _PP.Ab
    names = ["lqr.F_des"] if car == "quarter" else ["lqr.F_r_des", "lqr.F_l_des"]
    beyond = np.zeros(res["time"].shape, dtype=bool)
    for n in names:
        beyond |= (res[n] < lo) | (res[n] > hi)
    return float(np.count_nonzero(beyond) * dt)


def force_difference_capacity(res):
    """Largest right–left force difference two chambers can give, N.

    One chamber at the supply pressure and the other vented to atmosphere:
    ``(P_supply − Patm) Ab``, with the supply pressure at the start of the run.
    """
    return (float(res["reservoir.p_supply"][0]) - _PP.p_atm) * _PP.Ab


def measured_frf(res, ms):
    """Measured responses a_s/z_r and (z_u − z_r)/z_r at the multisine's bins."""
    fs = 1.0 / _dt(res)
    u = res["road.z_r"]
    return {y: freqresp.frf_bins(u, res[var], fs, ms.period, ms.bins)
            for y, var in (("a_s", "car.a_s"), ("defl_tyre", "tyre.defl_tyre"))}


def frf_agreement(measured, ms, controlled, f_points):
    """Relative magnitude difference measured/model − 1 at given frequencies.

    Parameters
    ----------
    measured : dict
        From :func:`measured_frf`.
    ms : freqresp.Multisine
    controlled : bool
        Which model curve (LQR or passive).
    f_points : dict
        Label -> frequency, Hz; the nearest excited bin is used.

    Returns
    -------
    dict
        ``(label, output)`` -> (bin frequency in Hz, relative difference).
    """
    f = ms.freqs
    model = freqresp.model_frf(f, controlled)
    out = {}
    for label, fp in f_points.items():
        i = int(np.argmin(np.abs(f - fp)))
        for y in ("a_s", "defl_tyre"):
            out[(label, y)] = (float(f[i]), float(abs(measured[y][i]) / abs(model[y][i]) - 1))
    return out

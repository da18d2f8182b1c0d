"""Pneumatic actuator state: the chamber pressure of eq (18), integrated in time.

``Actuator`` holds the chamber pressure of one actuator and advances it over a
communication step with adaptive Dormand–Prince 5(4) sub-steps, evaluating the one copy
of the regulator, orifice and chamber model in ``pneumatic`` (eqs 12–19,
docs/physics.md §4) with the step's inputs held (``pneumatic.held_rates``).
"""
import math

from .pneumatic import chamber_height, held_rates


# Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, Solving ODEs I, Table 5.2).
_A = ((),
      (1 / 5,),
      (3 / 40, 9 / 40),
      (44 / 45, -56 / 15, 32 / 9),
      (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
      (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
      (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84))
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
# 5th- minus 4th-order weights: the local error estimate.
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


class Actuator:
    """Chamber pressure of one pneumatic actuator, integrated over communication steps.

    The state is the chamber pressure ``p`` (Pa, absolute). ``step`` holds ``v_reg`` and
    ``p_supply`` over ``[t, t+h]`` and moves the deflection linearly,
    ``defl(t+s) = defl + defl_rate·s``, so that the chamber volume and its rate agree
    (a held deflection with a non-zero rate would not conserve ``p V^γ``). When the next
    step's ``defl`` differs from that extrapolation, the difference is applied first as
    an isentropic compression, ``p ← p (V_extrapolated / V)^γ``, so that the chamber
    follows the deflection the vehicle reports and neither gains nor loses air.

    Integrator: adaptive Dormand–Prince 5(4) sub-steps with the local error estimate of
    every accepted sub-step held below ``atol + rtol·|p|`` (defaults 1e-3 Pa and 1e-9,
    i.e. about 2e-3 Pa at 1 MPa), the sub-step size carried from one call to the next.
    The flow terms are dissipative in p (only the volume term, ``γ|V̇|/V``, can grow an
    error), so the error over a communication step stays of the order of the sum of
    those local errors. Stated and tested bound: ``|p − p_exact| <= 1e-7·p + 0.1 Pa``
    over 0.2 s of fills, vents to atmosphere and regulator equilibria, moving or rigid,
    at 1 ms and 10 ms steps, against scipy's ``solve_ivp`` (DOP853, rtol 1e-10); the
    worst measured is 0.03 Pa. The sub-steps shrink automatically where the √(1 − r)
    flow law has its infinite slope (chamber reaching atmosphere or supply pressure);
    a sub-step below 1e-12 s is accepted as is. Cost: about one sub-step (7 model
    evaluations) per 1 ms step, ≈ 0.4 s for 20 s of simulated time in CPython.

    Parameters
    ----------
    params : PneumaticParams
    p0 : float, optional
        Initial chamber pressure, Pa (absolute); default ``p_init = p_atm + p_bias``.
    atol, rtol : float
        Local error tolerance of a sub-step: Pa, and relative.

    Attributes
    ----------
    p : float
        Chamber pressure, Pa (absolute).
    T : float
        Chamber temperature at the end of the last step (eq 17's isentropic law), K.
    p_supply : float or None
        Supply pressure of the last step, Pa (None before the first).
    m_dot : float
        Mean mass flow drawn from the supply over the last step, kg/s (>= 0).
    m_vented : float
        Mean mass flow vented to atmosphere over the last step, kg/s (>= 0).
    """

    def __init__(self, params, p0=None, *, atol=1e-3, rtol=1e-9):
        self.params = params
        self.p = params.p_init if p0 is None else float(p0)
        if not 0.0 < self.p < math.inf:
            raise ValueError("PneumaticActuator: initial pressure p0 must be finite and > 0 Pa, "
                             f"got {p0!r}")
        self.m_dot = 0.0
        self.m_vented = 0.0
        self.atol = atol
        self.rtol = rtol
        self.n_substeps = 0             # sub-steps taken in the last step, for diagnosis
        # chamber temperature at the end of the last step, K (T0 at p_init)
        self.T = held_rates(params, 0.0, self.p, params.h0, 0.0)(0.0, self.p)[2]
        self.p_supply = None            # supply pressure of the last step, Pa
        self._h_sub = None              # proposed next sub-step, s
        self._height_end = None         # h0 + defl extrapolated to the end of the last step

    @property
    def F_act(self):
        """Force about the preload, ``(p − p_atm − p_bias) Ab``, N (pushes apart)."""
        par = self.params
        return (self.p - par.p_atm - par.p_bias) * par.Ab

    @property
    def F_total(self):
        """Total chamber force ``(p − p_atm) Ab``, N."""
        return (self.p - self.params.p_atm) * self.params.Ab

    def step(self, v_reg, defl, defl_rate, p_supply, h):
        """Advance the chamber pressure from t to t + h, eq (18), with inputs held.

        Parameters
        ----------
        v_reg : float
            Regulator command, V (clamped to 0…v_max).
        defl, defl_rate : float
            Suspension deflection ``zs − zu`` (m) and its rate (m/s) at t.
        p_supply : float
            Supply pressure, Pa (absolute).
        h : float
            Step, s (> 0).
        """
        if not h > 0.0:
            raise ValueError(f"PneumaticActuator: step h must be > 0 s, got {h!r}")
        if not p_supply > 0.0:
            raise ValueError(f"PneumaticActuator: p_supply must be > 0 Pa, got {p_supply!r}")
        height = chamber_height(self.params, defl)
        if self._height_end is not None and height != self._height_end:
            # the deflection did not follow the last step's linear extrapolation: apply
            # the difference as the isentropic compression it is (p V^γ and mass kept)
            self.p *= (self._height_end / height) ** self.params.gamma
        self._height_end = height + defl_rate * h
        self.p_supply = p_supply = float(p_supply)
        f = held_rates(self.params, float(v_reg), p_supply, height, float(defl_rate))
        s, pb, m_in, m_out, n = 0.0, self.p, 0.0, 0.0, 0
        hs = h if self._h_sub is None else min(self._h_sub, h)
        k1 = f(0.0, pb)
        T_start = k1[2]
        while s < h:
            hh = h - s if s + hs >= h * (1.0 - 1e-12) else hs
            res = _dp54(f, s, pb, k1, hh)
            if res is None:                 # a stage went to p <= 0: shrink and retry
                hs = hh * 0.25
                continue
            p_new, k7, err, dm_in, dm_out = res
            tol = self.atol + self.rtol * max(abs(pb), abs(p_new))
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * (tol / err) ** 0.2))
            if dm_in != 0.0 and dm_out != 0.0 and hh > _H_SPLIT:
                # the flow changes sign inside: the quadrature of its two parts has a
                # kink there, so such sub-steps are kept short (rare: at a set point)
                hs = max(hh * 0.25, _H_SPLIT)
            elif err <= tol or hh < 1e-12:
                s, pb, k1, n = (h if hh == h - s else s + hh), p_new, k7, n + 1
                m_in, m_out = m_in + dm_in, m_out + dm_out
                # a final sub-step cut short to land on t + h says little about hs
                hs = max(hs, hh * fac) if hh < hs else hh * fac
            else:
                hs = hh * fac
        self._h_sub = hs
        m_in, m_out = self._reconcile(m_in, m_out, self.p * height / T_start,
                                      pb * self._height_end / k1[2])
        self.p, self.T, self.n_substeps = pb, k1[2], n
        self.m_dot, self.m_vented = m_in / h, m_out / h

    def _reconcile(self, m_in, m_out, q_start, q_end):
        """Mass filled and vented over a step (kg, both >= 0) from the chamber's own mass.

        Eq (18) with the isentropic temperature conserves the chamber's mass
        ``Ab p h / (R Tb)`` exactly (its rate is ṁ), so the net flow of a step is that
        mass's change, ``q`` being ``p h / Tb`` at its start and end. The sub-steps'
        quadrature of ṁ has a negative weight (Dormand–Prince's b5) and can come out
        slightly negative where the flow starts or stops; it is used only to split a
        step that both filled and vented.
        """
        if m_in == 0.0 and m_out == 0.0:
            return 0.0, 0.0                 # every stage had no flow
        par = self.params
        net = par.Ab / par.R * (q_end - q_start)
        if m_out == 0.0:
            return max(net, 0.0), 0.0       # filled only; below 0 by rounding: nothing
        if m_in == 0.0:
            return 0.0, max(-net, 0.0)      # vented only
        m_out = max(m_out, 0.0)
        m_in = m_out + net
        return (m_in, m_out) if m_in >= 0.0 else (0.0, -net)


#: Longest sub-step over which the flow may change sign (fill to vent or back), s: its
#: quadrature's split into the two parts errs by about ṁ' h², ~1e-11 kg at 1 µs.
_H_SPLIT = 1e-6

# the tableau as plain floats for _dp54 (a Python local is the fastest name)
(_A21,), (_A31, _A32), (_A41, _A42, _A43), (_A51, _A52, _A53, _A54), \
    (_A61, _A62, _A63, _A64, _A65), (_B1, _, _B3, _B4, _B5, _B6) = _A[1:]
_C2, _C3, _C4, _C5 = _C[1:5]
_E1, _, _E3, _E4, _E5, _E6, _E7 = _E


def _dp54(f, s, pb, k1, hh):
    """One Dormand–Prince sub-step of ``ṗ = f(s, p)[0]`` from ``(s, pb)`` over ``hh``.

    ``k1 = f(s, pb)``. Returns ``(p, f at the end, error estimate, mass filled, mass
    vented)``, or None if a stage went to ``p <= 0`` (the caller shrinks the sub-step).
    The masses are the 5th-order quadrature of the mass flow's positive and negative
    parts over the sub-step.
    """
    d1 = k1[0]
    k2 = f(s + _C2 * hh, pb + hh * _A21 * d1)
    if k2 is None:
        return None
    d2 = k2[0]
    k3 = f(s + _C3 * hh, pb + hh * (_A31 * d1 + _A32 * d2))
    if k3 is None:
        return None
    d3 = k3[0]
    k4 = f(s + _C4 * hh, pb + hh * (_A41 * d1 + _A42 * d2 + _A43 * d3))
    if k4 is None:
        return None
    d4 = k4[0]
    k5 = f(s + _C5 * hh, pb + hh * (_A51 * d1 + _A52 * d2 + _A53 * d3 + _A54 * d4))
    if k5 is None:
        return None
    d5 = k5[0]
    k6 = f(s + hh, pb + hh * (_A61 * d1 + _A62 * d2 + _A63 * d3 + _A64 * d4 + _A65 * d5))
    if k6 is None:
        return None
    d6 = k6[0]
    p_new = pb + hh * (_B1 * d1 + _B3 * d3 + _B4 * d4 + _B5 * d5 + _B6 * d6)
    k7 = f(s + hh, p_new)
    if k7 is None:
        return None
    err = abs(hh * (_E1 * d1 + _E3 * d3 + _E4 * d4 + _E5 * d5 + _E6 * d6 + _E7 * k7[0]))
    # the positive and negative parts of the flow, in the order of the weights
    fill = vent = 0.0
    for w, m in ((_B1, k1[1]), (_B3, k3[1]), (_B4, k4[1]), (_B5, k5[1]), (_B6, k6[1])):
        if m > 0.0:
            fill += w * m
        elif m < 0.0:
            vent += w * m
    return p_new, k7, err, hh * fill, -hh * vent

"""Pressure control law, eqs (20)–(23): the inverse of eq (12), the continuous-time
error decay e^(−C t), the sampled law's per-step ratio, and the Ṗdes filter."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lfilter

from models.actuator import Actuator
from models.pneumatic import PneumaticParams
from models.pressure_control import (PressureControlParams, PressureController,
                                     regulator_voltage, required_area)
from tests.pneumatic_reference import (chamber_mass_flow, chamber_temperature,
                                       pressure_rate, regulator_area)

PAR, CTL = PneumaticParams(), PressureControlParams()
PATM, K, AB, C = PAR.p_atm, PAR.k_reg, PAR.Ab, CTL.C
P_BIAS = PATM + PAR.p_bias
PS = 1.0e6


def test_defaults_are_pinned():
    """The tests below take C and tau_d from the defaults, so pin those here: C = 400 1/s
    is Table III (docs/physics.md §5). tau_d = 2 ms, the filter of the Ṗbdes estimate, is
    the value models/pressure_control.py ships; docs/physics.md §5 does not state it, but
    its overshoot sizes were measured with it (tests/test_pneumatic_rate.py types in both)."""
    assert PressureControlParams().C == 400.0
    assert PressureControlParams().tau_d == 0.002


def eq12(v, pb):
    """Eq (12) as printed, Pset = 90 kPa/V · Vreg (no clamps)."""
    return K * (90e3 * v + PATM - pb) / (90e3 * v + PATM)


@pytest.mark.parametrize("pb", [1.5e5, 5.5e5, 9.0e5])
def test_voltage_formula_substituted_back_into_eq12(pb):
    for AP in np.linspace(-0.99 * K, 0.99 * K, 41):
        v = regulator_voltage(PAR, AP, pb)
        if 0.0 < v < PAR.v_max:
            assert eq12(v, pb) == pytest.approx(AP, rel=1e-10, abs=1e-16)
            assert regulator_area(PAR, v, pb) == pytest.approx(AP, rel=1e-10, abs=1e-16)
        elif v == 0.0:      # asks for more exhaust than 0 V gives
            assert AP <= eq12(0.0, pb) + 1e-15
        else:               # asks for more supply than 10 V gives
            assert AP >= eq12(PAR.v_max, pb) - 1e-15
    assert regulator_voltage(PAR, K, pb) == PAR.v_max


def rate_of_flow(m_dot, pb, height, rate):
    """Eq (18) of the reference: the pressure rate a mass flow m_dot gives, Pa/s."""
    Tb = chamber_temperature(PAR, pb)
    return pressure_rate(PAR, pb, Tb, m_dot, AB * height, AB * rate)


@pytest.mark.parametrize("m_dot, pb", [(0.05, 3e5), (0.05, 9e5), (-0.05, 5e5), (-0.01, 1.4e5)])
@pytest.mark.parametrize("height, rate", [(0.1, 0.0), (0.08, 0.3), (0.13, -0.5)])
def test_required_area_passes_the_flow(m_dot, pb, height, rate):
    """The opening asked for a pressure rate passes the flow that gives that rate: eq (18)
    solved for ṁ and the orifice law for AP, by the reference's equations."""
    AP = required_area(PAR, rate_of_flow(m_dot, pb, height, rate), pb, PS, height, rate)
    assert abs(AP) < K
    assert chamber_mass_flow(PAR, AP, pb, PS) == pytest.approx(m_dot, rel=1e-12)


def test_required_area_saturates():
    def area(m_dot, pb):
        return required_area(PAR, rate_of_flow(m_dot, pb, 0.1, 0.0), pb, PS, 0.1, 0.0)
    assert area(10.0, 5e5) == K          # more than any opening passes
    assert area(0.01, 1.1e6) == K        # supply below chamber
    assert area(-0.01, 0.9 * PATM) == -K  # chamber below atmosphere


def closed_loop(F_des, defl_fn, t_end):
    """Law evaluated continuously inside one ODE with the actuator model (solve_ivp)."""
    ctl = PressureController(CTL, PAR)
    volts = []

    def rhs(t, y):
        pb = y[0]
        defl, rate = defl_fn(t)
        v, _ = ctl.output(F_des, pb, defl, rate, PS)
        volts.append(v)
        m = chamber_mass_flow(PAR, regulator_area(PAR, v, pb), pb, PS)
        V = AB * (PAR.h0 + defl)
        return [pressure_rate(PAR, pb, chamber_temperature(PAR, pb), m, V, AB * rate)]

    t = np.linspace(0.0, t_end, 200)
    sol = solve_ivp(rhs, (0.0, t_end), [P_BIAS], t_eval=t, method="DOP853",
                    rtol=1e-10, atol=1e-6)
    return t, sol.y[0], ctl.desired_pressure(F_des, PS), np.array(volts)


def rigid(t):
    return 0.0, 0.0


def bouncing(t):
    return 0.02 * math.sin(2 * math.pi * 3 * t), 0.02 * 2 * math.pi * 3 * math.cos(2 * math.pi * 3 * t)


@pytest.mark.parametrize("dp", [+30e3, -30e3])
@pytest.mark.parametrize("motion", [rigid, bouncing])
def test_continuous_error_decays_with_time_constant_1_over_C(dp, motion):
    t, p, p_des, volts = closed_loop(dp * AB, motion, 5.0 / C)
    assert np.all((volts > 0.0) & (volts < PAR.v_max))     # valve never saturated
    e = p_des - p
    assert np.all(e / e[0] > 0)                            # no overshoot
    rate = -np.polyfit(t, np.log(e / e[0]), 1)[0]
    assert rate == pytest.approx(C, rel=0.01)
    assert e[-1] / e[0] == pytest.approx(math.exp(-5.0), rel=0.01)


def sampled_errors(dp, h, n=8):
    act, ctl, errs = Actuator(PAR), PressureController(CTL, PAR), []
    for _ in range(n):
        v, p_des = ctl.output(dp * AB, act.p, 0.0, 0.0, PS)
        errs.append(p_des - act.p)
        act.step(v, 0.0, 0.0, PS, h)
        ctl.advance(h)
    e = np.array(errs)
    return e[1:] / e[:-1]


def held_voltage_ratio(h, p_star):
    """Per-step ratio with the voltage held: the regulator's own pole λ slows the step.

    ṗ = G·AP with AP = k (P* − p)/P* (eq 12 near its set-point P*), G the choked fill
    gain γ R Tb Cd ps sqrt(γ/(R T0)) (2/(γ+1))^((γ+1)/(2(γ−1))) / V, so λ = G k / P* and
    e(k+1)/e(k) = 1 − C (1 − e^(−λh)) / λ, which tends to 1 − C h for λh → 0.
    """
    g, r, t0 = PAR.gamma, PAR.R, PAR.T0
    tb = t0 * (p_star / PS) ** ((g - 1) / g)
    flux = PAR.Cd * PS * math.sqrt(g / (r * t0)) * (2 / (g + 1)) ** ((g + 1) / (2 * (g - 1)))
    lam = g * r * tb * flux * K / (AB * PAR.h0) / p_star
    return 1.0 - C * (1.0 - math.exp(-lam * h)) / lam


def test_sampled_law_at_1ms_converges_like_1_minus_Ch():
    for dp in (+20e3, -20e3):
        ratios = sampled_errors(dp, 1e-3)
        assert np.all(np.abs(ratios - (1 - C * 1e-3)) < 0.05), ratios
    assert sampled_errors(+20e3, 1e-3) == pytest.approx(held_voltage_ratio(1e-3, P_BIAS + 20e3), abs=0.02)


def test_sampled_law_at_5ms_oscillates_and_at_10ms_diverges():
    for dp in (+20e3, -20e3):
        ratios = sampled_errors(dp, 5e-3)
        assert np.all(ratios < -0.6), ratios                 # sign flips every step, slow decay
        assert np.all(sampled_errors(dp, 1e-2)[:2] < -1.0)   # grows until the valve saturates
    assert sampled_errors(+20e3, 5e-3) == pytest.approx(held_voltage_ratio(5e-3, P_BIAS + 20e3), abs=0.1)


def test_demand_rate_filter_is_backward_euler_of_s_over_tau_s_plus_1():
    h, tau = 1e-3, CTL.tau_d
    rng = np.random.default_rng(1)
    forces = np.cumsum(rng.normal(0.0, 50.0, 300))
    ctl, rates = PressureController(CTL, PAR), []
    for F in forces:
        ctl.output(F, P_BIAS, 0.0, 0.0, PS)
        rates.append(ctl.p_des_rate)
        ctl.advance(h)
    p_des = P_BIAS + forces / AB
    expect = lfilter([1.0, -1.0], [tau + h, -tau], p_des - p_des[0])
    assert np.allclose(rates, expect, rtol=1e-9, atol=1e-6)
    ramp = PressureController(CTL, PAR)                    # a ramp's slope, exactly
    for k in range(200):
        ramp.advance(h)
        ramp.output(1000.0 * k * h, P_BIAS, 0.0, 0.0, PS)
    assert ramp.p_des_rate == pytest.approx(1000.0 / AB, rel=1e-9)


def test_saturation_is_sane_and_leaves_no_memory():
    ctl = PressureController(CTL, PAR)
    v, p_des = ctl.output(1e6, P_BIAS, 0.0, 0.0, PS)        # beyond the supply
    assert p_des == PS and v == PAR.v_max
    for _ in range(50):
        ctl.advance(1e-3)
        v, p_des = ctl.output(-1e6, P_BIAS, 0.0, 0.0, PS)   # below atmosphere
    assert p_des == PATM and 0.0 <= v < 3.0
    assert regulator_area(PAR, v, P_BIAS) == -K               # full exhaust, clamped
    fresh = PressureController(CTL, PAR)
    assert ctl.output(-1e6, P_BIAS, 0.0, 0.0, PS) == fresh.output(-1e6, P_BIAS, 0.0, 0.0, PS)


def test_clipped_says_when_the_demand_is_beyond_the_chambers_range():
    """The chamber gives (p − Patm − Pbias) Ab with Patm <= p <= P_supply: a demand
    beyond −Pbias Ab or (P_supply − Patm − Pbias) Ab is clipped, and said so."""
    ctl = PressureController(CTL, PAR)
    for F, clipped in ((0.0, False), (-0.99 * 450e3 * AB, False), (-1.01 * 450e3 * AB, True),
                       ((PS - PATM - 450e3) * AB * 0.99, False),
                       ((PS - PATM - 450e3) * AB * 1.01, True)):
        ctl.output(F, P_BIAS, 0.0, 0.0, PS)
        assert ctl.clipped is clipped, F

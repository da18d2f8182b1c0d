"""Pneumatic actuator, eqs (12)–(19): flow law against textbook formulas, the chamber
against its conservation laws, and the integrator against scipy's solve_ivp."""
import copy
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.actuator import Actuator
from models.pneumatic import ChamberVolumeError, PneumaticParams
from tests.pneumatic_reference import (
    chamber_mass_flow, chamber_temperature, chamber_volume, critical_ratio,
    orifice_mass_flow, pressure_rate, regulator_area)

PAR = PneumaticParams()
G, R, CD, T0, PATM = PAR.gamma, PAR.R, PAR.Cd, PAR.T0, PAR.p_atm


def textbook_choked(A, pu, Tu):
    """Choked nozzle flow, e.g. Anderson, Modern Compressible Flow, eq (5.21), with Cd."""
    return CD * A * pu / math.sqrt(Tu) * math.sqrt(G / R * (2 / (G + 1)) ** ((G + 1) / (G - 1)))


def paper_eq16(A, po, To, pb):
    """Eq (16) as printed: Po AP Cd sqrt(2γ/(γ−1) / (R To)) sqrt((Pb/Po)^(2/γ) − ...)."""
    r = pb / po
    return po * A * CD * math.sqrt(2 * G / (G - 1) / (R * To)) * math.sqrt(
        r ** (2 / G) - r ** ((G + 1) / G))


def test_critical_ratio_is_0528():
    assert PAR.r_crit == pytest.approx(0.528282, abs=1e-6)
    assert critical_ratio(PAR) == PAR.r_crit


@pytest.mark.parametrize("r", [0.05, 0.2, 0.4, 0.52])
def test_choked_branch_is_textbook_formula(r):
    pu, Tu, A = 1.0e6, 298.0, 1.3e-4
    assert orifice_mass_flow(PAR, A, pu, Tu, r * pu) == pytest.approx(
        textbook_choked(A, pu, Tu), rel=1e-12)


@pytest.mark.parametrize("r", [0.54, 0.7, 0.9, 0.999])
def test_unchoked_branch_is_eq16(r):
    pu, Tu, A = 8.0e5, 260.0, 2.0e-4
    assert orifice_mass_flow(PAR, A, pu, Tu, r * pu) == pytest.approx(
        paper_eq16(A, pu, Tu, r * pu), rel=1e-12)


def test_flow_continuous_at_critical_ratio():
    pu, Tu, A = 1.0e6, 298.0, 2.5e-4
    below = orifice_mass_flow(PAR, A, pu, Tu, pu * PAR.r_crit * (1 - 1e-12))
    above = orifice_mass_flow(PAR, A, pu, Tu, pu * PAR.r_crit * (1 + 1e-12))
    assert abs(above - below) / below < 1e-9
    assert above == pytest.approx(textbook_choked(A, pu, Tu), rel=1e-9)


def test_no_flow_against_pressure():
    assert orifice_mass_flow(PAR, 1e-4, 5e5, 298.0, 5e5) == 0.0
    assert orifice_mass_flow(PAR, 1e-4, 5e5, 298.0, 6e5) == 0.0


@pytest.mark.parametrize("pb, branch", [(3.0e5, "choked"), (8.0e5, "unchoked")])
def test_fill_direction_upstream_is_supply(pb, branch):
    ps, A = 1.0e6, 1.0e-4
    expect = textbook_choked(A, ps, T0) if branch == "choked" else paper_eq16(A, ps, T0, pb)
    assert chamber_mass_flow(PAR, A, pb, ps) == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("pb, branch", [(5.0e5, "choked"), (1.5e5, "unchoked")])
def test_vent_direction_upstream_is_chamber(pb, branch):
    ps, A = 1.0e6, 1.0e-4
    Tb = T0 * (pb / (PATM + 450e3)) ** ((G - 1) / G)    # isentrope through the rest state
    expect = textbook_choked(A, pb, Tb) if branch == "choked" else paper_eq16(A, pb, Tb, PATM)
    assert chamber_mass_flow(PAR, -A, pb, ps) == pytest.approx(-expect, rel=1e-12)
    assert chamber_mass_flow(PAR, -A, 0.99 * PATM, ps) == 0.0


def test_regulator_area_eq12_and_clamps():
    pb, v = 5.0e5, 6.0
    p_set = 90e3 * v + PATM
    assert regulator_area(PAR, v, pb) == pytest.approx(2.5e-4 * (p_set - pb) / p_set, rel=1e-12)
    assert regulator_area(PAR, 0.0, 9e5) == -PAR.k_reg     # formula gives −7.9 k
    assert regulator_area(PAR, 25.0, pb) == regulator_area(PAR, 10.0, pb)
    assert regulator_area(PAR, -3.0, pb) == regulator_area(PAR, 0.0, pb)
    assert regulator_area(PAR, (pb - PATM) / 90e3, pb) == pytest.approx(0.0, abs=1e-18)


def test_temperature_volume_rate():
    assert chamber_temperature(PAR, PATM + 450e3) == T0
    assert chamber_temperature(PAR, 0.5 * (PATM + 450e3)) == pytest.approx(T0 * 0.5 ** (0.4 / 1.4))
    assert chamber_volume(PAR, 0.02) == pytest.approx(0.0129 * 0.12)
    # rigid chamber: ṗ V = γ R T ṁ (eq 18 with V̇ = 0)
    assert pressure_rate(PAR, 5e5, 250.0, 0.1, 1e-3, 0.0) == pytest.approx(1.4 * 287 * 250 * 0.1 / 1e-3)


def test_volume_guard_is_one_line_error():
    with pytest.raises(ChamberVolumeError, match="defl") as info:
        Actuator(PAR).step(5.0, -0.1, 0.0, 1e6, 1e-3)
    assert "\n" not in str(info.value)


def test_no_flow_means_no_temperature_change():
    """At rest (regulator at its set point p_atm + p_bias: no opening, rigid chamber) the
    chamber keeps T0 and its pressure, bit for bit, however the supply drains: the
    isentrope goes through the chamber's own initial state. Referred to the live supply
    (the paper read literally) T would jump to T0 (551 kPa / 1 MPa)^(2/7) = 251 K in the
    first step with no air moving."""
    act = Actuator(PAR)
    assert act.T == T0
    v_rest = PAR.p_bias / PAR.kpa_per_volt                     # 5 V: Pset = p_bias
    for ps in np.linspace(1.0e6, 6.0e5, 200):
        act.step(v_rest, 0.0, 0.0, ps, 1e-3)
        assert (act.p, act.T, act.m_dot, act.m_vented) == (PATM + 450e3, T0, 0.0, 0.0)


@pytest.mark.parametrize("rate", [0.0, -0.05])
def test_vent_never_takes_the_chamber_below_atmosphere(rate):
    """Venting at 0 V from the preload, rigid or compressed: the pressure falls to
    atmosphere and never below it, at every step."""
    act, defl, out = Actuator(PAR), 0.0, []
    for _ in range(1500):
        act.step(0.0, defl, rate, 1.0e6, 1e-3)
        defl += rate * 1e-3
        out.append(act.p)
    out = np.array(out)
    assert out.min() >= PATM
    assert out[-1] - PATM < 0.02 * PAR.p_bias            # it did vent (from 450 kPa gauge)


def test_no_flow_at_equal_pressures_exactly():
    """Chamber at atmosphere with the exhaust commanded, and at the supply pressure with
    the supply commanded: no flow and no pressure change, exactly."""
    for p0, v, ps in ((PATM, 0.0, 1.0e6), (8.0e5, 10.0, 8.0e5)):
        act = Actuator(PAR, p0=p0)
        for _ in range(50):
            act.step(v, 0.0, 0.0, ps, 1e-3)
            assert (act.p, act.m_dot, act.m_vented) == (p0, 0.0, 0.0)


def run_actuator(act, schedule, h, ps):
    """Step an actuator through (v_reg, defl, defl_rate) per step; return p at each end."""
    out = []
    for v, defl, rate in schedule:
        act.step(v, defl, rate, ps, h)
        out.append(act.p)
    return np.array(out)


def motion(n, h, amp, f, consistent=False):
    """Sinusoidal deflection at step starts with its rate: (defl, rate).

    ``consistent`` makes it piecewise linear (defl[k+1] = defl[k] + rate[k] h), which is
    what the actuator extrapolates; otherwise it is the sampled sine, which is not.
    """
    t = np.arange(n) * h
    rate = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    if consistent:
        return np.concatenate([[0.0], np.cumsum(rate * h)[:-1]]), rate
    return amp * np.sin(2 * np.pi * f * t), rate


def test_shut_valve_is_isentropic_and_conserves_mass():
    # supply below the chamber and the regulator on "fill": no flow through either port
    ps, h, n = 3.0e5, 1e-3, 400
    defl, rate = motion(n, h, 0.03, 2.5)
    act = Actuator(PAR)
    p0, V0 = act.p, chamber_volume(PAR, 0.0)
    for k in range(n):
        act.step(10.0, defl[k], rate[k], ps, h)
        # the end volume is the extrapolated one; the sampled sine differs from it,
        # which the next step applies as an isentropic jump
        V = PAR.Ab * (PAR.h0 + defl[k] + rate[k] * h)
        # p V^γ is what eq (18) conserves with ṁ = 0; with the isentropic Tb at fixed p0
        # the mass p V / (R Tb) ∝ (p V^γ)^(1/γ) is then conserved too
        assert act.p * V ** G == pytest.approx(p0 * V0 ** G, rel=1e-6)
        m = act.p * V / (R * chamber_temperature(PAR, act.p))
        assert m == pytest.approx(p0 * V0 / (R * chamber_temperature(PAR, p0)), rel=1e-6)
        assert act.m_dot == 0.0 and act.m_vented == 0.0


def test_mass_balance_with_flow():
    # with a constant supply pressure, d/dt [p V / (R Tb)] = ṁ exactly (derived from
    # eq 18), so the chamber mass change equals the air drawn minus the air vented
    ps, h, n = 1.0e6, 1e-3, 300
    defl, rate = motion(n, h, 0.02, 3.0)
    act = Actuator(PAR)
    mass = lambda p, V: p * V / (R * chamber_temperature(PAR, p))  # noqa: E731
    m_start, drawn = mass(act.p, chamber_volume(PAR, 0.0)), 0.0
    for k in range(n):
        v = 8.0 if (k // 50) % 2 == 0 else 1.0         # alternately fill and vent
        act.step(v, defl[k], rate[k], ps, h)
        drawn += (act.m_dot - act.m_vented) * h
    m_end = mass(act.p, PAR.Ab * (PAR.h0 + defl[-1] + rate[-1] * h))
    assert m_end - m_start == pytest.approx(drawn, rel=1e-7, abs=1e-10)
    assert abs(drawn) > 1e-4      # the test moved real air


def test_draw_is_never_negative_where_the_fill_stops():
    """Issue 14: on an ISO 8608 class C road the reservoir got m_dot = -2.8e-8 kg/s at
    t = 20.976 s and the run died. The state of the actuator three steps before and
    its inputs of those steps, from that run: the fill stops at the supply pressure
    (400.5 kPa) inside the last step, where the quadrature of ṁ (Dormand-Prince's b5
    is negative) came out below zero. The draw is the chamber's own mass change."""
    act = Actuator(PAR)
    act.p, act._h_sub, act._height_end = (400481.7986448755, 0.0003628946810353418,
                                          0.10235512220455276)
    for v, defl, rate, ps in ((5.962046754164955, 0.0023512029832414385,
                               0.018790809171909867, 400509.4108485997),
                              (4.7922252052121905, 0.002365852829396174,
                               0.010608609442415068, 400508.03751725657),
                              (3.6491636073118037, 0.0023720763587700153,
                               0.001946265485479881, 400507.1249462423)):
        act.step(v, defl, rate, ps, 1e-3)
        assert act.m_dot >= 0.0 and act.m_vented == 0.0


def test_fill_and_vent_in_one_step_are_split_and_balance_exactly():
    """Across the regulator's set point (fill, then vent as the chamber is compressed)
    both parts are >= 0 and drawn − vented is the chamber's mass change to rounding."""
    ps, h, n = 1.4e6, 1e-3, 300
    act = Actuator(PAR)
    mass = lambda p, height: p * PAR.Ab * height / (R * chamber_temperature(PAR, p))  # noqa
    m0, net, both = mass(act.p, PAR.h0), 0.0, 0
    for k in range(n):
        act.step(10.0, -0.04 * k * h, -0.04, ps, h)
        assert act.m_dot >= 0.0 and act.m_vented >= 0.0
        net += (act.m_dot - act.m_vented) * h
        both += act.m_dot > 0.0 and act.m_vented > 0.0
    assert both >= 1                                   # a step did both
    assert mass(act.p, PAR.h0 - 0.04 * n * h) - m0 == pytest.approx(net, rel=1e-12)


def reference(p0, schedule, h, ps):
    """solve_ivp (DOP853, rtol 1e-10) over each step with the same held inputs."""
    out, p = [], p0
    for v, defl, rate in schedule:
        def rhs(s, y, v=v, defl=defl, rate=rate):
            pb = y[0]
            V = PAR.Ab * (PAR.h0 + defl + rate * s)
            m = chamber_mass_flow(PAR, regulator_area(PAR, v, pb), pb, ps)
            return [pressure_rate(PAR, pb, chamber_temperature(PAR, pb), m, V, PAR.Ab * rate)]
        sol = solve_ivp(rhs, (0.0, h), [p], method="DOP853", rtol=1e-10, atol=1e-8)
        p = sol.y[0, -1]
        out.append(p)
    return np.array(out)


def cases(h):
    n = int(round(0.2 / h))
    defl, rate = motion(n, h, 0.02, 2.0, consistent=True)
    v_eq = (PAR.p_atm + PAR.p_bias - PATM) / 90e3             # regulator equilibrium
    t = np.arange(n) * h
    return {
        "fill": [(9.0, 0.0, 0.0)] * n,
        "vent_to_atmosphere": [(0.0, d, r) for d, r in zip(0.5 * defl, 0.5 * rate)],
        "through_equilibrium": [(v_eq + 0.8 * math.sin(2 * np.pi * 7 * tk), d, r)
                                for tk, d, r in zip(t, defl, rate)],
        "moving_fill": [(7.0, d, r) for d, r in zip(defl, rate)],
        "rigid_vent": [(2.0, 0.0, 0.0)] * n,
    }


@pytest.mark.parametrize("h", [1e-3, 1e-2])
@pytest.mark.parametrize("case", ["fill", "vent_to_atmosphere", "through_equilibrium",
                                  "moving_fill", "rigid_vent"])
def test_integrator_within_stated_bound_of_solve_ivp(case, h):
    sched, ps = cases(h)[case], 1.0e6
    act = Actuator(PAR)
    got = run_actuator(act, sched, h, ps)
    want = reference(PAR.p_atm + PAR.p_bias, sched, h, ps)
    assert np.ptp(want) > 1e4                                   # the pressure really moved
    assert np.all(np.abs(got - want) <= 1e-7 * want + 0.1), np.max(np.abs(got - want))


def test_state_is_deep_copyable():
    act = Actuator(PAR)
    act.step(8.0, 0.0, 0.1, 1e6, 1e-3)
    twin = copy.deepcopy(act)
    for a in (act, twin):
        a.step(3.0, 1e-4, 0.1, 1e6, 1e-3)
    assert twin.p == act.p and twin.m_dot == act.m_dot


def test_outputs():
    act = Actuator(PAR, p0=PATM + 5e5)
    assert act.F_act == pytest.approx(5e4 * 0.0129)
    assert act.F_total == pytest.approx(5e5 * 0.0129)
    act.step(9.0, 0.0, 0.0, 1e6, 1e-3)
    assert act.m_dot > 0 and act.m_vented == 0.0
    assert act.T == pytest.approx(T0 * (act.p / (PATM + 450e3)) ** (0.4 / 1.4))

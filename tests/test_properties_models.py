"""Property-based tests (hypothesis) of the physics in models/.

Each property is checked against an independent source, never against models/ itself: a
closed form, a conservation law or invariant of the exact solution, scipy, or
python-control. Every test fixes its own settings (``derandomize=True``, no deadline), so
a run is reproducible and a hypothesis profile that tests/conftest.py may load does not
change what these tests draw.

- ZOH (models/linear.py): ``zoh`` equals scipy's ``cont2discrete(method='zoh')`` and
  satisfies ``A Bd = (Ad − I) B``; ``LinearUnit.step`` has the semigroup property.
- Orifice and chamber (models/pneumatic.py): the one implementation equals the readable
  composition of eqs (12)-(19) (tests/pneumatic_reference.py) bit for bit on every
  branch; that flow law equals the textbook energy-equation and sonic-throat forms for
  any γ, is continuous at the critical ratio, monotone in the pressures, independent of
  the downstream pressure when choked, and ``chamber_mass_flow`` flows only down the
  pressure difference.
- Chamber (models/actuator.py): with no flow ``p V^γ`` is invariant over any volume
  history; a held step is within the docstring's bound of solve_ivp and of two half
  steps; the chamber's mass changes by exactly what the attributes say was drawn/vented.
- Reservoir (models/reservoir.py): mass balance and compressor hysteresis invariants.
- LQR (models/lqr.py): K equals python-control's, the closed loop is Hurwitz, P is the
  closed-loop cost (Lyapunov) and no nearby gain costs less; unstabilizable pairs raise.
- Metrics (models/metrics.py): closed forms of sampled sines and constants; lag of a shift.
"""
import math

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from models import metrics
from models.actuator import Actuator
from models.linear import LinearUnit, affine_function, zoh
from models.lqr import LqrError, lqr
from models.pneumatic import PneumaticParams, chamber_law, held_rates
from models.reservoir import Reservoir, ReservoirParams
from tests import pneumatic_reference as ref
from tests.pneumatic_reference import (chamber_mass_flow, chamber_temperature,
                                       orifice_mass_flow, pressure_rate, regulator_area)


def fixed(n):
    """Per-test settings: n examples, reproducible (derandomize), no deadline, no database."""
    return settings(max_examples=n, deadline=None, derandomize=True, database=None)


def rng(seed):
    return np.random.default_rng(seed)


SEEDS = st.integers(0, 2**32 - 1)


def approx(x, rel):
    return pytest.approx(x, rel=rel, abs=0.0)


def log_uniform(lo, hi):
    """A float between lo and hi (> 0), spread evenly over the decades."""
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


# --------------------------------------------------------------------------- ZOH

@st.composite
def linear_systems(draw):
    """(A, B, kind): stable, skew (purely imaginary poles) or with an integrator pole."""
    n, m = draw(st.integers(1, 5)), draw(st.integers(1, 3))
    kind = draw(st.sampled_from(["stable", "skew", "integrator"]))
    scale = draw(log_uniform(0.1, 1e3))          # rad/s: |A h| from 1e-6 to ~30
    g = rng(draw(SEEDS))
    M = g.uniform(-1.0, 1.0, (n, n))

    def stable(M):
        margin = draw(st.floats(0.01, 1.0))
        return M - (max(np.linalg.eigvals(M).real) + margin) * np.eye(M.shape[0])

    if kind == "stable":
        A = stable(M)
    elif kind == "skew":
        A = 0.5 * (M - M.T)
    else:                                        # [[0, c], [0, A_stable]]: poles 0 and stable
        A = np.zeros((n, n))
        A[0, 1:] = M[0, 1:]
        if n > 1:
            A[1:, 1:] = stable(M[1:, 1:])
    return scale * A, g.uniform(-1.0, 1.0, (n, m)), kind


STEPS = log_uniform(1e-5, 1e-2)


@fixed(150)
@given(sys=linear_systems(), h=STEPS)
def test_zoh_equals_cont2discrete(sys, h):
    A, B, _ = sys
    n, m = B.shape
    Ad, Bd = zoh(A, B, h)
    Ad_ref, Bd_ref, *_ = cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))), h,
                                       method="zoh")
    assert np.max(np.abs(Ad - Ad_ref)) <= 1e-10 * np.max(np.abs(Ad_ref))
    assert np.max(np.abs(Bd - Bd_ref)) <= 1e-10 * np.max(np.abs(Bd_ref))
    # Bd = ∫₀ʰ e^{Aτ} dτ B obeys A Bd = (e^{Ah} − I) B for any A, singular or not; with
    # e^{Ah} from the n×n expm, not from the augmented matrix the two above share
    E = scipy.linalg.expm(A * h)
    lhs, rhs = A @ Bd, (E - np.eye(n)) @ B
    scale = np.abs(A) @ np.abs(Bd) + np.abs(E) @ np.abs(B)
    assert np.all(np.abs(lhs - rhs) <= 1e-12 * np.max(scale) + 1e-10 * np.abs(rhs))


@fixed(80)
@given(sys=linear_systems(), h=STEPS, seed=SEEDS)
def test_linear_unit_step_is_a_semigroup(sys, h, seed):
    """One step of h equals two steps of h/2 with the input held (exact flow property)."""
    A, B, _ = sys
    n, m = B.shape
    g = rng(seed)
    x0, u = g.uniform(-1.0, 1.0, n), g.uniform(-1.0, 1.0, m)
    C, D = np.eye(n), np.zeros((n, m))
    whole, halves = LinearUnit(A, B, C, D, x0=x0), LinearUnit(A, B, C, D, x0=x0)
    halves.step(u, h)                 # its cache now holds h: the halves must not reuse it
    halves.x = x0
    x_whole = whole.step(u, h)
    halves.step(u, h / 2)
    x_halves = halves.step(u, h / 2)
    Ad, Bd, *_ = cont2discrete((A, B, C, D), h, method="zoh")
    scale = np.max(np.abs(Ad) @ np.abs(x0) + np.abs(Bd) @ np.abs(u))
    assert np.max(np.abs(x_whole - x_halves)) <= 1e-10 * scale


@fixed(80)
@given(rows=st.integers(1, 9).flatmap(lambda p: st.integers(1, 5).flatmap(
    lambda n: st.integers(0, 3).flatmap(lambda m: st.tuples(
        st.just((n, m)),
        st.lists(st.lists(st.one_of(st.just(0.0), st.floats(-1e6, 1e6)),
                          min_size=n + m, max_size=n + m), min_size=p, max_size=p))))),
       seed=SEEDS)
def test_compiled_affine_map_is_the_matrix_product(rows, seed):
    """affine_function against numpy: the same products (zeros left out) and sums."""
    (n, m), M = rows
    g = rng(seed)
    x, u = list(g.uniform(-1.0, 1.0, n)), list(g.uniform(-1.0, 1.0, m))
    got = affine_function(M, n, m)(x, u)
    M = np.array(M)
    want = M @ np.array(x + u)
    scale = np.abs(M) @ np.abs(np.array(x + u))
    assert len(got) == len(M)
    assert np.all(np.abs(np.array(got) - want) <= (n + m) * np.finfo(float).eps * scale)


def test_compiled_affine_map_sums_from_zero_and_takes_non_finite_constants():
    import math as _math

    f = affine_function([[-2.0, 0.0], [_math.inf, 1.0], [_math.nan, 0.0]], 1, 1)
    y = f([0.0], [3.0])
    assert y[0] == 0.0 and _math.copysign(1.0, y[0]) == 1.0   # 0.0 + (-0.0), as sum()
    assert y[1] != y[1]                                         # inf * 0 is nan
    assert _math.isnan(y[2])
    assert f([1.0], [3.0])[1] == _math.inf


# ----------------------------------------------------------------------- orifice

PARAMS = st.builds(PneumaticParams, gamma=st.floats(1.1, 1.67), Cd=st.floats(0.3, 1.0),
                   R=st.floats(200.0, 500.0))
PRESSURES = log_uniform(1e3, 3e6)        # Pa, absolute
TEMPS = st.floats(200.0, 450.0)          # K
AREAS = log_uniform(1e-8, 2.5e-4)        # m²


def textbook_flow(par, A, pu, Tu, pd):
    """Isentropic nozzle flow from the energy equation (unchoked) or sonic throat (choked).

    Unchoked: throat density ρu r^(1/γ), speed sqrt(2 cp (Tu − Tt)), Tt = Tu r^((γ−1)/γ).
    Choked: throat at M = 1, T* = 2 Tu/(γ+1), ρ* = ρu (2/(γ+1))^(1/(γ−1)), a* = sqrt(γ R T*).
    (e.g. Anderson, Modern Compressible Flow, §5.4.)
    """
    g, R = par.gamma, par.R
    rho_u = pu / (R * Tu)
    r_crit = (2.0 / (g + 1.0)) ** (g / (g - 1.0))
    r = pd / pu
    if r <= r_crit:
        T_star = 2.0 * Tu / (g + 1.0)
        rho_star = rho_u * (2.0 / (g + 1.0)) ** (1.0 / (g - 1.0))
        return par.Cd * A * rho_star * math.sqrt(g * R * T_star)
    cp = g * R / (g - 1.0)
    Tt = Tu * r ** ((g - 1.0) / g)
    return par.Cd * A * rho_u * r ** (1.0 / g) * math.sqrt(2.0 * cp * (Tu - Tt))


@fixed(300)
@given(par=PARAMS, A=AREAS, pu=PRESSURES, Tu=TEMPS, r=st.floats(0.0, 1.0, exclude_max=True))
def test_orifice_flow_is_the_textbook_law(par, A, pu, Tu, r):
    got = orifice_mass_flow(par, A, pu, Tu, r * pu)
    want = textbook_flow(par, A, pu, Tu, r * pu)
    # both forms lose digits to the cancellation in 1 − r^((γ−1)/γ) as r → 1, where the
    # flow itself goes to 0: an absolute part of 1e-7 of the choked flow covers that
    choked = textbook_flow(par, A, pu, Tu, 0.0)
    assert abs(got - want) <= (1e-12 + 1e-14 / (1.0 - r)) * want + 1e-7 * choked


@fixed(200)
@given(par=PARAMS, A=AREAS, pu=PRESSURES, Tu=TEMPS)
def test_orifice_flow_is_continuous_at_the_critical_ratio(par, A, pu, Tu):
    g = par.gamma
    rc = (2.0 / (g + 1.0)) ** (g / (g - 1.0))        # 0.528 for γ = 1.4
    choked = textbook_flow(par, A, pu, Tu, 0.5 * rc * pu)
    for side in (1.0 - 1e-7, 1.0 + 1e-7):
        # the unchoked law has its maximum at rc: it departs by O(δ²) only
        assert orifice_mass_flow(par, A, pu, Tu, side * rc * pu) == approx(choked, 1e-10)


@fixed(300)
@given(par=PARAMS, A=AREAS, Tu=TEMPS, p_fixed=PRESSURES, p1=PRESSURES, p2=PRESSURES)
def test_orifice_flow_is_monotone_in_the_pressures(par, A, Tu, p_fixed, p1, p2):
    """Non-decreasing in the upstream and non-increasing in the downstream pressure;
    nothing flows at equal pressures or against the pressure difference."""
    lo, hi = sorted((p1, p2))
    slack = 1.0 - 1e-9                           # rounding where the two nearly agree
    # upstream rising against a fixed downstream pressure
    m_lo, m_hi = (orifice_mass_flow(par, A, pu, Tu, p_fixed) for pu in (lo, hi))
    assert 0.0 <= m_lo and m_hi >= m_lo * slack
    # downstream rising against a fixed upstream pressure
    m_lo, m_hi = (orifice_mass_flow(par, A, p_fixed, Tu, pd) for pd in (lo, hi))
    assert 0.0 <= m_hi and m_lo >= m_hi * slack
    assert orifice_mass_flow(par, A, p_fixed, Tu, p_fixed) == 0.0
    assert orifice_mass_flow(par, A, lo, Tu, hi) == 0.0


@fixed(200)
@given(par=PARAMS, A=AREAS, pu=PRESSURES, Tu=TEMPS, a=st.floats(0.0, 1.0),
       b=st.floats(0.0, 1.0))
def test_choked_flow_is_independent_of_downstream_pressure(par, A, pu, Tu, a, b):
    g = par.gamma
    rc = (2.0 / (g + 1.0)) ** (g / (g - 1.0))
    # a little inside rc, so that the check does not depend on rounding of rc itself
    m_a = orifice_mass_flow(par, A, pu, Tu, a * rc * (1 - 1e-12) * pu)
    m_b = orifice_mass_flow(par, A, pu, Tu, b * rc * (1 - 1e-12) * pu)
    assert m_a == m_b > 0.0


def down_the_difference(m, sign, p_from, p_to):
    """m has the port's sign if p_from exceeds p_to (by more than rounding), else is 0."""
    if p_from > p_to * (1.0 + 1e-9):
        return m * sign > 0.0
    if p_from <= p_to:
        return m == 0.0
    return m * sign >= 0.0


@fixed(300)
@given(par=PARAMS, AP=st.one_of(st.just(0.0), AREAS, AREAS.map(lambda a: -a)),
       pb=PRESSURES, ps=PRESSURES)
def test_chamber_flow_goes_down_the_pressure_difference(par, AP, pb, ps):
    m = chamber_mass_flow(par, AP, pb, ps)
    if AP > 0.0:        # filling from the supply
        assert down_the_difference(m, 1.0, ps, pb)
    elif AP < 0.0:      # venting to atmosphere
        assert down_the_difference(m, -1.0, pb, par.p_atm)
    else:
        assert m == 0.0
    # at equal pressures across the open port nothing flows
    assert chamber_mass_flow(par, abs(AP), ps, ps) == 0.0
    assert chamber_mass_flow(par, -abs(AP), par.p_atm, ps) == 0.0


# ----------------------------------------------------------------------- chamber

PAR = PneumaticParams()
G = PAR.gamma
SHUT = PneumaticParams(kpa_per_volt=1e7)         # set point 100 MPa at 10 V


@st.composite
def volume_histories(draw):
    """Steps of (defl, defl_rate), with jumps: defl need not follow the extrapolation."""
    n = draw(st.integers(1, 20))
    defl = draw(st.lists(st.floats(-0.05, 0.05), min_size=n, max_size=n))
    rate = draw(st.lists(st.floats(-2.0, 2.0), min_size=n, max_size=n))
    follow = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    return defl, rate, follow


@fixed(60)
@given(hist=volume_histories(), h=log_uniform(1e-4, 1e-2), p0=st.floats(1.5e5, 1.2e6))
def test_shut_chamber_keeps_p_V_gamma(hist, h, p0):
    """No flow: eq (18) is then ṗ/p = −γ V̇/V, so p V^γ is constant for any volume
    history, including jumps of the deflection. The regulator is held on "fill" (a set
    point of 100 MPa, so the compressed chamber never vents) and the supply is below any
    chamber pressure reached, so neither port passes air."""
    defl, rate, follow = hist
    ps = 1e3
    act = Actuator(SHUT, p0=p0)
    invariant = p0 * (SHUT.Ab * (SHUT.h0 + defl[0])) ** G
    d = defl[0]
    for k in range(len(defl)):
        if k and follow[k]:
            d = d + rate[k - 1] * h              # the extrapolation the actuator expects
        elif k:
            d = defl[k]
        act.step(10.0, d, rate[k], ps, h)
        V_end = SHUT.Ab * (SHUT.h0 + d + rate[k] * h)
        assert ps < act.p < SHUT.kpa_per_volt * SHUT.v_max       # the ports stay shut
        assert act.m_dot == 0.0 and act.m_vented == 0.0
        assert act.p * V_end ** G == approx(invariant, 1e-8)


STEP_INPUTS = dict(v_reg=st.floats(0.0, 10.0), defl=st.floats(-0.05, 0.05),
                   rate=st.floats(-1.0, 1.0), ps=st.floats(3e5, 1.2e6),
                   p0=st.floats(PAR.p_atm, 1.1e6), h=log_uniform(1e-4, 1e-2))


def bound(p):
    """The Actuator docstring's stated accuracy, Pa."""
    return 1e-7 * p + 0.1


def reference_step(v_reg, defl, rate, ps, p0, h):
    """The same held step by scipy's DOP853 at rtol 1e-10, from eqs (12)-(18) directly."""
    def rhs(s, y):
        pb = y[0]
        V = PAR.Ab * (PAR.h0 + defl + rate * s)
        Tb = chamber_temperature(PAR, pb)
        m = chamber_mass_flow(PAR, regulator_area(PAR, v_reg, pb), pb, ps, Tb)
        return [pressure_rate(PAR, pb, Tb, m, V, PAR.Ab * rate)]
    return solve_ivp(rhs, (0.0, h), [p0], method="DOP853", rtol=1e-10, atol=1e-8).y[0, -1]


@fixed(40)
@given(**STEP_INPUTS)
def test_actuator_step_within_stated_bound_of_solve_ivp(v_reg, defl, rate, ps, p0, h):
    act = Actuator(PAR, p0=p0)
    act.step(v_reg, defl, rate, ps, h)
    want = reference_step(v_reg, defl, rate, ps, p0, h)
    assert abs(act.p - want) <= bound(want)


@fixed(60)
@given(**STEP_INPUTS)
def test_actuator_step_equals_two_half_steps(v_reg, defl, rate, ps, p0, h):
    """The exact flow of held inputs is a semigroup; the second half starts where the
    deflection's linear motion has taken it, so no isentropic jump is applied."""
    whole, halves = Actuator(PAR, p0=p0), Actuator(PAR, p0=p0)
    whole.step(v_reg, defl, rate, ps, h)
    halves.step(v_reg, defl, rate, ps, h / 2)
    halves.step(v_reg, defl + rate * h / 2, rate, ps, h / 2)
    assert abs(whole.p - halves.p) <= bound(whole.p)


@fixed(60)
@given(n=st.integers(1, 5), **STEP_INPUTS)
def test_actuator_mass_balance(n, v_reg, defl, rate, ps, p0, h):
    """``m_dot`` is the mean flow drawn from the supply and ``m_vented`` the mean flow
    to atmosphere over the last step; with the supply held, eq (18) with the isentropic
    Tb gives d/dt [p V/(R Tb)] = ṁ exactly, so the chamber mass (ideal gas) changes by
    (m_dot − m_vented) h per step, to the integrator's accuracy."""
    def mass(p, d):
        return p * PAR.Ab * (PAR.h0 + d) / (PAR.R * chamber_temperature(PAR, p))
    act = Actuator(PAR, p0=p0)
    m_start, net, d = mass(p0, defl), 0.0, defl
    for _ in range(n):
        act.step(v_reg, d, rate, ps, h)
        assert act.m_dot >= 0.0 and act.m_vented >= 0.0
        net += (act.m_dot - act.m_vented) * h
        d += rate * h
    m_end = mass(act.p, d)
    # the stated pressure bound as mass (∂m/∂p = m/(γ p) at fixed V), once per step
    assert abs((m_end - m_start) - net) <= n * bound(act.p) * m_end / (G * act.p)


# --------------------------------------------------------------------- reservoir

@st.composite
def reservoirs(draw):
    """Small to paper-sized reservoirs with a narrow hysteresis band, so that the
    compressor switches within a schedule, often inside a step. Rates are drawn per
    reservoir mass, and the draws together stay below 90 % of the initial mass, so the
    reservoir never empties (where the model clamps m at 0 and the balance stops)."""
    V = draw(log_uniform(1e-3, 0.09))
    cut_in = 700e3 + 101356.0
    cut_out = cut_in + draw(st.floats(10e3, 200e3))
    p0 = draw(st.floats(cut_in - 50e3, cut_out + 50e3))
    m0 = p0 * V / (287.0 * 298.0)
    par = ReservoirParams(V=V, p0=p0, compressor=draw(st.booleans()), p_cut_in=cut_in,
                          p_cut_out=cut_out,
                          m_dot_compressor=draw(st.floats(0.0, 5.0)) * m0)
    n = draw(st.integers(1, 60))
    draws = np.array(draw(st.lists(st.floats(0.0, 5.0), min_size=n, max_size=n))) * m0
    steps = np.array(draw(st.lists(log_uniform(1e-4, 5e-2), min_size=n, max_size=n)))
    total = float(draws @ steps)
    if total > 0.9 * m0:
        draws *= 0.9 * m0 / total
    return par, [float(d) for d in draws], [float(h) for h in steps]


@fixed(150)
@given(case=reservoirs())
def test_reservoir_mass_balance_and_hysteresis(case):
    """Ideal gas at T0: m = p V/(R T0); m0 − m = drawn − compressed; the compressor
    delivers at its rate while on, is on whenever the pressure is below cut-in and off
    above cut-out."""
    par, draws, steps = case
    res = Reservoir(par)
    m0 = par.p0 * par.V / (par.R * par.T0)
    drawn = 0.0
    for m_dot, h in zip(draws, steps):
        compressed_before, m_before = res.m_compressed, res.m
        res.step(m_dot, h)
        drawn += m_dot * h
        # rounding only: the mass moves in segments split where the compressor switches,
        # the air used over the whole step (a mass counted over the wrong part of a
        # step is off by ~m_dot h, far above this)
        tol = 1e-9 * m0
        assert abs(res.m_used - drawn) <= tol
        assert abs((m0 - res.m) - (res.m_used - res.m_compressed)) <= tol
        assert res.p_supply == approx(res.m * par.R * par.T0 / par.V, 1e-14)
        delivered = res.m_compressed - compressed_before
        assert -tol <= delivered <= par.m_dot_compressor * h + tol
        if not par.compressor:
            assert res.m_compressed == 0.0 and not res.compressor_on
            continue
        eps = 1e-9 * par.p_cut_out
        if res.p_supply < par.p_cut_in - eps:
            assert res.compressor_on
        if res.p_supply > par.p_cut_out + eps:
            assert not res.compressor_on
        # it stops at cut-out: pumping never takes the pressure above it
        if res.p_supply > m_before * par.R * par.T0 / par.V:
            assert res.p_supply <= par.p_cut_out + eps


# --------------------------------------------------------------------------- LQR

@st.composite
def lqr_problems(draw):
    """A random (possibly unstable) A, a controllable B and weights with the cross term
    taken from one positive-definite block matrix [[Q, N], [Nᵀ, R]]."""
    n = draw(st.integers(1, 5))
    m = draw(st.integers(1, min(n, 3)))
    g = rng(draw(SEEDS))
    A = g.uniform(-2.0, 2.0, (n, n))
    B = g.uniform(-1.0, 1.0, (n, m))
    L = g.uniform(-1.0, 1.0, (n + m, n + m))
    W = L @ L.T + draw(st.floats(0.05, 1.0)) * np.eye(n + m)
    Q, N, R = W[:n, :n], W[:n, n:], W[n:, n:]
    # keep well-controllable pairs: PBH margin of every mode (a badly conditioned
    # Riccati problem says nothing about the code)
    margin = min(np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1]
                 for lam in np.linalg.eigvals(A))
    assume(margin > 0.05)
    return A, B, Q, R, N


def closed_loop_cost(A, B, Q, R, N, K):
    """X with x0ᵀ X x0 = ∫ xᵀQx + 2xᵀN u + uᵀR u dt for u = −K x (a Lyapunov equation)."""
    Acl = A - B @ K
    W = Q - N @ K - K.T @ N.T + K.T @ R @ K
    return scipy.linalg.solve_continuous_lyapunov(Acl.T, -W)


@fixed(50)
@given(prob=lqr_problems(), seed=SEEDS)
def test_lqr_matches_python_control_and_is_optimal(prob, seed):
    A, B, Q, R, N = prob
    res = lqr(A, B, Q, R, N)
    K_ref, _, _ = control.lqr(A, B, Q, R, N)
    assert np.max(np.abs(res.K - K_ref)) <= 1e-6 * np.max(np.abs(K_ref))
    assert np.max(np.linalg.eigvals(A - B @ res.K).real) < 0.0          # Hurwitz
    # P is the cost of its own closed loop ...
    P = closed_loop_cost(A, B, Q, R, N, res.K)
    assert np.max(np.abs(res.P - P)) <= 1e-9 * np.max(np.abs(P))
    # ... and no nearby stabilizing gain costs less, for any initial state
    dK = rng(seed).normal(size=res.K.shape)
    dK *= 1e-2 * np.linalg.norm(res.K) / np.linalg.norm(dK)
    K2 = res.K + dK
    assume(np.max(np.linalg.eigvals(A - B @ K2).real) < 0.0)
    extra = np.linalg.eigvalsh(closed_loop_cost(A, B, Q, R, N, K2) - P)
    assert extra.min() >= -1e-8 * np.max(np.abs(P))
    assert extra.max() > 0.0


@fixed(60)
@given(n1=st.integers(1, 3), n2=st.integers(1, 2), seed=SEEDS,
       re=st.floats(0.0, 3.0), marginal=st.booleans())
def test_lqr_refuses_unstabilizable_pairs(n1, n2, seed, re, marginal):
    """[[A11, A12], [0, A22]] with B = [B1; 0] in a random well-conditioned basis: the
    modes of A22 cannot be moved; with Re ≥ 0 among them no gain stabilizes."""
    g = rng(seed)
    n, m = n1 + n2, g.integers(1, n1 + 1)
    A = g.uniform(-1.0, 1.0, (n, n))
    A[n1:, :n1] = 0.0
    A22 = g.uniform(-1.0, 1.0, (n2, n2))
    A22 -= (max(np.linalg.eigvals(A22).real) - (0.0 if marginal else re)) * np.eye(n2)
    A[n1:, n1:] = A22
    B = np.zeros((n, m))
    B[:n1] = g.uniform(-1.0, 1.0, (n1, m))
    U, _ = np.linalg.qr(g.normal(size=(n, n)))
    T = U @ np.diag(g.uniform(0.5, 2.0, n))
    Ti = np.linalg.inv(T)
    try:
        lqr(T @ A @ Ti, T @ B, np.eye(n), np.eye(m))
    except LqrError:
        return
    raise AssertionError("lqr accepted an unstabilizable pair")


# ----------------------------------------------------------------------- metrics

@st.composite
def sampled_sines(draw):
    """a sin(2π k/N + φ) over P whole periods of N samples; fs = N f."""
    N = draw(st.integers(5, 200))
    P = draw(st.integers(1, 20))
    a = draw(st.floats(1e-3, 1e3)) * draw(st.sampled_from([1.0, -1.0]))
    f = draw(st.floats(0.1, 50.0))
    phi = draw(st.floats(0.0, 2 * math.pi))
    k = np.arange(N * P)
    return a * np.sin(2 * np.pi * k / N + phi), a, N, P, f, phi


@fixed(100)
@given(s=sampled_sines())
def test_sine_metrics_closed_forms(s):
    """Over whole periods of N ≥ 5 samples Σ sin² = N/2 and Σ sin⁴ = 3N/8 exactly, so
    RMS = |a|/√2 and the unweighted VDV = |a| (3T/8)^(1/4), T = P/f."""
    x, a, N, P, f, phi = s
    fs, T = N * f, P / f
    assert metrics.rms(x) == approx(abs(a) / math.sqrt(2), 1e-12)
    assert metrics.vdv(x, fs, weighted=False) == approx(
        abs(a) * (3 * T / 8) ** 0.25, 1e-12)
    # the sample nearest a peak of |sin| is within π/N of it
    cf = metrics.crest_factor(x)
    assert math.sqrt(2) * math.cos(math.pi / N) * (1 - 1e-12) <= cf <= math.sqrt(2) * (1 + 1e-12)
    # a phase that puts a sample on the peak gives √2 itself
    on_peak = a * np.sin(2 * np.pi * np.arange(N * P) / N + math.pi / 2)
    assert metrics.crest_factor(on_peak) == approx(math.sqrt(2), 1e-12)


@fixed(100)
@given(c=st.floats(-1e3, 1e3).filter(lambda c: abs(c) > 1e-6), n=st.integers(1, 5000),
       fs=st.floats(1.0, 1e4))
def test_vdv_and_rms_of_a_constant(c, n, fs):
    x = np.full(n, c)
    assert metrics.vdv(x, fs, weighted=False) == approx(abs(c) * (n / fs) ** 0.25, 1e-12)
    assert metrics.rms(x) == approx(abs(c), 1e-12)
    assert metrics.crest_factor(x) == approx(1.0, 1e-12)


@fixed(60)
@given(P=st.floats(20.0, 100.0), periods=st.integers(10, 40), frac=st.floats(-0.3, 0.3),
       phi=st.floats(0.0, 2 * math.pi), dt=log_uniform(1e-4, 1e-1))
def test_lag_of_a_delayed_sine_is_the_delay(P, periods, frac, phi, dt):
    """A sine of P samples a period, delayed by τ = frac·P samples (not whole): the
    correlation by lag is close to cos(2π(k − τ)/P), and a parabola through the three
    samples at its peak puts the vertex at k + 0.5 tan(θ f)/tan(θ/2) (θ = 2π/P, f = τ − k),
    within 0.016 θ² ≈ 0.002 samples of τ for P ≥ 20; the finite overlaps add about as
    much (0.004 measured). A refinement of the wrong sign would be off by 2|f|."""
    k = np.arange(int(periods * P))
    w, tau = 2 * np.pi / P, frac * P
    d, p = np.sin(w * k + phi), np.sin(w * (k - tau) + phi)
    got = metrics.lag(d, p, dt, max_lag=0.5 * P * dt)
    assert abs(got - tau * dt) <= 0.01 * dt


@fixed(60)
@given(seed=SEEDS, n=st.integers(200, 2000), k=st.integers(-50, 50),
       dt=log_uniform(1e-4, 1e-1))
def test_lag_of_a_shifted_record_rounds_to_the_shift(seed, n, k, dt):
    """p[i] = d[i − k] over the overlap: the correlation is exactly 1 at lag k, and a
    parabola through a maximum and its neighbours moves it by less than half a sample."""
    s = rng(seed).normal(size=n + abs(k))
    d, p = (s[abs(k):], s[:n]) if k >= 0 else (s[:n], s[abs(k):])
    got = metrics.lag(d, p, dt)
    assert abs(got - k * dt) < 0.5 * dt


@fixed(300)
@given(par=PARAMS, v_reg=st.floats(-2.0, 12.0), p_supply=PRESSURES, pb=PRESSURES,
       height=st.floats(0.01, 0.3), rate=st.floats(-2.0, 2.0), s=st.floats(0.0, 1e-2),
       at=st.sampled_from(["any", "atmosphere", "supply", "set point"]))
def test_held_rates_are_the_composition_of_eqs_12_to_19_bit_for_bit(par, v_reg, p_supply, pb,
                                                                     height, rate, s, at):
    """The one implementation the actuator integrates (models.pneumatic.held_rates)
    against the readable composition of eqs (12)-(19) in tests/pneumatic_reference.py,
    on every branch: fill/vent, choked/unchoked, no flow at atmosphere, supply or the
    regulator's set point, moving chamber."""
    pb = {"any": pb, "atmosphere": par.p_atm, "supply": p_supply,
          "set point": par.kpa_per_volt * min(max(v_reg, 0.0), par.v_max) + par.p_atm}[at]
    assume(height + rate * s > 0.0)
    want = ref.held_rates(par, v_reg, p_supply, height, rate)(s, pb)
    assert held_rates(par, v_reg, p_supply, height, rate)(s, pb) == want


@fixed(300)
@given(par=PARAMS, AP=st.one_of(st.floats(-3e-4, 3e-4), st.sampled_from([-1.0, 0.0, 1.0])),
       p_supply=PRESSURES, pb=PRESSURES, height=st.floats(0.01, 0.3),
       rate=st.floats(-2.0, 2.0), at=st.sampled_from(["any", "atmosphere", "supply"]))
def test_chamber_law_at_any_opening_is_eqs_13_to_19_bit_for_bit(par, AP, p_supply, pb, height,
                                                                rate, at):
    """The function the pressure controller inverts, at any opening (the unit openings
    ±1 m² it asks about included), against the reference's eqs (13)-(19)."""
    pb = {"any": pb, "atmosphere": par.p_atm, "supply": p_supply}[at]
    Tb = chamber_temperature(par, pb)
    m = chamber_mass_flow(par, AP, pb, p_supply, Tb)
    want = (pressure_rate(par, pb, Tb, m, par.Ab * height, par.Ab * rate), m, Tb)
    assert chamber_law(par)(pb, AP, p_supply, height, rate) == want

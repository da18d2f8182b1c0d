"""The FMUs at run time, each load in a fresh process: simulation, feedthrough,
whole-state save/restore, accuracy against closed forms and independent solvers,
independent instances, and no module collision with a foreign PythonFMU FMU."""
import math
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from scipy.integrate import solve_ivp
from scipy.linalg import solve

from fmus.registry import UNITS as REGISTRY
from tests import fmu_tasks, reference
from tests.fresh import run_fresh

UNITS = list(REGISTRY)
P_ATM, P_BIAS, AB = 101356.0, 450e3, 0.0129
KGF_MM = 9806.65


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return fmu_tasks.build_once(tmp_path_factory.getbasetemp())


@pytest.fixture(scope="module")
def csv_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("table") / "data.csv"
    path.write_text("time,a,b\n0,0,10\n1,2,10\n3,-2,20\n")
    return path


def _fmu(fmu_dir, unit):
    return str(fmu_dir / f"{unit}.fmu")


def _start(unit, csv_file):
    return {"Table": {"file": str(csv_file)}, "Road": {"kind": "bump"},
            "Manoeuvre": {"kind": "dlc"}}.get(unit, {})


def test_simulate_fmu_runs_every_unit(fmu_dir, csv_file):
    calls = [("simulate", (_fmu(fmu_dir, u), 5e-3, 1.0, _start(u, csv_file)), {})
             for u in UNITS]
    for unit, (names, rows) in zip(UNITS, run_fresh("tests.fmu_tasks:batch", calls)):
        a = np.array(rows)
        if unit == "Table":   # y[3].. have no column in the file: NaN, not a made-up 0
            absent = [names.index(f"y[{k}]") for k in range(3, 9)]
            assert np.all(np.isnan(a[:, absent])), names
            a = np.delete(a, absent, axis=1)
        assert a.shape[0] == 201 and np.all(np.isfinite(a)), unit
        assert np.allclose(a[:, 0], np.arange(201) * 5e-3), unit


def test_only_declared_outputs_feed_through(fmu_dir):
    units = [u for u in UNITS if u not in ("Road", "Manoeuvre", "Table")]
    calls = [("probe_feedthrough", (_fmu(fmu_dir, u),), {}) for u in units]
    for unit, probe in zip(units, run_fresh("tests.fmu_tasks:batch", calls)):
        md = read_model_description(_fmu(fmu_dir, unit), validate=False)
        declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
        moved = set()
        for inp, outs in probe.items():
            for o in outs:
                assert inp in declared[o], f"{unit}.{o} feeds through {inp} undeclared"
                moved.add((inp, o))
        if unit == "QuarterCar":   # eq (2): the wheel feels both forces at once
            assert {("F_tyre", "a_u"), ("F_act", "a_u"), ("F_act", "a_s")} <= moved
        if unit == "LqrQuarterCar":
            assert {i for i, _ in moved} == {"defl", "v_s", "defl_tyre", "v_u"}


STATEFUL = {
    "QuarterCar": [{"F_act": 1000.0, "F_tyre": 0.0}, {"F_act": -500.0, "F_tyre": 200.0}],
    "HalfCarRoll": [{"a_y": 0.5, "F_r": 100.0}, {"a_y": -0.3, "F_l": 50.0}],
    "PneumaticActuator": [{"v_reg": 7.0, "defl_rate": 0.05}, {"v_reg": 2.0, "defl": 0.01}],
    "PressureController": [{"F_des": 2000.0, "p": 560e3}, {"F_des": -1500.0, "p": 540e3}],
    "Reservoir": [{"m_dot_1": 0.01}, {"m_dot_2": 0.02}],
    "Tyre": [{"z_r": 0.01}, {"z_r": 0.03}],
    "Road": [{}],
    "Manoeuvre": [{}],
    "Table": [{}],
    "LqrQuarterCar": [{"defl": 0.01, "v_u": 0.1}, {"defl": -0.002, "v_u": 0.3}],
    "LqrHalfCar": [{"alpha_s": 0.01, "omega_u": 0.1}, {"alpha_s": 0.002, "omega_u": -0.05}],
    "Damper": [{"defl_rate": 0.1}, {"defl_rate": -0.5}],
}


def test_every_unit_has_a_save_restore_case():
    """A unit added to fmus/registry.py needs its inputs here (docs/extending.md)."""
    assert sorted(STATEFUL) == sorted(UNITS)


@pytest.mark.parametrize("serialize", [False, True])
def test_save_step_restore_step_is_bit_identical(fmu_dir, csv_file, serialize):
    # the lane change starts at once (no entry lane), so a_y moves within the window
    starts = {"Road": {"kind": "iso8608", "t0": 0.0, "fade": 0.0},
              "Manoeuvre": {"kind": "dlc", "t0": 0.0, "lane_1": 0.0},
              "Table": {"file": str(csv_file)}}
    calls = [("save_restore", (_fmu(fmu_dir, u), starts.get(u, {}), seq, 2e-3, 7, 9),
              {"serialize": serialize}) for u, seq in STATEFUL.items()]
    for unit, (first, second) in zip(STATEFUL, run_fresh("tests.fmu_tasks:batch", calls)):
        # floats compared ==, NaN equal to NaN (a Table's outputs past the file's columns)
        assert np.array_equal(first, second, equal_nan=True), unit
        assert len({tuple(r) for r in first}) > 1, unit   # and the trace really moved


def _quarter_car_rhs(Ms, Mu, ks, bs, F_tyre, F_act):
    """Eqs (1)-(2) with the tyre force as an input, written out independently."""
    def f(t, x):
        zs, vs, zu, vu = x
        Fs = ks * (zs - zu) + bs * (vs - vu)
        return [vs, (-Fs + F_act) / Ms, vu, (Fs - F_act + F_tyre) / Mu]
    return f


def test_quarter_car_exact_for_1_5_10_ms_against_solve_ivp(fmu_dir):
    Ms, Mu, ks, bs = 2305.0, 325.0, 42 * KGF_MM, 2 * 0.35 * math.sqrt(42 * KGF_MM * 2305.0)
    inputs = {"F_tyre": 800.0, "F_act": 1500.0}
    names = ["z_s", "v_s", "z_u", "v_u", "a_s", "defl"]
    calls = [("run_inputs", (_fmu(fmu_dir, "QuarterCar"), {}, [(0.0, inputs)], h, 0.2,
                             names), {}) for h in (1e-3, 5e-3, 1e-2)]
    ref = solve_ivp(_quarter_car_rhs(Ms, Mu, ks, bs, **inputs), (0, 0.2), [0, 0, 0, 0],
                    method="DOP853", rtol=1e-12, atol=1e-15, dense_output=True)
    for h, (t, rows) in zip((1e-3, 5e-3, 1e-2), run_fresh("tests.fmu_tasks:batch", calls)):
        rows = np.array(rows)
        x = ref.sol(np.array(t)).T
        scale = np.abs(x).max(axis=0)
        err = np.abs(rows[:, :4] - x).max(axis=0) / scale
        assert err.max() < 1e-8, (h, err)
        a_s = (-(ks * (x[:, 0] - x[:, 2]) + bs * (x[:, 1] - x[:, 3])) + 1500.0) / Ms
        # row 0 is read before the inputs are first set; a_s feeds through F_act after
        assert np.allclose(rows[1:, 4], a_s[1:], rtol=1e-7, atol=1e-9 * abs(a_s).max())
        assert np.allclose(rows[:, 5], x[:, 0] - x[:, 2], atol=1e-8 * scale[0])


def _half_car_rhs(p, a_y, F_r, F_l):
    """Eqs (5)-(6) as docs/physics.md §2 restates them (spring base s in the suspension
    terms), left and right rates summed into roll rates, written out independently."""
    Isp, Iup = p["Is"] + p["Ms"] * p["h2"] ** 2, p["Iu"] + p["Mu"] * p["h1"] ** 2
    k_s = (p["ksl"] + p["ksr"]) * p["s"] ** 2 / 4
    b_s = (p["bsl"] + p["bsr"]) * p["s"] ** 2 / 4
    k_t = (p["ktl"] + p["ktr"]) * p["t"] ** 2 / 4
    M_f = p["s"] / 2 * (F_r - F_l)              # the actuators' roll moment on the body
    g, h1, h2 = 9.81, p["h1"], p["h2"]

    def f(t, x):
        a1, w1, a2, w2 = x
        M_s = k_s * (a2 - a1) + b_s * (w2 - w1)
        return [w1, (-k_t * a1 + M_s + p["Mu"] * h1 * (a_y + g * a1) - M_f) / Iup,
                w2, (-M_s + p["Ms"] * h2 * (a_y + g * a2) + M_f) / Isp]
    return f


def test_half_car_exact_for_1_5_10_ms_against_solve_ivp(fmu_dir):
    # an asymmetric vehicle (left and right rates differ) so the sums are checked too
    p = {"Ms": 4610.0, "Mu": 650.0, "Is": 6500.0, "Iu": 900.0, "s": 0.807, "t": 2.014,
         "h1": 0.8, "h2": 1.6, "ksl": 50 * KGF_MM, "ksr": 34 * KGF_MM,
         "ktl": 120 * KGF_MM, "ktr": 104 * KGF_MM, "bsl": 2.4e4, "bsr": 1.5e4}
    start = {k: v for k, v in p.items() if k[0] in "kb"}
    inputs = {"a_y": 2.0, "F_r": 3000.0, "F_l": -1000.0}
    names = ["alpha_u", "omega_u", "alpha_s", "omega_s",
             "defl_r", "defl_l", "defl_rate_r", "defl_rate_l"]
    steps = (1e-3, 5e-3, 1e-2)
    calls = [("run_inputs", (_fmu(fmu_dir, "HalfCarRoll"), start, [(0.0, inputs)], h, 0.5,
                             names), {}) for h in steps]
    ref = solve_ivp(_half_car_rhs(p, **inputs), (0, 0.5), [0, 0, 0, 0], method="DOP853",
                    rtol=1e-12, atol=1e-15, dense_output=True)
    for h, (t, rows) in zip(steps, run_fresh("tests.fmu_tasks:batch", calls)):
        rows = np.array(rows)
        x = ref.sol(np.array(t)).T
        scale = np.abs(x).max(axis=0)
        assert scale[2] > 1e-3                          # the body really rolled
        err = np.abs(rows[:, :4] - x).max(axis=0) / scale
        assert err.max() < 1e-8, (h, err)
        half_s = p["s"] / 2
        assert np.allclose(rows[:, 4], half_s * (x[:, 2] - x[:, 0]), atol=1e-8 * scale[2])
        assert np.array_equal(rows[:, 5], -rows[:, 4])
        assert np.allclose(rows[:, 6], half_s * (x[:, 3] - x[:, 1]), atol=1e-8 * scale[3])
        assert np.array_equal(rows[:, 7], -rows[:, 6])


def _chamber_rhs(v_reg, p_supply, height, defl_rate, Cd=0.82, k=0.00025, T0=298.0,
                 gamma=1.4, R=287.0):
    """Eqs (12), (16) and (17)-(19) (docs/physics.md §4), written out independently.

    ``height(t)`` is h0 + defl(t); the state is [p, mass drawn from the supply].
    """
    g = gamma
    rc = (2 / (g + 1)) ** (g / (g - 1))

    def flow(A, pu, Tu, pd):
        if pd >= pu:
            return 0.0
        r = max(pd / pu, rc)                         # choked below the critical ratio
        return Cd * A * pu * math.sqrt(2 * g / ((g - 1) * R * Tu)
                                       * (r ** (2 / g) - r ** ((g + 1) / g)))

    def f(t, x):
        pb = x[0]
        Tb = T0 * (pb / (P_ATM + P_BIAS)) ** ((g - 1) / g)   # isentrope through the rest state
        p_set = 90e3 * min(max(v_reg, 0.0), 10.0) + P_ATM
        AP = min(max(k * (p_set - pb) / p_set, -k), k)
        m = flow(AP, p_supply, T0, pb) if AP > 0 else -flow(-AP, pb, Tb, P_ATM)
        V, V_dot = AB * height(t), AB * defl_rate
        return [(g * R * Tb * m - g * pb * V_dot) / V, max(m, 0.0)]
    return f


def _chamber_reference(schedule, p_supply, defl_rate, stop, p0=P_ATM + P_BIAS):
    """solve_ivp (DOP853, rtol 1e-10) piece by piece between the input changes."""
    edges = [t for t, _ in schedule] + [stop]
    x0, pieces = [p0, 0.0], []
    for (t_a, values), t_b in zip(schedule, edges[1:]):
        rhs = _chamber_rhs(values["v_reg"], p_supply, lambda t: 0.10 + defl_rate * t,
                           defl_rate)
        sol = solve_ivp(rhs, (t_a, t_b), x0, method="DOP853", rtol=1e-10, atol=[1e-6, 1e-15],
                        dense_output=True)
        pieces.append((t_a, t_b, sol.sol))
        x0 = sol.y[:, -1]

    def at(t):
        return np.array([next(s for a, b, s in pieces if a - 1e-12 <= x <= b + 1e-12)(x)
                         for x in t])
    return at


ACTUATOR_CASES = {
    # vent to atmosphere (choked, then unchoked into its sqrt(1 - r) corner), then fill
    # from near atmosphere (choked, then unchoked) while the chamber extends
    "vent_then_fill": ([(0.0, {"v_reg": 0.0}), (0.08, {"v_reg": 10.0})], 1001356.0, 0.03),
    # a choked fill from a 1.4 MPa supply, then a vent onto the regulator's own
    # equilibrium at 2 V while the chamber is compressed
    "fill_then_vent": ([(0.0, {"v_reg": 10.0}), (0.06, {"v_reg": 2.0})], 1.4e6, -0.04),
}


@pytest.mark.parametrize("case", ACTUATOR_CASES)
def test_actuator_1_5_10_ms_against_solve_ivp(fmu_dir, case):
    schedule, p_supply, defl_rate = ACTUATOR_CASES[case]
    stop, steps = 0.2, (1e-3, 5e-3, 1e-2)
    schedule = [(t, dict(v, p_supply=p_supply)) for t, v in schedule]
    names = ["p", "F_act", "m_dot", "T"]
    calls = [("run_inputs", (_fmu(fmu_dir, "PneumaticActuator"), {}, schedule, h, stop,
                             names), {"ramps": {"defl": (0.0, defl_rate),
                                                "defl_rate": (defl_rate, 0.0)}})
             for h in steps]
    ref = _chamber_reference(schedule, p_supply, defl_rate, stop)
    g = 1.4
    for h, (t, rows) in zip(steps, run_fresh("tests.fmu_tasks:batch", calls)):
        rows, x = np.array(rows), ref(np.array(t))
        p, p_ref = rows[:, 0], x[:, 0]
        err = np.abs(p - p_ref)
        # the bound of models/actuator.py's Actuator docstring
        assert np.all(err <= 1e-7 * p_ref + 0.1), (case, h, err.max())
        assert np.ptp(p_ref) > 2e5, case                  # it really filled and vented
        # the force is the pressure about the preload times the area (docs/interfaces.md)
        assert np.allclose(rows[:, 1], (p - P_ATM - P_BIAS) * AB, atol=1e-6)
        # the isentrope through the rest state (docs/physics.md §4)
        assert np.allclose(rows[1:, 3], 298.0 * (p[1:] / (P_ATM + P_BIAS)) ** ((g - 1) / g),
                           rtol=1e-12)
        # m_dot is the mean supply flow over the step just taken
        m_mean = np.diff(x[:, 1]) / h
        assert np.allclose(rows[1:, 2], m_mean, rtol=1e-6, atol=1e-6 * m_mean.max()), h


def test_actuator_reference_covers_both_regimes_both_ways():
    """The two actuator cases above pass through choked and unchoked flow, filling and
    venting (a test of the test: otherwise it could pass without the hard parts)."""
    rc = (2 / 2.4) ** 3.5
    seen = set()
    for schedule, p_supply, defl_rate in ACTUATOR_CASES.values():
        schedule = [(t, dict(v)) for t, v in schedule]
        ref = _chamber_reference(schedule, p_supply, defl_rate, 0.2)
        t = np.linspace(0, 0.2, 2001)
        p = ref(t)[:, 0]
        v = np.array([[v["v_reg"] for t0, v in schedule if t0 <= x][-1] for x in t])
        p_set = 90e3 * v + P_ATM
        filling = p < p_set
        ratio = np.where(filling, p / p_supply, P_ATM / p)
        for fill in (True, False):
            for choked in (True, False):
                if np.any((filling == fill) & ((ratio <= rc) == choked) & (ratio < 0.999)):
                    seen.add((fill, choked))
    assert seen == {(True, True), (True, False), (False, True), (False, False)}


def test_lqr_gains_match_python_control(fmu_dir):
    import control

    calls = [("initial_values", (_fmu(fmu_dir, "LqrQuarterCar"), {"defl": 0.01},
                                 ["K1", "K2", "K3", "K4", "F_des"]), {}),
             ("initial_values", (_fmu(fmu_dir, "LqrHalfCar"), {"alpha_s": 0.01},
                                 [f"K_{s}_{i}" for s in "rl" for i in range(1, 5)]
                                 + ["F_r_des", "F_l_des"]), {})]
    qc, hc = run_fresh("tests.fmu_tasks:batch", calls)
    K = reference.quarter_car_lqr_gain()           # eqs (1)-(4), Tables I-II
    assert np.allclose(qc[:4], K[0], rtol=1e-6)
    assert qc[4] == pytest.approx(-K[0, 0] * 0.01, rel=1e-9)
    A, B, _ = reference.half_car()                  # eqs (5)-(6), Table II
    K, _, _ = control.lqr(A, B, np.diag([16, 16, 4e4, 16]), np.diag([1e-9, 1e-9]))
    assert np.allclose(np.reshape(hc[:8], (2, 4)), K, rtol=1e-5)
    assert hc[8:] == pytest.approx(list(-K[:, 2] * 0.01), rel=1e-6)


def test_half_car_static_roll_against_hand_solved_equilibrium(fmu_dir):
    calls = [("run_inputs", (_fmu(fmu_dir, "HalfCarRoll"), {}, [(0.0, {"a_y": 1.0})],
                             1e-2, 80.0, ["alpha_u", "alpha_s", "defl_r", "defl_l"]), {})]
    (_, rows), = run_fresh("tests.fmu_tasks:batch", calls)
    Ms, Mu, s, t, h1, h2, g = 4610.0, 650.0, 0.807, 2.014, 0.8, 1.6, 9.81
    k_s, k_t = 2 * 42 * KGF_MM * s**2 / 4, 2 * 112 * KGF_MM * t**2 / 4
    # 0 = -k_t a1 + k_s (a2 - a1) + Mu ay h1 + Mu g h1 a1 ; 0 = -k_s (a2 - a1) + Ms h2 (ay + g a2)
    M = np.array([[-k_t - k_s + Mu * g * h1, k_s], [k_s, -k_s + Ms * g * h2]])
    a1, a2 = solve(M, [-Mu * h1, -Ms * h2])
    end = rows[-1]
    assert end[0] == pytest.approx(a1, rel=1e-3) and end[1] == pytest.approx(a2, rel=1e-3)
    assert a2 == pytest.approx(0.137, rel=0.02)            # docs/physics.md §3
    assert end[2] == pytest.approx(s / 2 * (a2 - a1), rel=1e-3) and end[3] == -end[2]


def test_iso_road_unit_is_the_direct_sum_of_its_waves(fmu_dir):
    # stepped by fmpy's master: the unit evaluates its road on the grid of its step
    # (models.road.SineGrid); the plain sum of the 2000 waves is the reference
    from models.road import Road, RoadParams

    start = {"kind": "iso8608", "iso_class": "C", "speed": 20.0, "seed": 3, "t0": 0.2,
             "fade": 0.5}
    names, rows = run_fresh("tests.fmu_tasks:simulate", _fmu(fmu_dir, "Road"), 1e-3, 10.0,
                            start)
    t, z, v = np.array(rows)[::7, [names.index(n) for n in ("time", "z_r", "v_r")]].T
    z_ref, v_ref = Road(RoadParams(**start)).zv(t)
    assert np.max(np.abs(z - z_ref)) <= 1e-9 and np.max(np.abs(v - v_ref)) <= 1e-9
    assert np.max(np.abs(z)) > 0.02 and np.all(z[t < 0.2] == 0.0)


def test_signal_units_and_algebraic_units_against_closed_forms(fmu_dir, csv_file):
    calls = [
        ("simulate", (_fmu(fmu_dir, "Road"), 1e-3, 1.0,
                      {"kind": "bump", "amplitude": 0.05, "t0": 0.5, "duration": 0.25}), {}),
        ("simulate", (_fmu(fmu_dir, "Table"), 0.01, 4.0, {"file": str(csv_file)}), {}),
        ("simulate", (_fmu(fmu_dir, "Manoeuvre"), 1e-3, 8.0, {"kind": "dlc"}), {}),
        ("run_inputs", (_fmu(fmu_dir, "Reservoir"), {}, [(0.0, {"m_dot_1": 0.01,
                        "m_dot_2": 0.005})], 1e-2, 2.0, ["p_supply", "m_used"]), {}),
        ("initial_values", (_fmu(fmu_dir, "Tyre"), {"z_r": 0.01, "v_r": 0.2, "ct": 500.0},
                            ["F_tyre", "defl_tyre", "contact"]), {}),
        ("initial_values", (_fmu(fmu_dir, "Tyre"), {"z_r": -0.05},
                            ["F_tyre", "contact"]), {}),
        # the chamber already at the demanded pressure, at rest: no flow is asked for
        ("initial_values", (_fmu(fmu_dir, "PressureController"),
                            {"F_des": 2000.0, "p": P_ATM + P_BIAS + 2000.0 / AB},
                            ["p_des", "v_reg"]), {}),
    ]
    road, table, dlc, res, tyre, lift, ctrl = run_fresh("tests.fmu_tasks:batch", calls)
    t, z, v = np.array(road[1]).T
    inside = (t >= 0.5) & (t <= 0.75)
    w = 2 * np.pi / 0.25
    assert np.allclose(z, np.where(inside, 0.025 * (1 - np.cos(w * (t - 0.5))), 0), atol=1e-12)
    assert np.allclose(v, np.where(inside, 0.025 * w * np.sin(w * (t - 0.5)), 0), atol=1e-10)
    t, y1, y2 = np.array(table[1])[:, :3].T
    assert np.allclose(y1, np.interp(t, [0, 1, 3], [0, 2, -2]), atol=1e-12)
    assert np.allclose(y2, np.interp(t, [0, 1, 3], [10, 10, 20]), atol=1e-12)
    assert np.all(np.isnan(np.array(table[1])[:, 3:-1]))   # y[3].. absent, n_columns last
    a_y = np.array(dlc[1])[:, 1]
    V = 50 / 3.6                                           # docs/physics.md §6, x 1/10
    assert abs(a_y).max() == pytest.approx(0.1 * V**2 * 2 * np.pi * 3.5 / 25**2, rel=1e-3)
    t, p, m_used = np.array(res[0]), *np.array(res[1]).T
    m0 = (900e3 + P_ATM) * 0.090 / (287.0 * 298.0)
    assert np.allclose(m_used, 0.015 * t, rtol=1e-12, atol=1e-15)
    assert np.allclose(p, (m0 - 0.015 * t) * 287.0 * 298.0 / 0.090, rtol=1e-12)
    assert tyre[0] == pytest.approx(112 * KGF_MM * 0.01 + 500.0 * 0.2, rel=1e-12)
    assert tyre[1:] == [pytest.approx(-0.01), True]
    assert lift == [pytest.approx(-(2305 + 325) * 9.81), False]
    assert ctrl[0] == pytest.approx(P_ATM + P_BIAS + 2000.0 / AB, rel=1e-12)
    # zero opening (eq 23 with no flow) means the regulator's set pressure is p itself:
    # eq (12) inverted, p_set = p_atm + 90 kPa/V * v
    assert ctrl[1] == pytest.approx(2000.0 / AB / 90e3 + P_BIAS / 90e3, rel=1e-9)


def test_the_damper_unit_against_its_characteristic(fmu_dir):
    """F_damper = −f(defl_rate) and P_diss = f·defl_rate, f bilinear on each side with
    the FMU's default slopes and knees (models/damper.py docstring), on every branch."""
    rates = [-0.8, -0.2, -0.05, 0.0, 0.05, 0.2, 0.8]
    calls = [("initial_values", (_fmu(fmu_dir, "Damper"), {"defl_rate": v},
                                 ["F_damper", "P_diss"]), {}) for v in rates]
    c_r, c_c, c_rb, c_cb, knee = 32.4e3, 10.8e3, 11.34e3, 3.78e3, 0.2

    def f(v):
        if v >= 0:
            return c_r * v if v <= knee else c_r * knee + c_rb * (v - knee)
        return c_c * v if v >= -knee else -c_c * knee + c_cb * (v + knee)
    for v, (F, P) in zip(rates, run_fresh("tests.fmu_tasks:batch", calls)):
        assert F == pytest.approx(-f(v), rel=1e-14, abs=1e-12), v
        assert P == pytest.approx(f(v) * v, rel=1e-14, abs=1e-12) and P >= 0.0, v


def test_two_instances_in_one_process_stay_independent(fmu_dir):
    names = ["z_s", "z_u"]
    ra, rb = run_fresh("tests.fmu_tasks:two_instances", _fmu(fmu_dir, "QuarterCar"),
                       {"Ms": 2305.0}, {"Ms": 1000.0}, {"F_act": 1000.0}, 1e-2, 30, names)
    ks, Mu = 42 * KGF_MM, 325.0
    for Ms, rows in ((2305.0, ra), (1000.0, rb)):
        bs = 2 * 0.35 * math.sqrt(ks * 2305.0)
        ref = solve_ivp(_quarter_car_rhs(Ms, Mu, ks, bs, 0.0, 1000.0), (0, 0.3),
                        [0, 0, 0, 0], rtol=1e-12, atol=1e-15, t_eval=np.arange(1, 31) * 1e-2,
                        method="DOP853")
        assert np.allclose(np.array(rows), ref.y[[0, 2]].T, rtol=1e-7, atol=1e-12), Ms
    assert not np.allclose(ra, rb)


@pytest.fixture(scope="module")
def foreign_fmu(tmp_path_factory):
    return run_fresh("tests.fmu_tasks:build_foreign", str(tmp_path_factory.mktemp("foreign")))


@pytest.mark.parametrize("ours_first", [True, False])
def test_no_collision_with_a_foreign_pythonfmu_fmu(fmu_dir, foreign_fmu, ours_first):
    y, F, models_file, fmus_mods = run_fresh("tests.fmu_tasks:foreign_and_ours", foreign_fmu,
                                             _fmu(fmu_dir, "Tyre"), ours_first)
    assert y == 21.0                        # the foreign models.gain: 7 u with u = 3
    assert F == pytest.approx(2.0e5 * 0.01)  # our tyre with kt set, z_r = 1 cm
    assert models_file is not None and "pneusim" not in models_file
    assert fmus_mods == []                  # no top-level fmus from our FMU


def _real_parameters(fmu):
    md = read_model_description(fmu, validate=False)
    return [v.name for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"]


def test_every_real_parameter_refuses_inf_and_nan(fmu_dir):
    """``--param car.Ms=1e400`` is inf: refused at initialization like 0, -5 and NaN, by
    every unit and every Real parameter, in one line naming the parameter."""
    units = [u for u in UNITS if u != "Table"]
    calls, expected = [], []
    for u in units:
        names = _real_parameters(_fmu(fmu_dir, u))
        assert names, u
        values = [{n: math.inf} for n in names] + [{names[0]: -math.inf}, {names[-1]: math.nan}]
        calls.append(("refusals", (_fmu(fmu_dir, u), values), {}))
        expected.append([(n, "inf") for n in names] + [(names[0], "-inf"), (names[-1], "nan")])
    for unit, want, got in zip(units, expected, run_fresh("tests.fmu_tasks:batch", calls)):
        for (name, text), message in zip(want, got):
            assert message is not None, f"{unit}.{name} = {text} ran"
            assert f"{name} must be finite, got {text}" in message, message
            assert "\n" not in message


def _csv(path, columns):
    path.write_text("time," + ",".join(f"c{k}" for k in range(1, columns + 1)) + "\n"
                    + "".join(f"{t}," + ",".join(str(t * k) for k in range(1, columns + 1))
                              + "\n" for t in (0, 1, 2)))
    return path


def test_table_too_few_columns_for_min_columns_is_an_initialization_error(fmu_dir, tmp_path):
    """replay_quarter_car.ssd reads y[1] .. y[3]: with min_columns = 3 a one-column file
    is refused, naming the file, its columns and the first output without one."""
    one = _csv(tmp_path / "one.csv", 1)
    three = _csv(tmp_path / "three.csv", 3)
    table = _fmu(fmu_dir, "Table")
    calls = [("run_system", ({"table": (table, {"file": str(f), "min_columns": m})},), {})
             for f, m in ((one, 3), (one, 1), (three, 3), (three, 0), (three, 9))]
    short, fits, exact, unchecked, too_many = run_fresh("tests.fmu_tasks:batch", calls)
    assert short[0] == "error" and "\n" not in short[1]
    assert f"{one} has 1 data column, but min_columns = 3: y[2] has no column" in short[1]
    assert fits[0] == exact[0] == unchecked[0] == "ok"
    assert fits[1]["table.y[1]"][-1] == pytest.approx(0.01)
    assert np.isnan(fits[1]["table.y[2]"]).all()
    assert exact[1]["table.y[3]"][-1] == pytest.approx(0.03)
    assert too_many[0] == "error" and "min_columns must be 0 .. 8" in too_many[1]


def test_replay_system_with_a_one_column_file(fmu_dir, tmp_path):
    """The reported case: the replay system with a one-column file no longer runs. With
    min_columns (as the replay systems set it) it is refused at the table; with the check
    off, the master names the NaN of the missing y[2] where it enters (a 0 used to pass
    for the deflection)."""
    import cosim.ssp
    from examples.paper import replay

    one = _csv(tmp_path / "one.csv", 1)
    system = replay.build_system("quarter", fmu_dir=fmu_dir)
    ssd = tmp_path / "replay.ssd"
    cosim.ssp.write(system, ssd)
    calls = [("run_ssd", (str(ssd), {"table.file": str(one), "table.min_columns": 3}), {}),
             ("run_ssd", (str(ssd), {"table.file": str(one), "table.min_columns": 0}), {})]
    checked, unchecked = run_fresh("tests.fmu_tasks:batch", calls)
    assert checked[0] == "error" and "component 'table'" in checked[1]
    assert "has 1 data column, but min_columns = 3: y[2] has no column" in checked[1]
    assert unchecked[0] == "error" and "output table.y[2] = nan feeds" in unchecked[1]


def test_table_relative_file_is_looked_up_in_cwd_then_resources(fmu_dir, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    _csv(work / "here.csv", 2)
    # a Table FMU that ships a file in its resources, as a user may package one
    shipped = tmp_path / "TableWithData.fmu"
    shutil.copy(_fmu(fmu_dir, "Table"), shipped)
    with zipfile.ZipFile(shipped, "a") as z:
        z.writestr("resources/shipped.csv", "time,x\n0,5\n1,5\n")
        z.writestr("resources/here.csv", "time,x\n0,-1\n1,-1\n")   # cwd wins over this
    calls = [("run_system", ({"t": (str(shipped), {"file": f})},), {"cwd": str(work)})
             for f in ("here.csv", "shipped.csv", "nowhere.csv")]
    here, res, missing = run_fresh("tests.fmu_tasks:batch", calls)
    assert here[0] == "ok" and here[1]["t.y[2]"][-1] == pytest.approx(0.02)
    assert res[0] == "ok" and res[1]["t.y[1]"][0] == 5.0
    assert missing[0] == "error" and "\n" not in missing[1]
    message = missing[1]
    assert f"not in the current directory ({work / 'nowhere.csv'})" in message
    assert "nor in the FMU resources (" in message and "resources/nowhere.csv)" in message

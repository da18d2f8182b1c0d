"""Every FMU of the project loads and steps in libcosim (libcosimpy), and so does the
exported quarter-car LQR system.

libcosim is another FMI master (C++, FMI Library): it reads our modelDescriptions, calls
our binaries (through the shim) from its worker threads, and must get the values that a
closed form or a conservation law predicts. Each FMU runs in a fresh interpreter, since
a PythonFMU FMU shares ``sys.modules`` with its host and libcosim aborts the process on
a model error.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from tests import interop_tasks as tasks
from tests import reference
from tests.fresh import run_fresh

libcosimpy = pytest.importorskip(
    "libcosimpy", reason="libcosimpy is not installed (pip install libcosimpy)")
pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc for the shim")]

MS, MU = 2305.0, 325.0
P_ATM = 101356.0
KGF_MM = 9806.65
H, N = 1e-3, 100
T_END = H * N


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return tasks.build_tree(tmp_path_factory.mktemp("libcosim"))


def step(tree, unit, start=None):
    fmu = tree / "build" / "fmus" / f"{unit}.fmu"
    res = run_fresh("tests.interop_tasks:libcosim_step_fmu", str(fmu), H, N, start)
    assert res["ok"], res
    assert res["time"] == pytest.approx(H * N)
    out = res["outputs"]
    if unit == "Table":   # the file has 2 data columns: y[3] .. y[8] are NaN (fmus/table.py)
        assert all(np.isnan(out.pop(f"y[{k}]")) for k in range(3, 9))
    assert all(np.isfinite(list(out.values())))
    return out


def test_every_project_fmu_is_tested_here(tree):
    """The list below must follow the build: a new unit has to be stepped in libcosim."""
    from fmus.registry import UNITS
    assert set(UNITS) == set(CHECKS)


def _road(out):
    assert out["z_r"] == pytest.approx(0.05) and out["v_r"] == pytest.approx(0.0)


def _quarter_car(out):
    # F_act is internal and F_tyre = 0: total momentum stays zero while the masses move
    assert MS * abs(out["v_s"]) > 0.1
    assert MS * out["v_s"] + MU * out["v_u"] == pytest.approx(0.0, abs=1e-9)


def _tyre(out):
    kt = 112 * 9806.65
    assert out["F_tyre"] == pytest.approx(kt * 0.01) and out["defl_tyre"] == pytest.approx(-0.01)


def _manoeuvre(out):
    # kind step: ay = amplitude from t0 on (docs/physics.md §6); t0 = 0.02 s < T_END
    assert out["a_y"] == 1.5


def _reservoir(out):
    # isothermal ideal gas, m_dot_1 = 0.01 kg/s held over 0.1 s: m_used = 0.01 t and
    # p V = (m0 − m_used) R T0 with m0 = p0 V / (R T0), V = 90 L, p0 = Patm + 900 kPa
    V, R, T0, p0 = 0.090, 287.0, 298.0, P_ATM + 900e3
    m_used = 0.01 * T_END
    assert out["m_used"] == pytest.approx(m_used, rel=1e-12)
    assert out["p_supply"] == pytest.approx((p0 * V / (R * T0) - m_used) * R * T0 / V,
                                            rel=1e-12)
    assert p0 - out["p_supply"] > 900.0  # the draw is seen (about 950 Pa)


def _pressure_controller(out):
    # no force demand: the desired pressure is the bias, Patm + 450 kPa (docs/physics.md §4)
    assert out["p_des"] == pytest.approx(P_ATM + 450e3)
    # at rest with p = p_des nothing flows: AP = 0, and eq (12) inverted gives
    # Vreg = (p − Patm) / (90 kPa/V) = 5 V
    assert out["v_reg"] == pytest.approx(450e3 / 90e3, rel=1e-12)


def _table(out):
    assert out["y[1]"] == pytest.approx(10.0 * H * N) and out["y[2]"] == pytest.approx(-2.0)


def _lqr_quarter_car(out):
    # F_des = −K x with x = [defl, v_s, defl_tyre, v_u] = [0.01, 0, 0, 0]
    assert out["F_des"] == pytest.approx(-reference.quarter_car_lqr_gain()[0, 0] * 0.01, rel=1e-6)


def _lqr_half_car(out):
    import control

    A, B, _ = reference.half_car()
    K, _, _ = control.lqr(A, B, np.diag([16, 16, 4e4, 16]), np.diag([1e-9, 1e-9]))
    # [F_r, F_l] = −K x with only α2 = alpha_s = 0.01 rad
    assert [out["F_r_des"], out["F_l_des"]] == pytest.approx(list(-K[:, 2] * 0.01), rel=1e-5)


def _half_car_roll(out):
    # from rest under a held ay = 0.5 m/s²: x(T) = ∫0^T e^(A s) ds E ay, the upper
    # right block of expm([[A, E ay], [0, 0]] T)
    (A, _, E), s = reference.half_car(), 0.807
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A, E * 0.5
    a1, w1, a2, w2 = expm(M * T_END)[:4, 4]
    assert abs(a2) > 1e-3  # the body really rolled
    got = [out[n] for n in ("alpha_u", "omega_u", "alpha_s", "omega_s")]
    assert got == pytest.approx([a1, w1, a2, w2], rel=1e-7)
    assert out["defl_r"] == pytest.approx(s / 2 * (a2 - a1), rel=1e-7)
    assert out["defl_l"] == pytest.approx(-s / 2 * (a2 - a1), rel=1e-7)


def _chamber(t_end, v_reg, p_supply, p0, Cd=0.82, k=0.00025, T0=298.0, g=1.4, R=287.0,
             Ab=0.0129, h0=0.10):
    """Rigid chamber fed at a held command, eqs (12), (16), (18), written out; [p, mass in]."""
    rc = (2 / (g + 1)) ** (g / (g - 1))

    def flow(A, pu, Tu, pd):
        if pd >= pu:
            return 0.0
        r = max(pd / pu, rc)
        return Cd * A * pu * math.sqrt(2 * g / ((g - 1) * R * Tu)
                                       * (r ** (2 / g) - r ** ((g + 1) / g)))

    def f(t, x):
        pb = x[0]
        Tb = T0 * (pb / (P_ATM + 450e3)) ** ((g - 1) / g)   # isentrope through the rest state
        p_set = 90e3 * v_reg + P_ATM
        AP = min(max(k * (p_set - pb) / p_set, -k), k)
        m = flow(AP, p_supply, T0, pb) if AP > 0 else -flow(-AP, pb, Tb, P_ATM)
        return [g * R * Tb * m / (Ab * h0), max(m, 0.0)]
    return solve_ivp(f, (0.0, t_end), [p0, 0.0], method="DOP853", rtol=1e-10,
                     atol=[1e-6, 1e-15], dense_output=True).sol


def _pneumatic_actuator(out):
    # from the preload, a 7 V command fills the chamber from the default 900 kPa gauge
    # supply towards its 720 kPa gauge set-point
    ref = _chamber(T_END, 7.0, P_ATM + 900e3, P_ATM + 450e3)
    p = ref(T_END)[0]
    assert p - (P_ATM + 450e3) > 5e4  # it really filled
    # within models/actuator.py's stated bound |p − p_exact| <= 1e-7 p + 0.1 Pa
    assert abs(out["p"] - p) <= 1e-7 * p + 0.1, (out["p"], p)
    assert out["F_act"] == pytest.approx((out["p"] - P_ATM - 450e3) * 0.0129, rel=1e-12)
    # m_dot is the mean supply flow over the last step
    m_dot = (ref(T_END)[1] - ref(T_END - H)[1]) / H
    assert out["m_dot"] == pytest.approx(m_dot, rel=1e-6)


def _damper(out):
    # defl_rate = 0.5 m/s held: the rebound knee force 32.4 kN·s/m × 0.2 m/s, then
    # 11.34 kN·s/m over the remaining 0.3 m/s (models/damper.py), against the extension
    f = 32.4e3 * 0.2 + 11.34e3 * 0.3
    assert out["F_damper"] == pytest.approx(-f, rel=1e-12)
    assert out["P_diss"] == pytest.approx(f * 0.5, rel=1e-12)


CHECKS = {
    "Road": ({"kind": "step", "amplitude": 0.05, "t0": 0.02}, _road),
    "Manoeuvre": ({"kind": "step", "amplitude": 1.5, "t0": 0.02}, _manoeuvre),
    "Table": ("table", _table),
    "Tyre": ({"z_r": 0.01}, _tyre),
    "QuarterCar": ({"F_act": 3000.0}, _quarter_car),
    "HalfCarRoll": ({"a_y": 0.5}, _half_car_roll),
    "LqrQuarterCar": ({"defl": 0.01}, _lqr_quarter_car),
    "LqrHalfCar": ({"alpha_s": 0.01}, _lqr_half_car),
    "PressureController": (None, _pressure_controller),
    "PneumaticActuator": ({"v_reg": 7.0}, _pneumatic_actuator),
    "Reservoir": ({"m_dot_1": 0.01}, _reservoir),
    "Damper": ({"defl_rate": 0.5}, _damper),
}


@pytest.mark.parametrize("unit", sorted(CHECKS))
def test_fmu_steps_in_libcosim(tree, tmp_path, unit):
    start, check = CHECKS[unit]
    if start == "table":
        csv = tmp_path / "table.csv"
        csv.write_text("time,a,b\n0,0,-2\n1,10,-2\n")
        start = {"file": str(csv)}
    check(step(tree, unit, start))


@pytest.fixture(scope="module")
def exported(tree):
    ssp = tree / "out" / "quarter_car_lqr.ssp"
    run_fresh("tests.interop_tasks:export_ssp", str(tree / "examples" / "quarter_car_lqr.ssd"),
              str(ssp))
    return ssp


COLUMNS = ["car.z_s", "car.z_u", "car.defl"]


def test_exported_system_loads_in_libcosim_as_written(exported):
    """libcosim reads our annotations: their namespaces are declared on the SSD root."""
    r = run_fresh("tests.interop_tasks:libcosim_run_ssp", str(exported), 1e-3, 0.01, COLUMNS)
    assert r["ok"]
    assert set(r["values"]) == set(COLUMNS)  # every component and variable found by name


def test_exported_system_runs_in_libcosim(tree, exported):
    """libcosim runs the exported .ssp (Jacobi-like fixed step) like our master (Jacobi)."""
    ssp = exported
    ours = run_fresh("tests.interop_tasks:simulate", str(tree / "examples" /
                     "quarter_car_lqr.ssd"), COLUMNS, "jacobi", 0.8)
    theirs = run_fresh("tests.interop_tasks:libcosim_run_ssp", str(ssp), 1e-3, 0.8, COLUMNS)
    assert theirs["ok"]
    for c in COLUMNS:   # mid-bump (t0 0.5 s + 0.25 s): the car is well away from rest
        assert abs(ours[c][-1]) > 1e-3
        # both are Jacobi over the same FMUs: equal to rounding (measured 2e-15)
        assert theirs["values"][c] == pytest.approx(ours[c][-1], rel=1e-9)

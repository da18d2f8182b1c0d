"""The native ("third-party") C test FMUs: valid FMI 2.0, and the physics they claim.

Independent references: the tyre's closed form with docs/physics.md's numbers, and for the
vehicle the exact zero-order-hold solution from scipy's matrix exponential of
eqs (1)-(2) written out here.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from tests import interop_tasks as tasks

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc for native FMUs")]

MS, MU = 2305.0, 325.0
KS, KT = 42 * 9806.65, 112 * 9806.65      # kgf/mm, docs/physics.md §3
BS = 2 * 0.35 * math.sqrt(KS * MS)
F_STATIC = (MS + MU) * 9.81


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    d = tmp_path_factory.mktemp("native")
    return {name: tasks.build_native_fmu(name, d) for name in tasks.NATIVE_FMUS}


class Running:
    """An FMU2Slave driven by variable name, with the instance set up and initialised."""

    def __init__(self, fmu, tmp_path, start=None):
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), tmp_path),
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="x")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if start:
            self.set(**start)
        self.slave.exitInitializationMode()
        self.t = 0.0

    def set(self, **values):
        self.slave.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, *names):
        return self.slave.getReal([self.vr[n] for n in names])

    def step(self, h):
        self.slave.doStep(self.t, h)
        self.t += h

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


@pytest.mark.parametrize("name", sorted(tasks.NATIVE_FMUS))
def test_native_fmus_validate(native, name):
    assert validate_fmu(str(native[name])) == []


def test_tyre_units_and_declared_structure(native):
    md = read_model_description(str(native["tyre"]))
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["mm"].m == 1 and units["mm"].factor == 1e-3
    assert units["kN"].kg == 1 and units["kN"].s == -2 and units["kN"].factor == 1e3
    fz = next(v for v in md.outputs if v.variable.name == "Fz_total_kN")
    assert sorted(d.name for d in fz.dependencies) == sorted(
        ["hub_height_mm", "hub_speed_mm_s", "ground_height_mm", "ground_speed_mm_s"])


@pytest.mark.parametrize("hub_mm, ground_mm, expected_kN", [
    (0.0, 0.0, F_STATIC / 1e3),                       # static load only
    (-10.0, 0.0, (F_STATIC + KT * 0.010) / 1e3),      # hub 10 mm down: compressed
    (0.0, 5.0, (F_STATIC + KT * 0.005) / 1e3),        # ground 5 mm up
    (30.0, 0.0, 0.0),                                 # 30 mm up: KT·0.03 > F_static, off
])
def test_tyre_total_force_closed_form(native, tmp_path, hub_mm, ground_mm, expected_kN):
    tyre = Running(native["tyre"], tmp_path)
    tyre.set(hub_height_mm=hub_mm, ground_height_mm=ground_mm)
    fz, defl = tyre.get("Fz_total_kN", "deflection_mm")
    assert fz == pytest.approx(expected_kN, rel=1e-12, abs=1e-12)
    assert defl == pytest.approx(hub_mm - ground_mm)
    tyre.close()


def test_tyre_damping_acts_on_speed_difference(native, tmp_path):
    tyre = Running(native["tyre"], tmp_path, start={"cz": 2000.0})
    tyre.set(hub_speed_mm_s=-100.0, ground_speed_mm_s=50.0)
    assert tyre.get("Fz_total_kN")[0] == pytest.approx((F_STATIC + 2000.0 * 0.15) / 1e3)
    tyre.close()


def exact_zoh(x0, u, h, n):
    """x after n steps of h with inputs u = [F_tyre, F_act] held: eqs (1)-(2) split."""
    A = np.array([[0, 1, 0, 0],
                  [-KS / MS, -BS / MS, KS / MS, BS / MS],
                  [0, 0, 0, 1],
                  [KS / MU, BS / MU, -KS / MU, -BS / MU]])
    B = np.array([[0, 0], [0, 1 / MS], [0, 0], [1 / MU, -1 / MU]])
    M = expm(np.block([[A, B], [np.zeros((2, 6))]]) * h)
    x = np.asarray(x0, float)
    for _ in range(n):
        x = M[:4, :4] @ x + M[:4, 4:] @ u
    return x


@pytest.mark.parametrize("h, n", [(1e-3, 500), (1e-2, 50), (0.05, 10)])
def test_vehicle_matches_exact_zoh(native, tmp_path, h, n):
    car = Running(native["quarter_car"], tmp_path)
    u = np.array([1500.0, 4000.0])          # F_tyre, F_act held, N
    car.set(F_tyre=u[0], F_act=u[1])
    for _ in range(n):
        car.step(h)
    got = np.array(car.get("z_s", "v_s", "z_u", "v_u"))
    want = exact_zoh([0, 0, 0, 0], u, h, n)
    assert np.allclose(got, want, rtol=1e-8, atol=1e-11)
    a_s, a_u, defl, rate = car.get("a_s", "a_u", "defl", "defl_rate")
    f = KS * (got[0] - got[2]) + BS * (got[1] - got[3]) - u[1]
    assert a_s == pytest.approx(-f / MS) and a_u == pytest.approx((f + u[0]) / MU)
    assert defl == pytest.approx(got[0] - got[2]) and rate == pytest.approx(got[1] - got[3])
    car.close()


def test_vehicle_momentum_balance(native, tmp_path):
    """F_act is internal: with F_tyre = 0 the total momentum stays zero."""
    car = Running(native["quarter_car"], tmp_path)
    car.set(F_act=3000.0)
    for _ in range(200):
        car.step(1e-3)
    v_s, v_u = car.get("v_s", "v_u")
    assert MS * abs(v_s) > 0.1      # each mass moves: the balance is not trivially 0
    assert MS * v_s + MU * v_u == pytest.approx(0.0, abs=1e-9)
    car.close()


def test_vehicle_state_save_and_restore(native, tmp_path):
    car = Running(native["quarter_car"], tmp_path)
    car.set(F_act=3000.0)
    car.step(0.01)
    state = car.slave.getFMUState()
    car.step(0.01)
    first = car.get("z_s", "z_u")
    car.slave.setFMUState(state)
    car.t -= 0.01
    car.step(0.01)
    assert car.get("z_s", "z_u") == first
    car.slave.freeFMUState(state)
    car.close()

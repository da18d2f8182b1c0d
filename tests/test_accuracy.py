"""Accuracy of the co-simulated quarter car against one ODE assembled by hand.

The reference is the quarter car of docs/physics.md §1 with the tyre of docs/interfaces.md
(lift-off included), written out below as a single ODE and integrated by
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10); the LQR gain comes from
python-control's ``lqr`` with the cross term of index (4). Parameters are read from the
FMUs' model descriptions (their start values), so both sides use the same numbers.
The co-simulation holds the tyre force over each step, a first-order error in ``h``.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.fresh import ROOT, run_fresh
from tests.reference import quarter_car_lqr_gain

FMUS = ROOT / "build" / "fmus"
pytestmark = pytest.mark.skipif(not (FMUS / "QuarterCar.fmu").exists(),
                                reason="run `pneusim build` first (build/fmus)")
BUMP = {"road.kind": "bump", "road.amplitude": 0.05, "road.t0": 0.1, "road.duration": 0.25}
ISO = {"road.kind": "iso8608", "road.iso_class": "C", "road.speed": 60 / 3.6, "road.seed": 0}
STEPS = (1e-3, 5e-4, 2.5e-4)
RECORD = ["car.a_s", "car.z_s", "car.z_u"]


def _starts(fmu, names):
    from cosim import modeldesc

    md = modeldesc.read(FMUS / fmu)
    return {n: float(md.variables[n].start) for n in names}


def _road(params):
    if params["road.kind"] == "bump":
        A, t0, T = params["road.amplitude"], params["road.t0"], params["road.duration"]

        def road(t):  # zr = (A/2)(1 - cos(2π(t - t0)/T)) on [t0, t0 + T]
            w, inside = 2 * np.pi / T, (t >= t0) & (t <= t0 + T)
            return (np.where(inside, A / 2 * (1 - np.cos(w * (t - t0))), 0.0),
                    np.where(inside, A / 2 * w * np.sin(w * (t - t0)), 0.0))
        return road
    from models.road import Road, RoadParams  # the disturbance signal only

    model = Road(RoadParams(kind="iso8608", iso_class="C", speed=params["road.speed"],
                            seed=params["road.seed"]))
    return model.zv


def _damper():
    """The Damper FMU's characteristic f(v), typed in from docs/interfaces.md and the
    docstring's four lines (bilinear each side, knees), with the FMU's start values."""
    d = _starts("Damper.fmu", ["c_rebound", "c_compression", "v_knee_rebound",
                               "v_knee_compression", "c_rebound_blowoff",
                               "c_compression_blowoff"])
    cr, cc, kr, kc = d["c_rebound"], d["c_compression"], d["v_knee_rebound"], \
        d["v_knee_compression"]
    crb, ccb = d["c_rebound_blowoff"], d["c_compression_blowoff"]

    def f(v):
        return np.where(v >= 0, np.where(v <= kr, cr * v, cr * kr + crb * (v - kr)),
                        np.where(v >= -kc, cc * v, -cc * kc + ccb * (v + kc)))
    return f


def reference(params, stop, lqr=False, damper=False):
    """Sprung acceleration (m/s²) of the hand-assembled ODE, as a function of time.

    ``damper``: the suspension's damping is the Damper unit's f(żs − żu) instead of
    ``bs`` (quarter_car_nonlinear_damper.ssd: bs = 0, −f into F_act)."""
    p = _starts("QuarterCar.fmu", ["Ms", "Mu", "ks", "bs"])
    f = _damper() if damper else None
    if damper:
        p["bs"] = 0.0
    tyre = _starts("Tyre.fmu", ["kt", "ct", "F_static"])
    p["kt"] = tyre["kt"]
    rho = [_starts("LqrQuarterCar.fmu", [f"rho{i}"])[f"rho{i}"] for i in range(1, 5)]
    K = quarter_car_lqr_gain(rho, **{k: p[k] for k in ("Ms", "Mu", "ks", "kt", "bs")}).ravel() \
        if lqr else None
    road = _road(params)

    def force(t, x):  # scalar t and x of shape (4,), or arrays t (n,) and x (4, n)
        zs, vs, zu, vu = x
        zr, vr = road(t)
        F_tyre = np.maximum(tyre["kt"] * (zr - zu) + tyre["ct"] * (vr - vu), -tyre["F_static"])
        Fa = 0.0 if K is None else -(K[0] * (zs - zu) + K[1] * vs + K[2] * (zu - zr) + K[3] * vu)
        if f is not None:
            Fa = -f(vs - vu)
        a_s = (-p["ks"] * (zs - zu) - p["bs"] * (vs - vu) + Fa) / p["Ms"]
        a_u = (p["ks"] * (zs - zu) + p["bs"] * (vs - vu) - Fa + F_tyre) / p["Mu"]
        return a_s, a_u

    def rhs(t, x):
        a_s, a_u = force(t, x)
        return [x[1], a_s, x[3], a_u]

    sol = solve_ivp(rhs, (0, stop), np.zeros(4), method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True, max_step=1e-3)
    return lambda ts: force(ts, sol.sol(ts))[0]


# Two realizations of the road over 4 s: over 1 s (half of it the fade-in) the error at
# 1 ms moved with the seed from 3.3 % to 6.1 % for the LQR car; over 4 s, 4.4-5.1 %
# for seeds 0-3.
@pytest.mark.parametrize("system, road, stop", [
    ("quarter_car_passive", BUMP, 1.0), ("quarter_car_lqr", BUMP, 1.0),
    ("quarter_car_passive", ISO, 4.0), ("quarter_car_lqr", ISO, 4.0),
    ("quarter_car_passive", dict(ISO, **{"road.seed": 1}), 4.0),
    ("quarter_car_lqr", dict(ISO, **{"road.seed": 1}), 4.0),
    ("quarter_car_nonlinear_damper", BUMP, 1.0)],
    ids=["passive-bump", "lqr-bump", "passive-iso-seed0", "lqr-iso-seed0",
         "passive-iso-seed1", "lqr-iso-seed1", "damper-bump"])
def test_sprung_acceleration_converges_to_the_reference(system, road, stop):
    ssd = str(ROOT / "examples" / f"{system}.ssd")
    ref = reference(road, stop, lqr=system.endswith("lqr"), damper=system.endswith("damper"))
    errors = []
    for r in run_fresh("tests.cosim_tasks:example_steps", ssd, stop, STEPS, road, RECORD):
        a_ref = ref(r["time"])
        errors.append(np.sqrt(np.mean((r["car.a_s"] - a_ref) ** 2)) / np.sqrt(np.mean(a_ref ** 2)))
    print(system, road["road.kind"], road.get("road.seed"), ["%.4f" % e for e in errors])
    assert errors[0] < 0.06, errors
    assert errors[-1] < 0.02, errors
    assert errors[0] / errors[1] > 1.8 and errors[1] / errors[2] > 1.8, errors


def test_the_damper_made_linear_reproduces_the_passive_car():
    """quarter_car_nonlinear_damper.ssd with every slope of the Damper at the passive
    car's bs is the passive car with its damping exchanged over the step instead of
    inside the exact ZOH step: the difference is first order in h (measured 0.43 % RMS
    of a_s at 1 ms, 0.21 % at 0.5 ms), and the nonlinear default is another car (23 %)."""
    bs = _starts("QuarterCar.fmu", ["bs"])["bs"]
    linear = dict(BUMP, **{f"damper.{n}": bs for n in (
        "c_rebound", "c_compression", "c_rebound_blowoff", "c_compression_blowoff")})
    ssd = str(ROOT / "examples" / "{}.ssd")
    steps = (1e-3, 5e-4)
    passive = run_fresh("tests.cosim_tasks:example_steps", ssd.format("quarter_car_passive"),
                        1.0, steps, BUMP, RECORD)
    damped = run_fresh("tests.cosim_tasks:example_steps",
                       ssd.format("quarter_car_nonlinear_damper"), 1.0, steps, linear, RECORD)
    default = run_fresh("tests.cosim_tasks:example_steps",
                        ssd.format("quarter_car_nonlinear_damper"), 1.0, steps[:1], BUMP,
                        RECORD)[0]

    def rel(a, b):
        return np.sqrt(np.mean((a["car.a_s"] - b["car.a_s"]) ** 2)) / \
            np.sqrt(np.mean(b["car.a_s"] ** 2))
    errors = [rel(d, p) for d, p in zip(damped, passive)]
    print("damper made linear vs passive", ["%.4f" % e for e in errors],
          "default damper vs passive %.3f" % rel(default, passive[0]))
    assert errors[0] < 0.01 and errors[0] / errors[1] > 1.8, errors
    assert rel(default, passive[0]) > 0.05
    # what the digressive, asymmetric default does to the bump (docs/physics.md §8):
    # softer at speed (lower peak body acceleration), softer in compression (more
    # travel), stiffer in rebound (less travel)
    p, d = passive[0], default
    defl_p, defl_d = p["car.z_s"] - p["car.z_u"], d["car.z_s"] - d["car.z_u"]
    assert abs(d["car.a_s"]).max() < 0.9 * abs(p["car.a_s"]).max()
    assert defl_d.min() < defl_p.min() - 2e-3 and defl_d.max() < defl_p.max() - 2e-3

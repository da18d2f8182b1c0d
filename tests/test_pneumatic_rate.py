"""Controller and actuator at the 1 ms base step track the pressure as well as at 0.25 ms,
and as the continuous-time law does.

docs/physics.md §5: with the regulator *voltage* held over a step, the sampled pressure
loop has the per-step ratio ``1 − C (1 − e^(−λh))/λ`` (0.61 at 1 ms): no overshoot. The
pneumatic examples therefore run the pair at the base step. This checks the claim in
the closed loop against two references. The 0.25 ms pair (the finer sampling of the
same law): on the paper's bump and on an ISO 8608 class C road the RMS tracking error
``p − p_des`` at 1 ms is within 10 % of the 0.25 ms one. And, independent of the code,
the law in continuous time (eq 22 with the Ṗdes filter, closed through the chamber of
eq 18 and the regulator's 0–10 V range, written out below and solved by ``solve_ivp``)
driven by the demand and deflection the run recorded: the sampled pair stays within
what the law moves the pressure in one step. On a step of the force demand (replayed,
chamber at rest) the 1 ms pair reaches the demand without overshoot, and a step after
rest overshoots by the continuous law's own overshoot.
"""
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests.fresh import run_fresh, ROOT

QC = ROOT / "examples" / "quarter_car_pneumatic.ssd"
RATES = (Fraction(1), Fraction(1, 4))
H = 1e-3  # the base step, s

# Table III and docs/physics.md §4-5, typed in here: the reference uses no project code.
P_ATM, P_BIAS, AB, H0 = 101356.0, 450e3, 0.0129, 0.10
GAMMA, R_AIR, T_SUPPLY, CD, K_REG = 1.4, 287.0, 298.0, 0.82, 2.5e-4
PA_PER_V, V_MAX = 90e3, 10.0
C_LAW, TAU_D = 400.0, 0.002


def _orifice(A, pu, Tu, pd):
    """Eq (16), choked below the critical ratio (docs/physics.md §4), kg/s."""
    if pd >= pu or A <= 0.0:
        return 0.0
    g = GAMMA
    r = max(pd / pu, (2 / (g + 1)) ** (g / (g - 1)))
    return CD * A * pu * math.sqrt(2 * g / ((g - 1) * R_AIR * Tu)
                                   * (r ** (2 / g) - r ** ((g + 1) / g)))


def _regulator_flow(v, pb, ps, Tb):
    """Mass flow into the chamber at command v: eq (12) (opening clamped to ±k), eq (16)."""
    p_set = PA_PER_V * v + P_ATM
    AP = min(max(K_REG * (p_set - pb) / p_set, -K_REG), K_REG)
    return _orifice(AP, ps, T_SUPPLY, pb) if AP > 0 else -_orifice(-AP, pb, Tb, P_ATM)


def continuous_law(t, F_des, defl, defl_rate, p_supply, p0, breaks=()):
    """Eqs (20)-(22) in continuous time, closed through the chamber, on the times ``t``.

    ``F_des``, ``defl``, ``defl_rate``, ``p_supply`` are functions of time. The desired
    pressure is ``Patm + Pbias + F_des/Ab`` clipped to ``[Patm, p_supply]``; its rate is
    estimated by ``s/(τd s + 1)`` (the state ``x`` is its low-pass, ``Ṗdes ≈ (p_des − x)/τd``);
    eq (22) asks ``Ṗb = Ṗdes + C (p_des − Pb)``, eq (18) solved for ṁ gives the mass flow
    that does it, which the regulator can pass only between its 0 V and 10 V flows
    (eq 12 is monotonic in the command); eq (18) then moves the chamber. State [Pb, x],
    integrated by DOP853 piece by piece between ``breaks`` (discontinuities of the inputs).
    """
    g = GAMMA

    def p_des_at(s):
        return min(max(P_ATM + P_BIAS + F_des(s) / AB, P_ATM), p_supply(s))

    def rhs(s, y):
        pb, x = y
        ps, p_des = p_supply(s), p_des_at(s)
        rate = (p_des - x) / TAU_D
        V, V_dot = AB * (H0 + defl(s)), AB * defl_rate(s)
        Tb = T_SUPPLY * (pb / (P_ATM + P_BIAS)) ** ((g - 1) / g)   # through the rest state
        want = rate + C_LAW * (p_des - pb)                         # eq (22)
        m = (want * V + g * pb * V_dot) / (g * R_AIR * Tb)         # eq (18) for ṁ
        m = min(max(m, _regulator_flow(0.0, pb, ps, Tb)), _regulator_flow(V_MAX, pb, ps, Tb))
        return [(g * R_AIR * Tb * m - g * pb * V_dot) / V, rate]

    edges = [t[0], *[b for b in breaks if t[0] < b < t[-1]], t[-1]]
    y, out = [p0, p_des_at(t[0])], []
    for a, b in zip(edges, edges[1:]):
        last = b == t[-1]
        keep = t[(t >= a) & ((t <= b) if last else (t < b))]
        sol = solve_ivp(rhs, (a, b), y, t_eval=keep, method="DOP853", rtol=1e-9,
                        atol=[1e-3, 1e-3], max_step=2.5e-4)
        assert sol.success, sol.message
        out.append(sol.y[0])
        y = sol.y[:, -1]
    return np.concatenate(out)


def reference_of_run(run):
    """The continuous law driven by what the run recorded (linear between samples)."""
    t = run["time"]

    def signal(name):
        x = run[name]
        return lambda s: float(np.interp(s, t, x))
    return continuous_law(t, signal("lqr.F_des"), signal("car.defl"),
                          signal("car.defl_rate"), signal("reservoir.p_supply"),
                          run["actuator.p"][0])


def closed_loop(rate, params, stop):
    """Run the quarter-car pneumatic example with the pair at ``rate``; record what the
    tracking and the continuous reference need."""
    import warnings

    import cosim

    system = cosim.load(QC)
    for name in ("controller", "actuator"):
        system.components[name].rate = Fraction(rate)
    record = ["actuator.p", "controller.p_des", "controller.v_reg", "car.a_s",
              "lqr.F_des", "car.defl", "car.defl_rate", "reservoir.p_supply"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(system, stop=stop, params=params, record=record)
    return {k: np.asarray(res[k]) for k in ["time", *record]}


def demand_step(rate, table, F_step, stop, t_step=0.0):
    """Replay a step of F_des (deflection 0) at ``t_step`` into the pair at ``rate``."""
    import warnings

    import cosim
    from examples.paper.replay import build_system, write_table

    if t_step > 0.0:
        t, F = [0.0, t_step, t_step + 1e-6, stop], [0.0, 0.0, F_step, F_step]
    else:
        t, F = [0.0, stop], [F_step, F_step]
    write_table(table, t, {"F_des": F, "defl": np.zeros(len(t)),
                           "defl_rate": np.zeros(len(t))})
    system = build_system("quarter", rate=Fraction(rate))
    record = ["actuator.p", "controller.p_des", "reservoir.p_supply"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(system, stop=stop, params={"table.file": str(table)},
                             record=record)
    return {k: np.asarray(res[k]) for k in ["time", *record]}


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _rms_error(run, t_from):
    keep = run["time"] >= t_from
    return _rms(run["actuator.p"][keep] - run["controller.p_des"][keep])


def _against_continuous(run):
    """RMS of p − p_ref and what the law moves p in one step, RMS(dp_ref/dt)·h, Pa."""
    p_ref = reference_of_run(run)
    # the controller's desired pressure is the closed form the reference uses
    p_des = np.clip(P_ATM + P_BIAS + run["lqr.F_des"] / AB, P_ATM, run["reservoir.p_supply"])
    assert np.allclose(run["controller.p_des"], p_des, rtol=1e-12, atol=1e-6)
    return _rms(run["actuator.p"] - p_ref), _rms(np.gradient(p_ref, run["time"])) * H


@pytest.mark.parametrize("road, stop", [
    ({"road.kind": "bump"}, 2.0),
    ({"road.kind": "iso8608", "road.iso_class": "C", "road.n_waves": 400}, 4.0),
])
def test_base_step_pair_tracks_like_the_fine_one(road, stop):
    runs = {r: run_fresh("tests.test_pneumatic_rate:closed_loop", r, road, stop)
            for r in RATES}
    fine, base = runs[Fraction(1, 4)], runs[Fraction(1)]
    err_fine, err_base = _rms_error(fine, 0.0), _rms_error(base, 0.0)
    assert err_fine > 100.0  # the demand moves: a real tracking error, in Pa
    assert abs(err_base - err_fine) <= 0.10 * err_fine, (err_base, err_fine)
    # and the body sees the same suspension (RMS sprung acceleration within 10 %)
    a_fine, a_base = (_rms(r["car.a_s"]) for r in (fine, base))
    assert abs(a_base - a_fine) <= 0.10 * a_fine, (a_base, a_fine)
    # The continuous law, driven by the same demand and deflection: the pair samples
    # its inputs and holds its voltage for a step, and the valve saturates here (about
    # 11 % of the time, where law and sampled pair switch in and out of the clamp up to
    # a step apart), so the 1 ms pressure may be off by what p moves in one step.
    # Measured: 0.45 of it on both roads (margin 2.2); a gain C of 40 instead of 400
    # gives 1.9-2.1.
    dev, one_step = _against_continuous(base)
    assert dev < one_step, (dev, one_step)


def test_base_step_pair_follows_the_continuous_law_unsaturated():
    """A 10 mm bump keeps the valve inside 0-10 V: there the 1 ms pair is the continuous
    law sampled, with no clamp to hide a wrong gain or a missing term."""
    run = run_fresh("tests.test_pneumatic_rate:closed_loop", Fraction(1),
                    {"road.kind": "bump", "road.amplitude": 0.01}, 2.0)
    v = run["controller.v_reg"]
    assert np.all((v > 0.0) & (v < V_MAX)), (v.min(), v.max())
    dev, one_step = _against_continuous(run)
    assert one_step > 500.0  # the law moves the pressure, Pa per step (measured 867)
    # measured 0.11 of a step (98 Pa); a gain C of 40 gives 1.7, a law that leaves out
    # the chamber's volume change (V̇ in eq 18) 0.81
    assert dev < 0.3 * one_step, (dev, one_step)


def _overshoot(run, t_from, p=None):
    """Largest excursion of p past the final demand, Pa (<= 0: none), and the step."""
    t, p_des = run["time"], run["controller.p_des"]
    p = run["actuator.p"] if p is None else p
    target, p0 = p_des[-1], p[0]
    after = t >= t_from
    assert abs(p_des[after] - target).max() < 1e-6 * target  # a clean step in demand
    return float((np.sign(target - p0) * (p[after] - target)).max()), abs(target - p0)


@pytest.mark.parametrize("F_step", [800.0, -800.0])
def test_base_step_pair_does_not_overshoot_a_demand_step(tmp_path, F_step):
    """Demand present from t = 0, chamber at the preload: the sampled feedback alone."""
    stop = 0.4
    run = run_fresh("tests.test_pneumatic_rate:demand_step", Fraction(1),
                    tmp_path / "step.csv", F_step, stop)
    over, size = _overshoot(run, 0.0)
    assert size > 50e3  # a step worth tracking, Pa
    assert over <= 0.1  # never past the demand (0.1 Pa: the integrator's stated error)
    assert abs(run["actuator.p"][-1] - run["controller.p_des"][-1]) < 1e-3 * size


def _step_reference(run, F_step, t_step):
    """The continuous law on the same replayed step (deflection 0, chamber at rest).

    The pair first sees the new demand at the first communication point after the
    table's step (the table ramps over 1 µs from ``t_step``); the reference steps there.
    """
    t = run["time"]
    t_on = float(t[np.argmax(t > t_step)])
    return continuous_law(t, lambda s: F_step if s >= t_on else 0.0, lambda s: 0.0,
                          lambda s: 0.0,
                          lambda s: float(np.interp(s, t, run["reservoir.p_supply"])),
                          run["actuator.p"][0], breaks=(t_on,))


def test_demand_step_mid_run_overshoots_as_the_continuous_law(tmp_path):
    """A demand step after rest kicks the dp_des/dt filter (eq 22's feedforward): the
    continuous law itself overshoots, and the sampled pair's overshoot tends to it as
    the step shrinks, so that overshoot is the law's, not the 1 ms sampling's (docs/physics.md
    §5 gives both sizes)."""
    F_step, t_step = 800.0, 0.05
    over = {}
    for r in RATES:
        run = run_fresh("tests.test_pneumatic_rate:demand_step", r,
                        tmp_path / f"step{r.denominator}.csv", F_step, 0.4, t_step=t_step)
        over[r], size = _overshoot(run, t_step + 0.001)
        assert size > 50e3  # Pa
        o_ref, size_ref = _overshoot(run, t_step + 0.001, _step_reference(run, F_step, t_step))
    fine, base = over[Fraction(1, 4)], over[Fraction(1)]
    # the law's own overshoot, measured 2.9 % of the step (1.8 kPa; saturated at first)
    assert o_ref > 0.02 * size_ref, (o_ref, size_ref)
    # sampling adds to it (measured 3.9 % at 0.25 ms, 7.0 % at 1 ms), to first order in
    # h: the excess over the continuous law shrinks about 4-fold with a 4-fold step
    # (measured 3.9), so the Richardson extrapolation to h -> 0 is the continuous
    # law's overshoot (measured within 1.1 %; with a gain C of 40 the pair does not
    # overshoot at 0.25 ms and by 0.15 kPa at 1 ms)
    assert o_ref < fine < base, (o_ref, fine, base)
    assert 2.5 < (base - o_ref) / (fine - o_ref) < 6.0, (o_ref, fine, base)
    assert fine - (base - fine) / 3 == pytest.approx(o_ref, rel=0.1), (o_ref, fine, base)

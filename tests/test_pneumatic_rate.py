"""Controller and actuator at the 1 ms base step track the pressure as well as at 0.25 ms.

docs/physics.md §5: with the regulator *voltage* held over a step, the sampled pressure
loop has the per-step ratio ``1 − C (1 − e^(−λh))/λ`` (0.61 at 1 ms): no overshoot. The
pneumatic examples therefore run the pair at the base step. This checks the claim in
the closed loop against the 0.25 ms pair as the reference (the finer sampling of the
same law): on the paper's bump and on an ISO 8608 class C road the RMS tracking error
``p − p_des`` at 1 ms is within 10 % of the 0.25 ms one, and on a step of the force
demand (replayed, chamber at rest) the 1 ms pair reaches the demand without overshoot.
"""
from fractions import Fraction

import numpy as np
import pytest

from tests.fresh import run_fresh, ROOT

QC = ROOT / "examples" / "quarter_car_pneumatic.ssd"
RATES = (Fraction(1), Fraction(1, 4))


def closed_loop(rate, params, stop):
    """Run the quarter-car pneumatic example with the pair at ``rate``; p, p_des, a_s."""
    import warnings

    import cosim

    system = cosim.load(QC)
    for name in ("controller", "actuator"):
        system.components[name].rate = Fraction(rate)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(system, stop=stop, params=params,
                             record=["actuator.p", "controller.p_des", "car.a_s"])
    return {k: np.asarray(res[k]) for k in ("time", "actuator.p", "controller.p_des",
                                               "car.a_s")}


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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = cosim.simulate(system, stop=stop, params={"table.file": str(table)},
                             record=["actuator.p", "controller.p_des"])
    return {k: np.asarray(res[k]) for k in ("time", "actuator.p", "controller.p_des")}


def _rms_error(run, t_from):
    keep = run["time"] >= t_from
    return float(np.sqrt(np.mean((run["actuator.p"][keep] - run["controller.p_des"][keep])
                                 ** 2)))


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
    a_fine, a_base = (float(np.sqrt(np.mean(r["car.a_s"] ** 2))) for r in (fine, base))
    assert abs(a_base - a_fine) <= 0.10 * a_fine, (a_base, a_fine)


def _overshoot(run, t_from):
    """Largest excursion of p past the final demand, Pa (<= 0: none), and the step."""
    t, p, p_des = run["time"], run["actuator.p"], run["controller.p_des"]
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


def test_demand_step_mid_run_overshoots_at_both_rates(tmp_path):
    """A demand step after rest kicks the dp_des/dt filter (eq 22's feedforward): the
    pressure overshoots at 0.25 ms as well, so that overshoot is the law's, not the
    1 ms sampling's (docs/physics.md §5 gives both sizes)."""
    over = {r: _overshoot(run_fresh("tests.test_pneumatic_rate:demand_step", r,
                                    tmp_path / f"step{r.denominator}.csv", 800.0, 0.4,
                                    t_step=0.05), 0.06)
            for r in RATES}
    for r, (o, size) in over.items():
        assert 0.01 * size < o < 0.2 * size, (r, o, size)

"""Long runs (issue 14): 60 s of the pneumatic quarter car on an ISO 8608 class D road
and of the pneumatic half car through repeated double lane changes finish, draw air
only one way, and state an air budget that agrees with the reservoir's conservation
law and with the traces.

The suite runs one run of each car; the whole matrix (classes C and D, two seeds each,
and both half-car seeds) is ``python -m examples.long_runs`` (``make long``).
"""
import numpy as np
import pytest

from examples import long_runs
from examples.paper.runner import run_all
from models import metrics
from models.reservoir import ReservoirParams

RES = ReservoirParams()
P_BIAS = 101356.0 + 450e3        # the chambers' bias pressure, absolute (Table III, §4)


def _check(res, stop):
    t = res["time"]
    assert t[-1] == pytest.approx(stop)
    used, p = res["reservoir.m_used"], res["reservoir.p_supply"]
    # the supply only gives air (m_used never falls), and every gram drawn is missing
    # from the isothermal reservoir: p = p0 - R T0 m_used / V (no compressor)
    assert np.all(np.diff(used) >= 0.0)
    assert used[-1] > 0.1                                  # it really drew air
    np.testing.assert_allclose(p, RES.p0 - RES.R * RES.T0 * used / RES.V, rtol=1e-12)
    b = metrics.air_budget(t, used, p, P_BIAS)
    assert res["reservoir.m_dot_mean"][-1] == pytest.approx(b["mean"], rel=1e-9)
    t_low = res["reservoir.t_supply_low"][-1]
    if b["t_low"] is None:
        assert t_low == -1.0
        assert res["reservoir.m_dot_needed"][-1] == pytest.approx(b["mean"], rel=1e-9)
    else:   # the unit's exact crossing lies within the step before the first sample below
        assert b["t_low"] - 1e-3 <= t_low <= b["t_low"]
        assert res["reservoir.m_dot_needed"][-1] == pytest.approx(b["needed"], rel=1e-3)
    return b


@pytest.mark.slow
def test_quarter_car_60_s_on_a_class_d_road(tmp_path):
    run = long_runs.quarter_run("D", 2)
    res = run_all([run], workers=1, log=lambda s: None)[run.name]
    b = _check(res, 60.0)
    # class D at 60 km/h drains the 90 L reservoir below the chambers' bias
    assert b["t_low"] is not None and b["needed"] > RES.m_dot_compressor


@pytest.mark.slow
def test_half_car_60_s_of_lane_changes(tmp_path):
    run = long_runs.half_run(1, tmp_path)
    res = run_all([run], workers=1, log=lambda s: None)[run.name]
    _check(res, 60.0)
    assert np.abs(res["car.alpha_s"]).max() > 0.01        # it rolled (rad)

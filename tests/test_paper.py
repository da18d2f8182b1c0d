"""The paper report's machinery: estimator, model curves, replay table, a reduced run.

Independent references: scipy.signal.lsim and closed-form transfer functions for the
estimator, python-control for the state-space curves, the models' own table reader for
the replay CSV, the pressure law's closed form Pbdes = Patm + Pbias + Fdes/Ab for the
replayed demand, and the state-space model for the co-simulated frequency response.
"""
import csv

import control
import numpy as np
import pytest
from scipy import signal

from examples.paper import analysis, freqresp, pipeline, replay, scenarios
from examples.paper.runner import Run, run_all
from models import quarter_car as qc
from models.pneumatic import PneumaticParams
from models.table import Table

FMUS = pipeline.FMU_DIR


def _second_order(f0, zeta):
    w = 2 * np.pi * f0
    return signal.lti([w * w], [1.0, 2 * zeta * w, w * w])


def test_estimator_recovers_known_transfer_function():
    """Exact DFT bins of the last period give H(jω) of a system simulated by lsim."""
    ms = freqresp.Multisine(period=4.0, bins=freqresp.log_bins(4.0, 0.25, 20.0, 20),
                            fade=0.5, settle=2.0)
    fs = 4000.0
    t = np.arange(int(ms.duration * fs) + 1) / fs
    z, _ = ms.road(t)
    sys = _second_order(3.0, 0.2)
    _, y, _ = signal.lsim(sys, z, t)
    H = freqresp.frf_bins(z, y, fs, ms.period, ms.bins)
    _, H_true = signal.freqresp(sys, 2 * np.pi * ms.freqs)
    assert np.max(np.abs(H / H_true - 1)) < 2e-3
    # A slow mode still ringing in the analysed period spoils the estimate: the
    # settling time of the scenario matters, and the check above is not vacuous.
    slow = _second_order(0.5, 0.01)
    _, y_slow, _ = signal.lsim(slow, z, t)
    H_slow = freqresp.frf_bins(z, y_slow, fs, ms.period, ms.bins)
    _, H_slow_true = signal.freqresp(slow, 2 * np.pi * ms.freqs)
    assert np.max(np.abs(H_slow / H_slow_true - 1)) > 0.05


def test_multisine_rate_is_the_derivative_of_the_height():
    ms = freqresp.Multisine(period=10.0, bins=freqresp.log_bins(10.0, 0.1, 30.0, 30))
    t = np.linspace(0.0, 3.0, 300001)
    z, v = ms.road(t)
    assert z[0] == 0.0 and v[0] == 0.0
    dz = np.gradient(z, t)
    assert np.max(np.abs(dz - v)[1:-1]) < 1e-4 * np.max(np.abs(v))


def test_bins_cover_band_and_requested_frequencies():
    bins = freqresp.log_bins(10.0, 0.1, 30.0, 45, (2.008, 10.03))
    assert bins[0] == 1 and bins[-1] == 300
    assert 20 in bins and 100 in bins
    assert list(bins) == sorted(set(bins))


@pytest.mark.parametrize("controlled", [False, True])
def test_model_curves_match_python_control(controlled):
    p = qc.QuarterCarParams()
    A, B, L = qc.paper_state_space(p)
    C1, D1 = qc.sprung_acceleration_output(p)
    if controlled:
        Q, N, R = qc.lqr_weights(p)
        K, _, _ = control.lqr(A, B, Q, R, N)
        A, C1 = A - B @ K, C1 - D1 @ K
    C = np.vstack([C1, [[0, 0, 1, 0]]])
    f = np.array([0.3, 2.0, 5.0, 10.0, 25.0])
    w = 2 * np.pi * f
    # Road displacement in: velocity disturbance times s.
    ref = np.array([control.ss(A, L, C, 0)(1j * wi)[:, 0] * 1j * wi for wi in w])
    got = freqresp.model_frf(f, controlled)
    np.testing.assert_allclose(got["a_s"], ref[:, 0], rtol=1e-6)
    np.testing.assert_allclose(got["defl_tyre"], ref[:, 1], rtol=1e-6)


def test_resonances_are_the_body_and_wheel_modes():
    A, _, _ = qc.paper_state_space(qc.QuarterCarParams())
    wn = np.sort(np.abs(np.linalg.eigvals(A))) / (2 * np.pi)
    body, hop = freqresp.resonances()
    assert abs(body - wn[0]) / wn[0] < 0.15 and abs(hop - wn[-1]) / wn[-1] < 0.15


def test_replay_csv_round_trip(tmp_path):
    """What table_from_run writes, the project's Table reader gives back bit for bit."""
    t = np.arange(0, 0.05, 1e-3)
    res = {"time": t, "lqr.F_des": 1e3 * np.sin(t * 77.0) / 3.0,
           "car.defl": 1e-3 * np.cos(t * 5.0), "car.defl_rate": np.exp(-t) / 7.0}
    path = replay.write_table(tmp_path / "r.csv", *replay.table_from_run(res, "quarter"))
    table = Table.from_csv(path)
    assert table.columns == tuple(scenarios.QC_REPLAY)
    for i, ti in enumerate(t):
        np.testing.assert_array_equal(
            table.value(ti), [res[v][i] for v in scenarios.QC_REPLAY.values()])
    with open(path) as f:
        header = next(csv.reader(f))
    # The Table unit's y[k] is data column k: what the replay system connects.
    for col in scenarios.QC_REPLAY:
        assert replay.table_output("quarter", col) == f"table.y[{header.index(col)}]"


def test_write_table_refuses_bad_time(tmp_path):
    with pytest.raises(ValueError, match="strictly increasing"):
        replay.write_table(tmp_path / "x.csv", [0.0, 0.0, 1.0], {"a": [1, 2, 3]})
    with pytest.raises(ValueError, match="column 'a'"):
        replay.write_table(tmp_path / "x.csv", [0.0, 1.0], {"a": [1, 2, 3]})


def test_pressure_metrics_of_a_delayed_first_order_response():
    dt, delay = 1e-4, 5e-3
    t = np.arange(0.0, 1.0, dt)
    pd = 5e5 + 1e5 * np.sin(2 * np.pi * 3 * t)
    p = 5e5 + 1e5 * np.sin(2 * np.pi * 3 * (t - delay))
    v = np.where(t < 0.1, 10.0, 5.0)
    m_used = 0.002 * t
    res = {"time": t, "controller.p_des": pd, "actuator.p": p, "controller.v_reg": v,
           "reservoir.m_used": m_used}
    m = analysis.pressure_metrics(res)
    assert m["lag"] == pytest.approx(delay * 1e3, rel=1e-2)
    # RMS of the difference of two unit sines shifted by φ is √2 sin(φ/2) · amplitude/√2·√2.
    phi = 2 * np.pi * 3 * delay
    assert m["err_rms"] == pytest.approx(1e5 * np.sqrt(2) * np.sin(phi / 2) / 1e3, rel=1e-2)
    assert m["t_sat"] == pytest.approx(0.1, abs=2 * dt)
    assert m["air"] == pytest.approx(0.002 * t[-1] * 1e3)


def _needs_fmus():
    missing = [f for f in ("Table", "Tyre", "QuarterCar", "LqrQuarterCar", "Road",
                           "PressureController", "PneumaticActuator", "Reservoir")
               if not (FMUS / f"{f}.fmu").is_file()]
    if missing:
        pytest.skip(f"FMUs not built ({', '.join(missing)}): run make fmus")


def test_reduced_report_runs(tmp_path):
    """One short run of each kind through the real runner, in fresh worker processes.

    - a multisine through the passive quarter car: the measured response agrees with
      the state-space model within 5 % at the body mode and at wheel hop;
    - a step on the LQR car, then its demand replayed into the pressure loop: the
      replayed table reproduces the recorded demand, and the controller's desired
      pressure is the closed form Patm + Pbias + Fdes/Ab of the law.
    """
    _needs_fmus()
    step = scenarios.STEP
    ms = freqresp.Multisine(period=2.0, bins=(1, 4, 10, 20, 40), fade=0.5, settle=2.0)
    t = np.arange(int(round(ms.duration / step)) + 1) * step
    z, v = ms.road(t)
    road_csv = replay.write_table(tmp_path / "ms.csv", t, {"z_r": z, "v_r": v})
    ev = next(e for e in scenarios.EVENTS if e.key == "qc_step")
    lqr_run = scenarios.event_runs(ev)[0]
    lqr_run.stop = 0.4
    rep = pipeline.replay_run(ev, tmp_path)
    rep.stop = 0.4
    runs = [Run("fr", pipeline.table_road_system("passive", road_csv), ms.duration, step,
                record=["road.y[1]", "car.a_s", "tyre.defl_tyre"],
                rename={"road.y[1]": "road.z_r"}), lqr_run, rep]
    lines = []
    res = run_all(runs, workers=2, log=lines.append)
    assert len(lines) == 3

    measured = analysis.measured_frf(res["fr"], ms)
    agree = analysis.frf_agreement(measured, ms, False, {"body": 2.0, "hop": 10.0})
    assert all(abs(d) < 0.05 for _, d in agree.values()), agree

    parent, replayed = res["qc_step_lqr"], res["qc_step_replay"]
    np.testing.assert_allclose(replayed["table.y[1]"], parent["lqr.F_des"], atol=1e-9)
    pp = PneumaticParams()
    expected = np.clip(pp.p_atm + pp.p_bias + parent["lqr.F_des"] / pp.Ab,
                       pp.p_atm, replayed["reservoir.p_supply"])
    np.testing.assert_allclose(replayed["controller.p_des"], expected, rtol=1e-9, atol=1.0)
    assert np.ptp(parent["lqr.F_des"]) > 1e3  # the step did excite the car
    m = analysis.pressure_metrics(replayed)
    assert 0 < m["lag"] < 20 and m["air"] > 0
    # Air is conserved between the units: the reservoir holds the actuator's m_dot (its
    # mean supply flow over the step just taken) over the next step, so what it reports
    # used is the left rectangle sum of the recorded m_dot, and "air" is its total, g.
    t, m_dot = replayed["time"], replayed["actuator.m_dot"]
    used = np.concatenate([[0.0], np.cumsum(m_dot[:-1] * np.diff(t))])
    assert used[-1] > 1e-4  # the step drew air, kg
    np.testing.assert_allclose(replayed["reservoir.m_used"], used, rtol=1e-9,
                               atol=1e-12 * used[-1])
    assert m["air"] == pytest.approx(used[-1] * 1e3, rel=1e-9)


def test_failed_run_is_one_line_naming_the_run(tmp_path):
    """A user error inside a worker comes back as one CosimError line naming the run."""
    _needs_fmus()
    from cosim.errors import CosimError

    bad = Run("bad_road", scenarios.system_path("quarter_car_passive"), 0.01,
              scenarios.STEP, params={"road.kind": "no-such-road"}, record=["car.a_s"])
    with pytest.raises(CosimError) as info:
        run_all([bad], workers=1, log=lambda s: None)
    msg = str(info.value)
    assert "bad_road" in msg and "road" in msg.split("failed:")[1] and "\n" not in msg


def test_missing_fmus_are_refused_in_one_line(monkeypatch, tmp_path):
    from cosim.errors import CosimError

    monkeypatch.setattr(pipeline, "FMU_DIR", tmp_path)
    with pytest.raises(CosimError, match=r"Road\.fmu not found.*make fmus"):
        pipeline.check_inputs()


def test_replay_tables_ask_for_every_column_their_systems_read():
    # each replayed column is read by the system, so min_columns is the column count
    for car, spec in (("quarter", scenarios.QC_REPLAY), ("half", scenarios.HC_REPLAY)):
        table = replay.build_system(car).components["table"]
        assert table.parameters["min_columns"] == len(spec), car
    road = pipeline.table_road_system("lqr", "x.csv").components["road"]
    assert road.parameters["min_columns"] == 2             # z_r, v_r

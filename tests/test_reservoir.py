"""Reservoir: isothermal mass balance (closed form) and compressor hysteresis."""
import os
import subprocess
import sys

import numpy as np
import pytest

from models import metrics
from models.reservoir import DRAW_ROUNDING, DrawError, Reservoir, ReservoirParams, draw
from tests.fresh import ROOT

R_AIR, T0 = 287.0, 298.0


def test_defaults_are_the_paper_rig():
    res = Reservoir(ReservoirParams())
    assert res.p_supply == pytest.approx(900e3 + 101356.0, rel=1e-14)
    assert res.m == pytest.approx(1001356.0 * 0.090 / (R_AIR * T0), rel=1e-14)   # ≈ 1.05 kg
    assert res.m_used == 0.0 and not res.compressor_on


@pytest.mark.parametrize("m_dot, h", [(0.05, 1e-3), (0.3, 0.01), (0.0, 0.5)])
def test_pressure_drop_is_exact_mass_balance(m_dot, h):
    par = ReservoirParams()
    res = Reservoir(par)
    p_start = res.p_supply
    res.step(m_dot, h)
    assert p_start - res.p_supply == pytest.approx(m_dot * h * R_AIR * T0 / par.V,
                                                   rel=1e-9, abs=1e-9)
    assert res.m_used == pytest.approx(m_dot * h, rel=1e-14)


def test_air_used_accumulates_over_many_steps():
    par = ReservoirParams()
    res = Reservoir(par)
    draws = np.abs(np.sin(np.arange(1000) * 0.01)) * 0.02
    for d in draws:
        res.step(d, 1e-3)
    assert res.m_used == pytest.approx(draws.sum() * 1e-3, rel=1e-12)
    assert res.p_supply == pytest.approx(par.p0 - res.m_used * R_AIR * T0 / par.V, rel=1e-12)


def test_compressor_hysteresis_matches_piecewise_closed_form():
    par = ReservoirParams(compressor=True, p0=720e3 + 101356.0, m_dot_compressor=0.01)
    res = Reservoir(par)
    draw = 0.004
    mass = lambda p: p * par.V / (R_AIR * T0)  # noqa: E731
    t_on = (mass(par.p0) - mass(par.p_cut_in)) / draw                        # falls to cut-in
    t_off = t_on + (mass(par.p_cut_out) - mass(par.p_cut_in)) / (0.01 - draw)  # rises to cut-out
    h, t, states = 0.1, 0.0, []
    for _ in range(int((t_off + 45.0) / h)):
        res.step(draw, h)
        t += h
        if t < t_on:
            expect = mass(par.p0) - draw * t
        elif t < t_off:
            expect = mass(par.p_cut_in) + (0.01 - draw) * (t - t_on)
        else:
            expect = mass(par.p_cut_out) - draw * (t - t_off)
        assert res.m == pytest.approx(expect, rel=1e-9), t
        states.append((res.p_supply, res.compressor_on))
    # hysteresis: at 800 kPa gauge the compressor is on while rising, off while falling
    mid = 800e3 + 101356.0
    rising = [on for (p, on), (p2, _) in zip(states, states[1:]) if p2 > p and abs(p - mid) < 5e3]
    falling = [on for (p, on), (p2, _) in zip(states, states[1:]) if p2 < p and abs(p - mid) < 5e3]
    assert rising and all(rising)
    assert falling and not any(falling)
    assert res.m_compressed == pytest.approx(0.01 * (t_off - t_on), rel=1e-9)


def test_compressor_off_when_disabled():
    res = Reservoir(ReservoirParams(p0=200e3))
    res.step(0.01, 1.0)
    assert not res.compressor_on and res.m_compressed == 0.0


def test_bad_parameters_are_one_line_errors():
    with pytest.raises(ValueError, match="p_cut_in") as info:
        ReservoirParams(p_cut_in=9e5, p_cut_out=8e5)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="m_dot_out"):
        Reservoir(ReservoirParams()).step(-1.0, 1e-3)


def test_a_draw_below_zero_by_rounding_is_none_and_beyond_it_an_error():
    """Issue 14: a flow negative by a unit's rounding counts as none; a real negative
    draw (air pushed into the supply) is a one-line error naming the inlet."""
    assert draw(0.02, "r.m_dot_1") == 0.02
    assert draw(-2.8e-8, "r.m_dot_1") == 0.0 == draw(-DRAW_ROUNDING, "r.m_dot_1")
    for bad in (-1e-3, float("nan")):
        with pytest.raises(DrawError, match=r"^r\.m_dot_2 = ") as info:
            draw(bad, "r.m_dot_2")
        assert "\n" not in str(info.value)


def _reservoir_fed_by(tmp_path, m_dot):
    """A system: a Table holding ``m_dot`` (kg/s) -> reservoir.m_dot_1, as an .ssd."""
    from cosim import System, ssp

    csv = tmp_path / "draw.csv"
    csv.write_text(f"time,m\n0.0,{m_dot!r}\n1.0,{m_dot!r}\n")
    fmus = ROOT / "build" / "fmus"
    s = System("draw")
    s.step = 1e-3
    s.add_component("table", fmus / "Table.fmu", parameters={"file": str(csv)})
    s.add_component("reservoir", fmus / "Reservoir.fmu", parameters={"m_dot_2": 0.0})
    s.connect("table.y[1]", "reservoir.m_dot_1")
    return ssp.write(s, tmp_path / "draw.ssd")


def test_a_real_negative_draw_is_fmi2error_naming_the_inlet(tmp_path):
    ssd = _reservoir_fed_by(tmp_path, -0.01)
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", str(ssd), "--stop", "0.01"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == 1, proc.stderr
    assert "component 'reservoir'" in errors[0] and "returned error" in errors[0]
    assert "reservoir.m_dot_1 = -0.01 kg/s" in errors[0]


def test_a_rounding_below_zero_runs_and_draws_nothing(tmp_path):
    ssd = _reservoir_fed_by(tmp_path, -2.8e-8)
    out = tmp_path / "draw.csv.out.csv"
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", str(ssd), "--stop", "0.01",
                           "--out", str(out), "--record", "reservoir.m_used"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    rows = out.read_text().splitlines()
    assert len(rows) == 12 and all(r.split(",")[1] == "0.0" for r in rows[1:])


def test_running_air_budget_of_a_constant_draw_is_the_closed_form():
    """A constant draw from the full 90 L reservoir: the pressure falls linearly, so it
    crosses p_min at (p0 − p_min) V / (R T0 ṁ); the mean, peak and needed draw are ṁ."""
    par, m_dot, h = ReservoirParams(), 0.02, 1e-3
    res = Reservoir(par)
    t_cross = (par.p0 - par.p_min) * par.V / (par.R * par.T0 * m_dot)     # 47.0 s
    for _ in range(int(60.0 / h)):
        res.step(m_dot, h)
    assert res.t_low == pytest.approx(t_cross, rel=1e-9)
    assert res.m_dot_mean == pytest.approx(m_dot, rel=1e-9)
    assert res.m_dot_needed == pytest.approx(m_dot, rel=1e-9)
    assert res.m_dot_peak == m_dot and res.m_dot_out == m_dot


def test_air_budget_of_a_record_is_the_closed_form():
    """metrics.air_budget on a record: 10 s at 30 g/s then 10 s at 10 g/s, with the
    supply crossing p_min at 12 s; free air at 1.013 bar, 20 °C (ρ = 1.2040 kg/m³)."""
    t = np.linspace(0.0, 20.0, 20001)
    m_used = np.where(t <= 10.0, 0.03 * t, 0.3 + 0.01 * (t - 10.0))
    p = 9e5 - 2e4 * t                          # below p_min = 6.6e5 from t = 12 s
    b = metrics.air_budget(t, m_used, p, 6.6e5)
    assert b["mean"] == pytest.approx(0.4 / 20.0, rel=1e-12)
    assert b["peak"] == pytest.approx(0.03, rel=1e-9)
    assert b["peak_window"] == pytest.approx(0.03, rel=1e-9)
    assert b["t_low"] == pytest.approx(12.0 + 1e-3, abs=1e-9)      # first sample below
    assert b["needed"] == pytest.approx(0.32 / 12.001, rel=1e-3)
    rho = 101300.0 / (287.0 * 293.15)
    assert b["mean_l_min"] == pytest.approx(0.02 / rho * 60e3, rel=1e-12)
    never = metrics.air_budget(t, m_used, p + 1e6, 6.6e5)
    assert never["t_low"] is None and never["needed"] == never["mean"]

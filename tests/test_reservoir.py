"""Reservoir: isothermal mass balance (closed form) and compressor hysteresis."""
import numpy as np
import pytest

from models.reservoir import Reservoir, ReservoirParams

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

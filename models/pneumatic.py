"""Pneumatic force actuator: regulator, orifice flow and chamber, eqs (12)–(19).

The electro-pneumatic regulator (EPR) opens an area ``AP`` (eq 12); air flows through it
isentropically (eqs 13–16, with the choked branch the paper leaves out, docs/physics.md §4)
from the supply into the chamber (``AP > 0``) or from the chamber to atmosphere
(``AP < 0``); the chamber pressure follows eq (18) with the paper's isentropic
temperature.

This module is the one copy of that model. :func:`chamber_law` writes eqs (13)–(19) out
once, as one function of the chamber state and the opening, with what the parameters
fix computed when it is made: the actuator (``actuator.Actuator``) integrates it with
the regulator's eq (12) around it (:func:`held_rates`), and the pressure control law
(``pressure_control``, eq 23) inverts the very same function. The readable
composition of the paper's equations, one function per equation, is the tests'
reference (``tests/pneumatic_reference.py``), checked against this one bit for bit.
"""
import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

from .units import P_ATM, require_finite


class ChamberVolumeError(ValueError):
    """The suspension deflection left the chamber with no volume (defl <= −h0)."""


@dataclass(frozen=True)
class PneumaticParams:
    """Actuator parameters (Table III, docs/physics.md §4).

    Attributes
    ----------
    T0 : float
        Supply air temperature, K.
    gamma : float
        Ratio of specific heats, –.
    R : float
        Gas constant of air, J/(kg·K).
    Cd : float
        Discharge coefficient of the regulator orifice, –.
    p_atm : float
        Atmospheric pressure, Pa (absolute).
    Ab : float
        Effective chamber (piston) area, m².
    h0 : float
        Chamber height at zero deflection, m (the paper's eq 19 has none, PHYSICS §4).
    k_reg : float
        Regulator constant ``k`` of eq (12), m²; also the largest opening either way.
    kpa_per_volt : float
        Regulator set-point gain, Pa per V (90 kPa/V).
    v_max : float
        Largest regulator command, V (the input is clamped to 0…v_max).
    p_bias : float
        Preload pressure, Pa gauge: ``F_act = (p − p_atm − p_bias) Ab``.
    """

    T0: float = 298.0
    gamma: float = 1.4
    R: float = 287.0
    Cd: float = 0.82
    p_atm: float = P_ATM
    Ab: float = 0.0129
    h0: float = 0.10
    k_reg: float = 0.00025
    kpa_per_volt: float = 90e3
    v_max: float = 10.0
    p_bias: float = 450e3

    def __post_init__(self):
        require_finite(self)
        for name in ("T0", "R", "Cd", "p_atm", "Ab", "h0", "k_reg", "kpa_per_volt", "v_max"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"PneumaticParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.gamma > 1.0:
            raise ValueError(f"PneumaticParams.gamma must be > 1, got {self.gamma!r}")
        if not self.p_bias >= 0.0:
            raise ValueError(f"PneumaticParams.p_bias must be >= 0, got {self.p_bias!r}")

    @property
    def p_init(self):
        """Chamber pressure at rest, ``p_atm + p_bias``: the initial state, and the
        reference of the isentropic temperature (T = T0 there), Pa (absolute)."""
        return self.p_atm + self.p_bias

    @cached_property
    def r_crit(self):
        """Critical pressure ratio ``(2/(γ+1))^(γ/(γ−1))`` (≈ 0.528 for γ = 1.4), –."""
        g = self.gamma
        return (2.0 / (g + 1.0)) ** (g / (g - 1.0))

    @cached_property
    def _choked_factor(self):
        # sqrt(γ) (2/(γ+1))^((γ+1)/(2(γ−1))): the choked flux without Pu/sqrt(R Tu)
        g = self.gamma
        return math.sqrt(g) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0)))

    @cached_property
    def _chamber_law(self):
        return _make_chamber_law(self)

    def __getstate__(self):
        # the fields only: the cached law is a closure (not picklable), made again
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def chamber_height(p, defl):
    """Chamber height ``h0 + zs − zu``: eq (19)'s ``Vb = Ab (h0 + defl)`` over ``Ab``, m.

    Raises ``ChamberVolumeError`` (a ``ValueError``) when ``defl <= −h0``: a chamber with
    no volume is outside the model, and a floor would hide that the air spring bottomed.

    Parameters
    ----------
    p : PneumaticParams
    defl : float
        Suspension deflection ``zs − zu``, m.
    """
    height = p.h0 + defl
    if not height > 0.0:
        raise ChamberVolumeError(
            f"PneumaticActuator: chamber volume not positive: defl = {defl:.6g} m <= -h0 = {-p.h0:.6g} m")
    return height


def chamber_law(p):
    """Eqs (13)–(19) at a given opening: ``rates(pb, AP, p_supply, height, height_rate)``.

    The one implementation of the chamber and its orifice, for the parameters ``p``
    (made once and cached on them). With ``r`` the downstream over the upstream pressure
    and ``rc = (2/(γ+1))^(γ/(γ−1))``:

    - temperature, the paper's isentropic law through the chamber's initial state
      ``(p_init, T0)``: ``Tb = T0 (pb/p_init)^((γ−1)/γ)`` (docs/physics.md §4);
    - orifice, eq (16) and its choked branch (upstream ``Pu, Tu``):
      unchoked (r > rc) ``ṁ = Cd A Pu sqrt(2γ/((γ−1) R Tu)) sqrt(r^(2/γ) − r^((γ+1)/γ))``,
      choked (r <= rc) ``ṁ = Cd A Pu sqrt(γ/(R Tu)) (2/(γ+1))^((γ+1)/(2(γ−1)))``;
      filling (``AP > 0``) from the supply at ``(p_supply, T0)``, venting (``AP < 0``)
      from the chamber at ``(pb, Tb)`` to ``p_atm``; no flow up a pressure difference;
    - chamber, eq (18) solved for Ṗb: ``Ṗb = (γ R Tb ṁ − γ Pb V̇b) / Vb`` with
      ``Vb = Ab height`` (eq 19 with the nominal height, docs/physics.md §4).

    ``AP`` is taken as given (the clamp to ±k is the regulator's, :func:`held_rates`),
    so the control law may ask what a unit opening would do (``pressure_control``).

    Parameters
    ----------
    p : PneumaticParams

    Returns
    -------
    callable
        ``rates(pb, AP, p_supply, height, height_rate) -> (Ṗb, ṁ, Tb)``: chamber
        pressure ``pb`` (Pa, absolute, > 0), signed opening ``AP`` (m²), supply
        pressure (Pa, absolute, > 0), chamber height ``h0 + defl`` (m) and its rate
        (m/s); Pa/s, kg/s into the chamber, K. Raises ``ChamberVolumeError`` where the
        height is not positive.
    """
    return p._chamber_law


def _make_chamber_law(p):
    g, R, T0, Cd, p_atm, Ab, p_init = p.gamma, p.R, p.T0, p.Cd, p.p_atm, p.Ab, p.p_init
    t_exp, r_crit, choked = (g - 1.0) / g, p.r_crit, p._choked_factor
    unchoked, e1, e2 = 2.0 * g / (g - 1.0), 2.0 / g, (g + 1.0) / g
    sqrt = math.sqrt
    sqrt_fill = sqrt(R * T0)

    def rates(pb, AP, p_supply, height, height_rate):
        if not height > 0.0:
            chamber_height(p, height - p.h0)  # raises the one-line error
        Tb = T0 * (pb / p_init) ** t_exp
        if AP > 0.0:        # fill from the supply at T0
            if pb >= p_supply:
                m = 0.0
            else:
                r = pb / p_supply
                scale = Cd * AP * p_supply / sqrt_fill
                m = (scale * choked if r <= r_crit
                     else scale * sqrt(unchoked * (r ** e1 - r ** e2)))
        elif AP < 0.0:      # vent the chamber at Tb to atmosphere
            if p_atm >= pb:
                m = -0.0
            else:
                r = p_atm / pb
                scale = Cd * -AP * pb / sqrt(R * Tb)
                m = -(scale * choked if r <= r_crit
                      else scale * sqrt(unchoked * (r ** e1 - r ** e2)))
        else:
            m = 0.0
        return (g * R * Tb * m - g * pb * (Ab * height_rate)) / (Ab * height), m, Tb
    return rates


def held_rates(p, v_reg, p_supply, height, height_rate):
    """Eqs (12)–(19) with the inputs of one communication step held: ``f(s, pb)``.

    The regulator's eq (12), ``AP = k (Pset + Patm − Pb)/(Pset + Patm)`` with
    ``Pset = 90 kPa/V · Vreg`` (gauge), the command clamped to 0…v_max and the opening
    to ``|AP| <= k`` (at low Vreg the formula gives exhaust openings many times k,
    docs/physics.md §4), around :func:`chamber_law`. The actuator integrates this many
    times per step (``actuator.Actuator``).

    Parameters
    ----------
    p : PneumaticParams
    v_reg : float
        Regulator command, V.
    p_supply : float
        Supply pressure, Pa (absolute, > 0).
    height, height_rate : float
        Chamber height ``h0 + defl`` at the start of the step (m) and its rate (m/s):
        at ``s`` s into the step the volume is ``Ab (height + height_rate·s)``.

    Returns
    -------
    callable
        ``f(s, pb)``: ``(Ṗb, ṁ, Tb)`` (Pa/s, kg/s into the chamber, K) at chamber
        pressure ``pb`` (Pa); None if ``pb <= 0``. Raises ``ChamberVolumeError`` where
        the height is not positive.
    """
    rates, k = p._chamber_law, p.k_reg
    p_set = p.kpa_per_volt * min(max(v_reg, 0.0), p.v_max) + p.p_atm

    def f(s, pb):
        if not pb > 0.0:
            return None
        area = k * (p_set - pb) / p_set
        return rates(pb, min(max(area, -k), k), p_supply, height + height_rate * s,
                     height_rate)
    return f

"""Pneumatic force actuator: regulator, orifice flow and chamber, eqs (12)–(19).

The electro-pneumatic regulator (EPR) opens an area ``AP`` (eq 12); air flows through it
isentropically (eqs 13–16, with the choked branch the paper leaves out, docs/physics.md §4)
from the supply into the chamber (``AP > 0``) or from the chamber to atmosphere
(``AP < 0``); the chamber pressure follows eq (18) with the paper's isentropic
temperature. The functions here are the one copy of that model: the actuator
(``actuator.Actuator``) integrates them and the pressure control law (eq 23) inverts them.
"""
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

    @cached_property
    def r_crit(self):
        """Critical pressure ratio ``(2/(γ+1))^(γ/(γ−1))`` (≈ 0.528 for γ = 1.4), –."""
        g = self.gamma
        return (2.0 / (g + 1.0)) ** (g / (g - 1.0))

    @cached_property
    def _held_constants(self):
        # what held_rates needs, computed as the functions below compute it (once: the
        # parameters are frozen)
        g = self.gamma
        return (g, self.R, self.T0, self.Cd, self.p_atm, self.Ab, self.k_reg, self.v_max,
                self.kpa_per_volt, (g - 1.0) / g, self.r_crit, self._choked_factor,
                2.0 * g / (g - 1.0), 2.0 / g, (g + 1.0) / g, math.sqrt(self.R * self.T0))

    @cached_property
    def _choked_factor(self):
        # sqrt(γ) (2/(γ+1))^((γ+1)/(2(γ−1))): the choked flux without Pu/sqrt(R Tu)
        g = self.gamma
        return math.sqrt(g) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0)))


def regulator_area(p, v_reg, pb):
    """Regulator opening, eq (12), clamped to ``|AP| <= k``.

    ``AP = k (Pset + Patm − Pb) / (Pset + Patm)`` with ``Pset = 90 kPa/V · Vreg``
    (gauge). The command is clamped to 0…v_max first; the area is clamped to ±k because
    at low Vreg the formula gives exhaust openings many times k (docs/physics.md §4).

    Parameters
    ----------
    p : PneumaticParams
    v_reg : float
        Regulator command, V.
    pb : float
        Chamber pressure, Pa (absolute).

    Returns
    -------
    float
        Signed opening, m²: > 0 feeds the chamber from the supply, < 0 vents it.
    """
    v = min(max(v_reg, 0.0), p.v_max)
    p_set = p.kpa_per_volt * v + p.p_atm
    area = p.k_reg * (p_set - pb) / p_set
    return min(max(area, -p.k_reg), p.k_reg)


def orifice_mass_flow(p, A, pu, Tu, pd):
    """Isentropic mass flow through an orifice, eq (16) and its choked branch, kg/s.

    With ``r = pd/pu`` and ``rc = (2/(γ+1))^(γ/(γ−1))``:
    unchoked (r > rc) ``ṁ = Cd A pu sqrt(2γ/((γ−1) R Tu)) sqrt(r^(2/γ) − r^((γ+1)/γ))``
    (eq 16); choked (r <= rc) ``ṁ = Cd A pu sqrt(γ/(R Tu)) (2/(γ+1))^((γ+1)/(2(γ−1)))``.
    The two agree at rc. No flow when ``pd >= pu``: the caller picks the direction.

    Parameters
    ----------
    p : PneumaticParams
    A : float
        Opening, m² (>= 0).
    pu, Tu : float
        Upstream pressure (Pa, absolute) and temperature (K).
    pd : float
        Downstream pressure, Pa (absolute).

    Returns
    -------
    float
        Mass flow from upstream to downstream, kg/s (>= 0).
    """
    if pd >= pu or A <= 0.0:
        return 0.0
    r = pd / pu
    scale = p.Cd * A * pu / math.sqrt(p.R * Tu)
    if r <= p.r_crit:
        return scale * p._choked_factor
    g = p.gamma
    return scale * math.sqrt(2.0 * g / (g - 1.0) * (r ** (2.0 / g) - r ** ((g + 1.0) / g)))


def chamber_temperature(p, pb, p0):
    """Chamber air temperature, the paper's isentropic law behind eq (18), K.

    ``Tb = T0 (pb/p0)^((γ−1)/γ)``, with ``p0`` the live supply pressure.

    Parameters
    ----------
    p : PneumaticParams
    pb, p0 : float
        Chamber and supply pressure, Pa (absolute, > 0).
    """
    return p.T0 * (pb / p0) ** ((p.gamma - 1.0) / p.gamma)


def chamber_volume(p, defl):
    """Chamber volume ``Vb = Ab (h0 + zs − zu)``, eq (19) with a nominal height, m³.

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
    return p.Ab * height


def pressure_rate(p, pb, Tb, m_dot, V, V_dot):
    """Chamber pressure rate, eq (18) solved for Ṗb, Pa/s.

    ``Ṗb = (γ R Tb ṁ − γ Pb V̇b) / Vb``.

    Parameters
    ----------
    p : PneumaticParams
    pb, Tb : float
        Chamber pressure (Pa) and temperature (K).
    m_dot : float
        Mass flow into the chamber, kg/s (signed).
    V, V_dot : float
        Chamber volume (m³) and its rate (m³/s).
    """
    g = p.gamma
    return (g * p.R * Tb * m_dot - g * pb * V_dot) / V


def chamber_mass_flow(p, AP, pb, p_supply, Tb=None):
    """Signed mass flow into the chamber through the regulator opening, kg/s.

    Filling (``AP > 0``): upstream the supply at ``(p_supply, T0)``, downstream the
    chamber. Venting (``AP < 0``): upstream the chamber at ``(pb, Tb)`` with Tb from
    ``chamber_temperature``, downstream atmosphere. No reverse flow through either port.

    Parameters
    ----------
    p : PneumaticParams
    AP : float
        Signed opening, m² (eq 12).
    pb, p_supply : float
        Chamber and supply pressure, Pa (absolute).
    Tb : float, optional
        ``chamber_temperature(p, pb, p_supply)`` if the caller has it already, K.
    """
    if AP > 0.0:
        return orifice_mass_flow(p, AP, p_supply, p.T0, pb)
    if AP < 0.0:
        if Tb is None:
            Tb = chamber_temperature(p, pb, p_supply)
        return -orifice_mass_flow(p, -AP, pb, Tb, p.p_atm)
    return 0.0


def held_rates(p, v_reg, p_supply, height, height_rate):
    """Eq (18) with the inputs of one communication step held: ``f(s, pb) -> (Ṗb, ṁ)``.

    The actuator integrates this many times per step (``actuator.Actuator``), so the
    composition ``pressure_rate(chamber_mass_flow(regulator_area(...)), ...)`` of the
    functions above is written out here once, with what does not change over the step
    (the clamped command and set point, the exponents, the fill branch's
    ``sqrt(R T0)``) computed when the function is made. Every expression keeps the
    order of operations of those functions, so the results are equal to theirs bit for
    bit (``tests/test_pneumatic.py``); they remain the reference.

    Parameters
    ----------
    p : PneumaticParams
    v_reg : float
        Regulator command, V (clamped to 0…v_max as in :func:`regulator_area`).
    p_supply : float
        Supply pressure, Pa (absolute, > 0).
    height, height_rate : float
        Chamber height ``h0 + defl`` at the start of the step (m) and its rate (m/s):
        at ``s`` s into the step the volume is ``Ab (height + height_rate·s)``.

    Returns
    -------
    callable
        ``f(s, pb)``: ``(Ṗb, ṁ)`` (Pa/s, kg/s into the chamber) at chamber pressure
        ``pb`` (Pa); None if ``pb <= 0``. Raises ``ChamberVolumeError`` where the
        height is not positive.
    """
    (g, R, T0, Cd, p_atm, Ab, k, v_max, kpv, t_exp, r_crit, choked, unchoked, e1, e2,
     sqrt_fill) = p._held_constants
    v = min(max(v_reg, 0.0), v_max)
    p_set = kpv * v + p_atm
    sqrt = math.sqrt
    V_dot = Ab * height_rate

    def f(s, pb):
        if not pb > 0.0:
            return None
        h_now = height + height_rate * s
        if not h_now > 0.0:
            chamber_volume(p, h_now - p.h0)  # raises the one-line error
        Tb = T0 * (pb / p_supply) ** t_exp
        area = k * (p_set - pb) / p_set
        AP = min(max(area, -k), k)
        if AP > 0.0:        # fill from the supply at T0 (orifice_mass_flow)
            if pb >= p_supply:
                m = 0.0
            else:
                r = pb / p_supply
                scale = Cd * AP * p_supply / sqrt_fill
                m = (scale * choked if r <= r_crit
                     else scale * sqrt(unchoked * (r ** e1 - r ** e2)))
        elif AP < 0.0:      # vent the chamber at Tb to atmosphere
            if p_atm >= pb:
                m = -0.0    # -orifice_mass_flow(...) of no flow
            else:
                r = p_atm / pb
                scale = Cd * -AP * pb / sqrt(R * Tb)
                m = -(scale * choked if r <= r_crit
                      else scale * sqrt(unchoked * (r ** e1 - r ** e2)))
        else:
            m = 0.0
        return (g * R * Tb * m - g * pb * V_dot) / (Ab * h_now), m
    return f

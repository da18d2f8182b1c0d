"""The pneumatic actuator's equations (12)–(19) written out one function per equation.

This is the readable composition of the paper's model (docs/physics.md §4), kept as the
reference that ``models.pneumatic.chamber_law`` and ``held_rates``, the one
implementation the actuator integrates and the pressure controller inverts, are checked
against bit for bit (tests/test_properties_models.py), and that the tests' solve_ivp
references integrate. Nothing in models/ or fmus/ imports it.
"""
import math

from models.pneumatic import ChamberVolumeError


def critical_ratio(p):
    """``rc = (2/(γ+1))^(γ/(γ−1))``, ≈ 0.528 for γ = 1.4."""
    g = p.gamma
    return (2.0 / (g + 1.0)) ** (g / (g - 1.0))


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
    g = p.gamma
    if r <= critical_ratio(p):
        return scale * (math.sqrt(g) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0))))
    return scale * math.sqrt(2.0 * g / (g - 1.0) * (r ** (2.0 / g) - r ** ((g + 1.0) / g)))


def chamber_temperature(p, pb):
    """Chamber air temperature, the paper's isentropic law behind eq (18), K.

    ``Tb = T0 (pb/Pb,init)^((γ−1)/γ)`` through the chamber's initial state
    ``(Pb,init, T0)``, ``Pb,init = Patm + Pbias`` (docs/physics.md §4).

    Parameters
    ----------
    p : PneumaticParams
    pb : float
        Chamber pressure, Pa (absolute, > 0).
    """
    return p.T0 * (pb / (p.p_atm + p.p_bias)) ** ((p.gamma - 1.0) / p.gamma)


def chamber_volume(p, defl):
    """Chamber volume ``Vb = Ab (h0 + zs − zu)``, eq (19) with a nominal height, m³.

    Raises ``ChamberVolumeError`` when ``defl <= −h0`` (no chamber left).
    """
    if not p.h0 + defl > 0.0:
        raise ChamberVolumeError(f"no chamber volume at defl = {defl!r} m")
    return p.Ab * (p.h0 + defl)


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
        ``chamber_temperature(p, pb)`` if the caller has it already, K.
    """
    if AP > 0.0:
        return orifice_mass_flow(p, AP, p_supply, p.T0, pb)
    if AP < 0.0:
        if Tb is None:
            Tb = chamber_temperature(p, pb)
        return -orifice_mass_flow(p, -AP, pb, Tb, p.p_atm)
    return 0.0


def held_rates(p, v_reg, p_supply, height, height_rate):
    """The composition ``f(s, pb) -> (Ṗb, ṁ, Tb)`` of the functions above: eqs (12)–(19)
    with the inputs of a step held, as ``models.pneumatic.held_rates`` computes them."""
    def f(s, pb):
        if not pb > 0.0:
            return None
        Tb = chamber_temperature(p, pb)
        m = chamber_mass_flow(p, regulator_area(p, v_reg, pb), pb, p_supply, Tb)
        h_now = height + height_rate * s
        if not h_now > 0.0:
            chamber_volume(p, h_now - p.h0)     # raises
        return pressure_rate(p, pb, Tb, m, p.Ab * h_now, p.Ab * height_rate), m, Tb
    return f

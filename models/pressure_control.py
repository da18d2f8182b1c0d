"""Chamber pressure control law, eqs (20)–(23), and the inverse of the regulator (12).

The error ``e = Pbdes − Pb`` is made to decay as ``ė = −C e`` (eq 21), so the chamber
must see ``Ṗb = Ṗbdes + C (Pbdes − Pb)`` (eq 22). The law solves the actuator's own
chamber equation (18) for the mass flow, the orifice law for the opening that passes it
(eq 23, generalised to filling or venting, choked or not) and eq (12) for the voltage
(docs/physics.md §5). The law inverts the very function the actuator integrates
(``pneumatic.chamber_law``): one copy of the physics, so plant and controller cannot
drift apart.
"""
from dataclasses import dataclass

from .pneumatic import chamber_height, chamber_law
from .units import require_finite


@dataclass(frozen=True)
class PressureControlParams:
    """Control-law parameters.

    Attributes
    ----------
    C : float
        Error decay rate of eq (21), 1/s (Table III: 400).
    tau_d : float
        Time constant of the filtered difference that estimates Ṗbdes, s.
    """

    C: float = 400.0
    tau_d: float = 0.002

    def __post_init__(self):
        require_finite(self)
        if not self.C > 0.0:
            raise ValueError(f"PressureControlParams.C must be > 0, got {self.C!r}")
        if not self.tau_d >= 0.0:
            raise ValueError(f"PressureControlParams.tau_d must be >= 0, got {self.tau_d!r}")


def required_area(p, p_dot, pb, p_supply, height, height_rate):
    """Signed regulator opening that gives the chamber the pressure rate ``p_dot``, m².

    Eq (23), generalised to filling or venting, choked or not: eq (18) is affine in the
    mass flow and the orifice flow is proportional to the opening, so in either
    direction ``Ṗb(AP) = Ṗb(0) + |AP| (Ṗb(±1 m²) − Ṗb(0))``, all three from
    ``pneumatic.chamber_law``, the function the actuator integrates. Clamped to ±k; a
    rate that no opening can give (supply not above the chamber, or chamber not above
    atmosphere) asks for the full opening.

    Parameters
    ----------
    p : PneumaticParams
    p_dot : float
        Chamber pressure rate wanted, Pa/s.
    pb, p_supply : float
        Chamber and supply pressure, Pa (absolute).
    height, height_rate : float
        Chamber height ``h0 + defl`` (m) and its rate (m/s).
    """
    rates, k = chamber_law(p), p.k_reg
    free = rates(pb, 0.0, p_supply, height, height_rate)[0]
    want = p_dot - free
    if want > 0.0:
        full, m, _ = rates(pb, 1.0, p_supply, height, height_rate)
        return k if m <= 0.0 else min(want / (full - free), k)
    if want < 0.0:
        full, m, _ = rates(pb, -1.0, p_supply, height, height_rate)
        return -k if m >= 0.0 else max(-want / (full - free), -k)
    return 0.0


def regulator_voltage(p, AP, pb):
    """Regulator command that opens ``AP``: eq (12) inverted, clamped to 0…v_max, V.

    ``Vreg = [k (Patm − Pb) − AP Patm] / [90 kPa/V · (AP − k)]`` (docs/physics.md §5).
    ``AP → k`` needs an infinite set-point, so ``AP >= k`` gives v_max.

    Parameters
    ----------
    p : PneumaticParams
    AP : float
        Signed opening wanted, m².
    pb : float
        Chamber pressure, Pa (absolute).
    """
    k = p.k_reg
    if AP >= k:
        return p.v_max
    v = (k * (p.p_atm - pb) - AP * p.p_atm) / (p.kpa_per_volt * (AP - k))
    return min(max(v, 0.0), p.v_max)


class PressureController:
    """Eq (22)–(23) law: force demand to regulator voltage, for one actuator.

    ``output`` is algebraic in its inputs; the only state is the filter that estimates
    Ṗbdes, a backward-Euler discretisation of ``s / (tau_d s + 1)`` applied to the
    (clipped) desired pressure, which ``advance`` moves on. The law has no integrator,
    so it cannot wind up: at saturation the opening is clamped to ±k and the voltage to
    0…v_max, and the desired pressure is clipped to ``[p_atm, p_supply]`` before it is
    differentiated.

    Parameters
    ----------
    control : PressureControlParams
    pneumatic : PneumaticParams
        The actuator's parameters (the law uses the actuator's model).
    """

    def __init__(self, control, pneumatic):
        self.control = control
        self.pneumatic = pneumatic
        self.p_des = None       # latest desired pressure, Pa
        self.clipped = False    # the latest demand was at or beyond [p_atm, p_supply]
        self.p_des_rate = 0.0   # latest estimate of Ṗbdes, Pa/s
        self._p_prev = None     # desired pressure at the last advance, Pa
        self._rate_prev = 0.0   # Ṗbdes estimate at the last advance, Pa/s
        self._h = 0.0           # step of the last advance, s

    def desired_pressure(self, F_des, p_supply):
        """``Pbdes = Patm + Pbias + F_des / Ab`` clipped to ``[Patm, p_supply]``, Pa."""
        par = self.pneumatic
        p_des = par.p_atm + par.p_bias + F_des / par.Ab
        return min(max(p_des, par.p_atm), max(p_supply, par.p_atm))

    def _desired(self, F_des, p_supply):
        """:meth:`desired_pressure`, noting in ``clipped`` whether it is at a limit."""
        p_des = self.desired_pressure(F_des, p_supply)
        self.clipped = not self.pneumatic.p_atm < p_des < p_supply
        return p_des

    def output(self, F_des, p, defl, defl_rate, p_supply):
        """Regulator command for the demand, eqs (22), (23) and (12) inverted.

        Parameters
        ----------
        F_des : float
            Desired actuator force about the preload, N (pushes the masses apart).
        p : float
            Measured chamber pressure, Pa (absolute).
        defl, defl_rate : float
            Suspension deflection ``zs − zu`` (m) and its rate (m/s).
        p_supply : float
            Supply pressure, Pa (absolute).

        Returns
        -------
        v_reg : float
            Regulator command, V (0…v_max).
        p_des : float
            Desired chamber pressure, Pa (absolute).
        """
        par, C = self.pneumatic, self.control.C
        p_des = self._desired(F_des, p_supply)
        self.p_des, self.p_des_rate = p_des, self._rate(p_des)
        p_dot = self.p_des_rate + C * (p_des - p)                              # eq (22)
        AP = required_area(par, p_dot, p, p_supply, chamber_height(par, defl),
                           defl_rate)                                          # eq (23)
        return regulator_voltage(par, AP, p), p_des

    def _rate(self, p_des):
        """Filtered difference ``(tau Ṗ_prev + Δp_des) / (tau + h)``, Pa/s (0 at start)."""
        if self._p_prev is None or self._h <= 0.0:
            return 0.0
        tau = self.control.tau_d
        return (tau * self._rate_prev + p_des - self._p_prev) / (tau + self._h)

    def advance(self, h):
        """Move the Ṗbdes filter on by a step h (s) from the latest demand."""
        if self.p_des is None:
            return
        self._rate_prev = self.p_des_rate
        self._p_prev = self.p_des
        self._h = h
        # until the next output the same demand holds: its rate decays in the filter
        self.p_des_rate = self._rate(self.p_des)

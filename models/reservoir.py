"""Air reservoir feeding the actuators: 90 L, isothermal at T0 (docs/physics.md §4).

The paper's rig has a compressor and a 90 L storage reservoir at up to 900 kPa gauge;
its pressure falls as the regulators draw air. The reservoir is large and slow next to
the chamber, so it is taken isothermal: ``p = m R T0 / V``. An optional compressor with
cut-in/cut-out hysteresis refills it at a constant mass rate.
"""
from dataclasses import dataclass

from .units import P_ATM, require_finite

#: A draw below zero by at most this much is a unit's rounding and counts as none, kg/s
#: (1 mg/s, 0.05 L/min of free air; the default compressor delivers 8 g/s). Anything
#: further below zero would push air back into the supply: an error of the system.
DRAW_ROUNDING = 1e-6


class DrawError(ValueError):
    """A draw below zero beyond rounding: the connected unit pushes air into the supply."""


def draw(value, name):
    """The mass flow ``value`` drawn through inlet ``name``, checked, kg/s (>= 0).

    A value below zero by no more than :data:`DRAW_ROUNDING` is zero; further below, a
    :class:`DrawError` naming the inlet (one line).
    """
    if value >= 0.0:
        return value
    if value >= -DRAW_ROUNDING:
        return 0.0
    raise DrawError(f"{name} = {value!r} kg/s: not a draw >= 0 (below zero it would push "
                    f"air back into the supply)")


@dataclass(frozen=True)
class ReservoirParams:
    """Reservoir parameters.

    Attributes
    ----------
    V : float
        Volume, m³ (90 L).
    p0 : float
        Initial pressure, Pa absolute (900 kPa gauge).
    T0 : float
        Air temperature, K (isothermal).
    R : float
        Gas constant of air, J/(kg·K).
    compressor : bool
        Whether a compressor refills the reservoir.
    p_cut_in, p_cut_out : float
        Compressor switches on at or below ``p_cut_in`` and off at or above
        ``p_cut_out``, Pa absolute (700 and 900 kPa gauge by default).
    m_dot_compressor : float
        Compressor delivery, kg/s (0.008 kg/s ≈ 400 L/min of free air, a truck
        compressor; the paper gives none).
    p_min : float
        Lowest useful supply pressure, Pa absolute: the chambers' bias pressure
        ``p_atm + p_bias`` (450 kPa gauge), below which an actuator cannot even hold
        its preload. The air budget reports when the supply falls below it.
    """

    V: float = 0.090
    p0: float = 900e3 + P_ATM
    T0: float = 298.0
    R: float = 287.0
    compressor: bool = False
    p_cut_in: float = 700e3 + P_ATM
    p_cut_out: float = 900e3 + P_ATM
    m_dot_compressor: float = 0.008
    p_min: float = 450e3 + P_ATM

    def __post_init__(self):
        require_finite(self)
        for name in ("V", "p0", "T0", "R"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ReservoirParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.p_cut_in < self.p_cut_out:
            raise ValueError(f"ReservoirParams: p_cut_in ({self.p_cut_in!r} Pa) must be below "
                             f"p_cut_out ({self.p_cut_out!r} Pa)")
        if not self.p_min >= 0.0:
            raise ValueError(f"ReservoirParams.p_min must be >= 0, got {self.p_min!r}")
        if not self.m_dot_compressor >= 0.0:
            raise ValueError("ReservoirParams.m_dot_compressor must be >= 0, "
                             f"got {self.m_dot_compressor!r}")


class Reservoir:
    """Isothermal reservoir: ``dm/dt = −ṁ_out + ṁ_compressor``, ``p = m R T0 / V``.

    Within a step the draw is held, so the mass is piecewise linear in time and the
    step is exact, including a compressor switch in the middle of it (found by solving
    for the time the pressure reaches the cut-in or cut-out level).

    Parameters
    ----------
    params : ReservoirParams

    Attributes
    ----------
    m : float
        Air mass in the reservoir, kg.
    m_used : float
        Air drawn by the actuators since the start, kg.
    m_compressed : float
        Air delivered by the compressor since the start, kg.
    compressor_on : bool
        Compressor state (hysteresis memory).
    t : float
        Time since the start, s.
    m_dot_out, m_dot_peak : float
        Draw of the last step and the largest draw of a step so far, kg/s.
    t_low : float or None
        Time the supply first fell below ``p_min``, s (None: not yet).
    """

    def __init__(self, params):
        self.params = params
        self.m = params.p0 * params.V / (params.R * params.T0)
        self.m_used = 0.0
        self.m_compressed = 0.0
        self.compressor_on = bool(params.compressor and params.p0 <= params.p_cut_in)
        self.t = 0.0
        self.m_dot_out = self.m_dot_peak = 0.0
        self.t_low = 0.0 if params.p0 < params.p_min else None
        self._m_used_low = 0.0      # m_used at t_low, kg

    @property
    def m_dot_mean(self):
        """Mean draw since the start, kg/s (0 before the first step)."""
        return self.m_used / self.t if self.t > 0.0 else 0.0

    @property
    def m_dot_needed(self):
        """Mean draw while the supply was above ``p_min``, kg/s: the delivery a
        compressor needs to sustain the run (after ``t_low`` the actuators are starved)."""
        if self.t_low is None:
            return self.m_dot_mean
        return self._m_used_low / self.t_low if self.t_low > 0.0 else 0.0

    @property
    def p_supply(self):
        """Reservoir pressure, Pa absolute (ideal gas at T0)."""
        par = self.params
        return self.m * par.R * par.T0 / par.V

    def _mass_at(self, p):
        par = self.params
        return p * par.V / (par.R * par.T0)

    def step(self, m_dot_out, h):
        """Advance by h with the total draw held.

        Parameters
        ----------
        m_dot_out : float
            Total mass flow drawn by the actuators, kg/s (>= 0).
        h : float
            Step, s (> 0).
        """
        if not m_dot_out >= 0.0:
            raise ValueError(f"Reservoir: m_dot_out must be >= 0 kg/s, got {m_dot_out!r}")
        par = self.params
        p_start, used_start = self.p_supply, self.m_used
        left = h
        for _ in range(4):          # at most one switch each way can happen in a step
            if left <= 0.0:
                break
            rate = -m_dot_out + (par.m_dot_compressor if self.compressor_on else 0.0)
            left -= self._advance_to_switch(rate, m_dot_out, left)
        self.m = max(self.m, 0.0)   # an empty reservoir: the actuators' law stops the flow
        if self.t_low is None and self.p_supply < par.p_min:
            # where in the step the pressure crossed p_min (linear in time with the
            # draw held; a compressor switch in the same step makes it approximate)
            x = (p_start - par.p_min) / (p_start - self.p_supply)
            self.t_low = self.t + x * h
            self._m_used_low = used_start + x * (self.m_used - used_start)
        self.t += h
        self.m_dot_out = m_dot_out
        self.m_dot_peak = max(self.m_dot_peak, m_dot_out)

    def _advance_to_switch(self, rate, m_dot_out, left):
        """Advance at a constant mass rate until a compressor switch or ``left``; return dt."""
        par = self.params
        dt = left
        if par.compressor:
            if self.compressor_on and rate > 0.0:
                dt = min(left, max(self._mass_at(par.p_cut_out) - self.m, 0.0) / rate)
            elif not self.compressor_on and rate < 0.0:
                dt = min(left, max(self.m - self._mass_at(par.p_cut_in), 0.0) / -rate)
        self.m += rate * dt
        self.m_used += m_dot_out * dt
        if self.compressor_on:
            self.m_compressed += par.m_dot_compressor * dt
        if par.compressor and dt < left:
            self.compressor_on = not self.compressor_on
        elif par.compressor and not self.compressor_on and self.p_supply <= par.p_cut_in:
            self.compressor_on = True    # already at cut-in without draw (start-up)
        return dt

"""PneumaticActuator unit: one chamber with its regulator, eqs (12)-(19).

``models.actuator.Actuator`` sub-steps adaptively inside each communication step, so a
step of 10 ms is as accurate as ten of 1 ms. Every output is a state (no feedthrough).
"""
from models.actuator import Actuator
from models.pneumatic import PneumaticParams
from models.reservoir import ReservoirParams
from fmus.base import UnitSlave, input_, output, parameters_of, params_from

PNEUMATIC_META = {
    "T0": ("K", "Supply air temperature", {"min": 0.0}),
    "gamma": ("1", "Ratio of specific heats of air", {"min": 1.0}),
    "R": ("J/(kg.K)", "Gas constant of air", {"min": 0.0}),
    "Cd": ("1", "Discharge coefficient of the regulator orifice", {"min": 0.0, "max": 1.0}),
    "p_atm": ("Pa", "Atmospheric pressure, absolute", {"min": 0.0}),
    "Ab": ("m2", "Effective chamber (piston) area", {"min": 0.0}),
    "h0": ("m", "Chamber height at zero deflection", {"min": 0.0}),
    "k_reg": ("m2", "Regulator constant k of eq (12), largest opening", {"min": 0.0}),
    "kpa_per_volt": ("Pa/V", "Regulator set-point gain (90 kPa/V)", {"min": 0.0}),
    "v_max": ("V", "Largest regulator command", {"min": 0.0}),
    "p_bias": ("Pa", "Preload pressure, gauge: F_act = (p - p_atm - p_bias) Ab",
               {"min": 0.0}),
}
#: Supply pressure assumed while nobody sets it: the reservoir's initial pressure.
P_SUPPLY_START = ReservoirParams().p0


class PneumaticActuator(UnitSlave):
    """FMU ``PneumaticActuator``: chamber pressure and force from the regulator command."""

    DESCRIPTION = ("Pneumatic actuator: pressure regulator (eq 12), choked/unchoked orifice "
                   "flow (eq 16) and isentropic chamber (eqs 17-19) of Bhandari & "
                   "Subramanian 2010; adaptive sub-steps inside each communication step")
    VARIABLES = parameters_of(PneumaticParams, PNEUMATIC_META) + (
        input_("v_reg", "V", "Regulator command (clamped to 0 .. v_max)"),
        input_("defl", "m", "Suspension deflection z_s - z_u"),
        input_("defl_rate", "m/s", "Suspension deflection rate"),
        input_("p_supply", "Pa", "Supply pressure, absolute", start=P_SUPPLY_START,
               min=0.0),
        output("p", "Pa", "Chamber pressure, absolute", min=0.0),
        output("T", "K", "Chamber temperature, isentropic through the rest state (p_atm + p_bias, T0)",
               min=0.0),
        output("F_act", "N", "Force about the preload (p - p_atm - p_bias) Ab, pushing "
               "the masses apart"),
        output("F_total", "N", "Total chamber force (p - p_atm) Ab"),
        output("m_dot", "kg/s", "Mean mass flow drawn from the supply over the last step",
               start=0.0, min=0.0),
        output("m_vented", "kg/s", "Mean mass flow vented to atmosphere over the last step",
               start=0.0, min=0.0),
        output("p_gauge", "Pa", "Chamber pressure above atmosphere, p - p_atm"),
        output("p_over_supply", "Pa", "Chamber pressure above the supply of the last step, "
               "p - p_supply (<= 0 where the model holds)"),
    )
    MAX_STEP = (0.01, "adaptive sub-steps stated and tested to 1e-7 p + 0.1 Pa up to 10 ms "
                "(models/actuator.py); over a step v_reg and p_supply are held and the "
                "deflection moves linearly")
    CHECKS = {
        "T": (200.0, 400.0, "the isentropic (adiabatic) chamber law far from its rest "
              "state: a real chamber exchanges heat with its walls"),
        "p_gauge": (-1000.0, None, "chamber more than 1 kPa below atmosphere: a "
                    "single-acting chamber cannot pull"),
        "p_over_supply": (None, 1000.0, "chamber more than 1 kPa above the supply: the "
                          "model lets no air flow back into the supply"),
    }

    def build(self):
        self.model = Actuator(params_from(self, PneumaticParams))

    def compute_outputs(self):
        m = self.model
        self.p, self.T = float(m.p), float(m.T)
        self.F_act, self.F_total = float(m.F_act), float(m.F_total)
        self.m_dot, self.m_vented = float(m.m_dot), float(m.m_vented)
        self.p_gauge = self.p - m.params.p_atm
        # against the supply of the step just taken (the input's start before one)
        self.p_over_supply = self.p - (self.p_supply if m.p_supply is None else m.p_supply)

    def advance(self, t, h):
        self.model.step(self.v_reg, self.defl, self.defl_rate, self.p_supply, h)

"""PressureController unit: force demand to regulator voltage, eqs (20)-(23).

Algebraic in its inputs (v_reg and p_des feed through); its one state, the filter that
estimates the rate of the desired pressure, moves on in ``do_step``.
"""
from models.pneumatic import PneumaticParams
from models.pressure_control import PressureControlParams, PressureController as Law
from fmus.base import UnitSlave, input_, output, parameters_of, params_from
from fmus.pneumatic_actuator import P_SUPPLY_START, PNEUMATIC_META

_META = {
    "C": ("s-1", "Error decay rate of eq (21) (Table III)", {"min": 0.0}),
    "tau_d": ("s", "Time constant of the filtered difference estimating dp_des/dt",
              {"min": 0.0}),
}
_P_START = PneumaticParams().p_atm + PneumaticParams().p_bias
_IN = ("F_des", "p", "defl", "defl_rate", "p_supply")


class PressureController(UnitSlave):
    """FMU ``PressureController``: v_reg, p_des from F_des and the measured chamber."""

    #: advance() moves the dp_des/dt filter on from the p_des that compute_outputs() sets
    OUTPUTS_BEFORE_STEP = True
    DESCRIPTION = ("Pressure control law of Bhandari & Subramanian 2010, eqs 20-23: "
                   "desired chamber pressure from the force demand, regulator voltage "
                   "from the inverted chamber model; uses the actuator's parameters")
    VARIABLES = (parameters_of(PressureControlParams, _META)
                 + parameters_of(PneumaticParams, PNEUMATIC_META) + (
        input_("F_des", "N", "Demanded actuator force about the preload"),
        input_("p", "Pa", "Measured chamber pressure, absolute", start=_P_START, min=0.0),
        input_("defl", "m", "Suspension deflection z_s - z_u"),
        input_("defl_rate", "m/s", "Suspension deflection rate"),
        input_("p_supply", "Pa", "Supply pressure, absolute", start=P_SUPPLY_START,
               min=0.0),
        output("v_reg", "V", "Regulator command", depends=_IN, min=0.0),
        output("p_des", "Pa", "Desired chamber pressure, absolute",
               depends=("F_des", "p_supply"), min=0.0),
        output("saturated", None, "The demand lies beyond what the chamber can give "
               "(p_des clipped to [p_atm, p_supply])", type="Boolean",
               depends=("F_des", "p_supply")),
    ))
    MAX_STEP = (2.7e-3, "the sampled law (22) with the regulator's own feedback: no "
                "overshoot up to 2.7 ms, divergence above about 6 ms (docs/physics.md "
                "section 5)")
    CHECKS = {"saturated": (None, 0.0, "the demand is beyond the chamber's range: the "
                            "force is clipped")}

    def build(self):
        self.model = Law(params_from(self, PressureControlParams),
                         params_from(self, PneumaticParams))

    def compute_outputs(self):
        v, p_des = self.model.output(self.F_des, self.p, self.defl, self.defl_rate,
                                     self.p_supply)
        self.v_reg, self.p_des = float(v), float(p_des)
        self.saturated = self.model.clipped

    def advance(self, t, h):
        self.model.advance(h)

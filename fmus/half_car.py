"""HalfCarRoll unit: roll of body and axle, eqs (5)-(6), driven by a_y, F_r, F_l.

``models.half_car.unit_state_space`` stepped exactly with the inputs held (ZOH). Its
``D`` is zero, so no output feeds through an input.
"""
from models.half_car import HalfCarParams, UNIT_OUTPUTS, unit_state_space
from models.linear import LinearUnit
from fmus.base import (LinearSlave, feedthrough, input_, output, parameters_of,
                       params_from)

HALF_CAR_META = {
    "Ms": ("kg", "Sprung mass", {"min": 0.0}),
    "Mu": ("kg", "Unsprung (axle) mass", {"min": 0.0}),
    "Is": ("kg.m2", "Body roll inertia about its centre of gravity", {"min": 0.0}),
    "Iu": ("kg.m2", "Axle roll inertia about its centre of gravity", {"min": 0.0}),
    "ksl": ("N/m", "Left suspension stiffness", {"min": 0.0}),
    "ksr": ("N/m", "Right suspension stiffness", {"min": 0.0}),
    "ktl": ("N/m", "Left tyre stiffness", {"min": 0.0}),
    "ktr": ("N/m", "Right tyre stiffness", {"min": 0.0}),
    "bsl": ("N.s/m", "Left suspension damping", {"min": 0.0}),
    "bsr": ("N.s/m", "Right suspension damping", {"min": 0.0}),
    "s": ("m", "Spring (and actuator) base", {"min": 0.0}),
    "t": ("m", "Track width (tyre base)", {"min": 0.0}),
    "h1": ("m", "Axle centre of gravity above the roll axis", {"min": 0.0}),
    "h2": ("m", "Body centre of gravity above the roll axis", {"min": 0.0}),
    "g": ("m/s2", "Gravity", {"min": 0.0}),
}
_INPUTS = ("a_y", "F_r", "F_l")
_DEPENDS = feedthrough(unit_state_space(HalfCarParams())[3], _INPUTS, UNIT_OUTPUTS)
_OUT = {
    "alpha_s": ("rad", "Body roll angle, positive lifting the right side"),
    "omega_s": ("rad/s", "Body roll rate"),
    "alpha_u": ("rad", "Axle roll angle, positive lifting the right side"),
    "omega_u": ("rad/s", "Axle roll rate"),
    "defl_r": ("m", "Right suspension deflection (s/2)(alpha_s - alpha_u)"),
    "defl_l": ("m", "Left suspension deflection -(s/2)(alpha_s - alpha_u)"),
    "defl_rate_r": ("m/s", "Right suspension deflection rate"),
    "defl_rate_l": ("m/s", "Left suspension deflection rate"),
}


def _output(name):
    unit, text = _OUT[name]
    deps = _DEPENDS[name]
    return output(name, unit, text, depends=deps, start=None if deps else 0.0)


class HalfCarRoll(LinearSlave):
    """FMU ``HalfCarRoll``: eqs (5)-(6), roll of body and axle."""

    DESCRIPTION = ("Half car in roll: body and axle roll driven by lateral acceleration "
                   "and the right/left suspension forces (Bhandari & Subramanian 2010, "
                   "eqs 5-6); exact zero-order-hold steps")
    VARIABLES = parameters_of(HalfCarParams, HALF_CAR_META) + (
        input_("a_y", "m/s2", "Lateral acceleration, positive toward the right"),
        input_("F_r", "N", "Right suspension force, positive pushing the masses apart"),
        input_("F_l", "N", "Left suspension force, positive pushing the masses apart"),
    ) + tuple(_output(n) for n in UNIT_OUTPUTS)
    INPUTS, OUTPUTS = _INPUTS, UNIT_OUTPUTS

    def make_unit(self):
        return LinearUnit(*unit_state_space(params_from(self, HalfCarParams)))

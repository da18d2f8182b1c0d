"""QuarterCar unit: the two masses and the suspension, driven by F_tyre and F_act.

``models.quarter_car.split_state_space`` stepped exactly with the inputs held (ZOH).
The accelerations feed through both forces; every other output is a state.
"""
from models.linear import LinearUnit
from models.quarter_car import (QuarterCarParams, SPLIT_OUTPUTS, split_state_space)
from fmus.base import (LinearSlave, feedthrough, input_, output, parameters_of,
                       params_from)

VEHICLE_META = {
    "Ms": ("kg", "Sprung mass (one side of the axle)", {"min": 0.0}),
    "Mu": ("kg", "Unsprung mass (one wheel)", {"min": 0.0}),
    "ks": ("N/m", "Suspension stiffness", {"min": 0.0}),
    "kt": ("N/m", "Tyre stiffness", {"min": 0.0}),
    "bs": ("N.s/m", "Suspension damping", {"min": 0.0}),
}
_INPUTS = ("F_tyre", "F_act")
_DEPENDS = feedthrough(split_state_space(QuarterCarParams())[3], _INPUTS, SPLIT_OUTPUTS)
_OUT = {
    "z_s": ("m", "Sprung mass position, up from equilibrium"),
    "v_s": ("m/s", "Sprung mass velocity, up"),
    "a_s": ("m/s2", "Sprung mass acceleration, up (eq 1)"),
    "z_u": ("m", "Unsprung mass position, up from equilibrium"),
    "v_u": ("m/s", "Unsprung mass velocity, up"),
    "a_u": ("m/s2", "Unsprung mass acceleration, up (eq 2)"),
    "defl": ("m", "Suspension deflection z_s - z_u"),
    "defl_rate": ("m/s", "Suspension deflection rate v_s - v_u"),
}


def _output(name):
    unit, text = _OUT[name]
    deps = _DEPENDS[name]
    # A state starts at equilibrium whatever the parameters; a feedthrough is computed.
    return output(name, unit, text, depends=deps, start=None if deps else 0.0)


class QuarterCar(LinearSlave):
    """FMU ``QuarterCar``: eqs (1)-(2) with the tyre force as an input."""

    DESCRIPTION = ("Quarter car, sprung and unsprung mass with spring and damper, driven "
                   "by the tyre force and the actuator force (Bhandari & Subramanian "
                   "2010, eqs 1-2); exact zero-order-hold steps")
    VARIABLES = parameters_of(QuarterCarParams, VEHICLE_META, exclude=("kt",)) + (
        input_("F_tyre", "N", "Dynamic force of the road on the wheel, up"),
        input_("F_act", "N", "Actuator force, positive pushing the masses apart"),
    ) + tuple(_output(n) for n in SPLIT_OUTPUTS)
    INPUTS, OUTPUTS = _INPUTS, SPLIT_OUTPUTS

    def make_unit(self):
        # kt belongs to the Tyre unit; the dataclass default keeps it valid here.
        return LinearUnit(*split_state_space(params_from(self, QuarterCarParams,
                                                         exclude=("kt",))))

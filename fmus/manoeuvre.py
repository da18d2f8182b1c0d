"""Manoeuvre unit: lateral acceleration from time, selected by parameters."""
from models.manoeuvre import KINDS, Manoeuvre as ManoeuvreModel, ManoeuvreParams
from fmus.base import UnitError, UnitSlave, output, parameters_of, params_from

_META = {
    "kind": (None, "Signal: " + ", ".join(KINDS), {"type": "String"}),
    "speed": ("m/s", "Vehicle speed through the lane change", {"min": 0.0}),
    "scale": ("1", "Factor on the car's lateral acceleration (the paper's 1/10)"),
    "offset": ("m", "Lateral offset of the lane change"),
    "lane_1": ("m", "Length of the entry lane (ISO 3888-1)", {"min": 0.0}),
    "transition_1": ("m", "Length of the first transition", {"min": 0.0}),
    "lane_2": ("m", "Length of the side lane", {"min": 0.0}),
    "transition_2": ("m", "Length of the second transition", {"min": 0.0}),
    "lane_3": ("m", "Length of the exit lane", {"min": 0.0}),
    "t0": ("s", "Time the vehicle enters the first lane, or start of step/pulse",
           {"min": 0.0}),
    "amplitude": ("m/s2", "Height of step and pulse, positive toward the right"),
    "duration": ("s", "Length of the pulse", {"min": 0.0}),
}


class Manoeuvre(UnitSlave):
    """FMU ``Manoeuvre``: a_y(t) at the end of each step."""

    DESCRIPTION = ("Lateral acceleration input of the half car: ISO 3888-1 double lane "
                   "change scaled by 1/10 (Bhandari & Subramanian 2010, section 6), step "
                   "or pulse")
    VARIABLES = parameters_of(ManoeuvreParams, _META) + (
        output("a_y", "m/s2", "Lateral acceleration, positive toward the right"),
    )
    ALLOWED = {"kind": (KINDS, False)}

    def build(self):
        try:
            self.model = ManoeuvreModel(params_from(self, ManoeuvreParams))
        except ValueError as e:
            raise UnitError(f"{self.instance_name}: {e}") from None

    def compute_outputs(self):
        self.a_y = float(self.model.a_y(self.time))

"""Tyre unit: point contact with lift-off (``models.tyre``), algebraic in its inputs."""
from models.tyre import TyreParams, tyre_force
from fmus.base import UnitSlave, input_, output, parameters_of, params_from

_META = {
    "kt": ("N/m", "Radial tyre stiffness", {"min": 0.0}),
    "ct": ("N.s/m", "Radial tyre damping", {"min": 0.0}),
    "F_static": ("N", "Static wheel load carried at equilibrium", {"min": 0.0}),
}
_IN = ("z_u", "v_u", "z_r", "v_r")


class Tyre(UnitSlave):
    """FMU ``Tyre``: F_tyre, defl_tyre, contact from wheel and road motion."""

    DESCRIPTION = ("Point-contact tyre with lift-off: F_tyre = kt (z_r - z_u) + "
                   "ct (v_r - v_u) while in contact (Bhandari & Subramanian 2010, eq 2)")
    VARIABLES = parameters_of(TyreParams, _META) + (
        input_("z_u", "m", "Wheel position, up from equilibrium"),
        input_("v_u", "m/s", "Wheel velocity, up"),
        input_("z_r", "m", "Road height under the wheel, up"),
        input_("v_r", "m/s", "Road height rate under the wheel"),
        output("F_tyre", "N", "Dynamic vertical force of the road on the wheel, up",
               depends=_IN),
        output("defl_tyre", "m", "Tyre deflection variable z_u - z_r",
               depends=("z_u", "z_r")),
        output("contact", None, "True while the wheel touches the road",
               type="Boolean", depends=_IN),
    )
    CHECKS = {"contact": (1.0, None, "tyre lift-off: the wheel leaves the road")}

    def build(self):
        self.params = params_from(self, TyreParams)

    def compute_outputs(self):
        self.F_tyre, self.contact = tyre_force(self.params, self.z_u, self.v_u, self.z_r,
                                               self.v_r)
        self.defl_tyre = self.z_u - self.z_r

"""Damper unit: the digressive, asymmetric damper of ``models.damper``, between the
masses, algebraic in the deflection rate (docs/extending.md walks through it)."""
from models.damper import DamperParams, damper_force
from fmus.base import UnitSlave, input_, output, parameters_of, params_from

_META = {
    "c_rebound": ("N.s/m", "Slope in rebound (extension) below the knee", {"min": 0.0}),
    "c_compression": ("N.s/m", "Slope in compression below the knee", {"min": 0.0}),
    "v_knee_rebound": ("m/s", "Rebound velocity at which the blow-off valve opens",
                       {"min": 0.0}),
    "v_knee_compression": ("m/s", "Compression speed at which its valve opens",
                           {"min": 0.0}),
    "c_rebound_blowoff": ("N.s/m", "Slope in rebound above the knee", {"min": 0.0}),
    "c_compression_blowoff": ("N.s/m", "Slope in compression above the knee",
                              {"min": 0.0}),
}


class Damper(UnitSlave):
    """FMU ``Damper``: F_damper and P_diss from the deflection rate."""

    DESCRIPTION = ("Hydraulic damper, bilinear in rebound and in compression with blow-off "
                   "knees: F_damper = -f(defl_rate), f of the sign of defl_rate")
    VARIABLES = parameters_of(DamperParams, _META) + (
        input_("defl_rate", "m/s", "Suspension deflection rate v_s - v_u, positive in "
               "extension (rebound)"),
        output("F_damper", "N", "Damper force on the masses, positive pushing them apart "
               "(-f(defl_rate))", depends=("defl_rate",)),
        output("P_diss", "W", "Power the damper dissipates, f(defl_rate) defl_rate",
               depends=("defl_rate",), min=0.0),
    )

    def build(self):
        self.params = params_from(self, DamperParams)

    def compute_outputs(self):
        f = damper_force(self.params, self.defl_rate)
        self.F_damper = -f
        self.P_diss = f * self.defl_rate

"""Road unit: road height and rate from time, selected by parameters (``models.road``)."""
from models.road import ISO_CLASSES, KINDS, Road as RoadModel, RoadParams
from fmus.base import UnitError, UnitSlave, output, parameters_of, params_from

_META = {
    "kind": (None, "Signal: " + ", ".join(KINDS), {"type": "String"}),
    "amplitude": ("m", "Height of impulse/step/pulse/bump, amplitude of the sweep"),
    "t0": ("s", "Start time of the event", {"min": 0.0}),
    "duration": ("s", "Bump length and pulse length", {"min": 0.0}),
    "ramp": ("s", "Raised-cosine edge time of step and pulse (0: ideal)", {"min": 0.0}),
    "width": ("s", "Width of the impulse", {"min": 0.0}),
    "speed": ("m/s", "Vehicle speed over the ISO 8608 road", {"min": 0.0}),
    "iso_class": (None, "ISO 8608 road class, A .. H", {"type": "String"}),
    "seed": (None, "Seed of the random phases of the ISO 8608 road", {"type": "Integer"}),
    "n_min": ("cycle/m", "Lowest spatial frequency of the ISO 8608 road", {"min": 0.0}),
    "n_max": ("cycle/m", "Highest spatial frequency of the ISO 8608 road", {"min": 0.0}),
    "n_waves": (None, "Number of sinusoids of the ISO 8608 road",
                {"type": "Integer", "min": 1}),
    "f_start": ("Hz", "Sweep start frequency", {"min": 0.0}),
    "f_end": ("Hz", "Sweep end frequency", {"min": 0.0}),
    "sweep_time": ("s", "Length of the sweep", {"min": 0.0}),
    "fade": ("s", "Fade-in (ISO road, sweep) and fade-out (sweep) time", {"min": 0.0}),
}


class Road(UnitSlave):
    """FMU ``Road``: z_r(t), v_r(t) at the end of each step."""

    DESCRIPTION = ("Road input under the wheel: impulse, step, pulse, half-cosine bump, "
                   "sine sweep or ISO 8608 random road (Bhandari & Subramanian 2010, "
                   "Figs 8-12; docs/physics.md section 6)")
    VARIABLES = parameters_of(RoadParams, _META) + (
        output("z_r", "m", "Road height under the wheel, up"),
        output("v_r", "m/s", "Road height rate (exact derivative of z_r)"),
    )
    ALLOWED = {"kind": (KINDS, False), "iso_class": (tuple(ISO_CLASSES), True)}

    def build(self):
        try:
            self.model = RoadModel(params_from(self, RoadParams))
        except ValueError as e:
            raise UnitError(f"{self.instance_name}: {e}") from None

    def compute_outputs(self):
        z, v = self.model.zv(self.time)
        self.z_r, self.v_r = float(z), float(v)

    def advance(self, t, h):
        # stateless: the first step's size puts the road on its grid of times (a
        # SineGrid: the ISO 8608 road's waves rotated, not summed, at each step)
        if self.model.step is None:
            self.model.use_step(h)

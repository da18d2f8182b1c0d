"""Reservoir unit: isothermal supply tank feeding one or two actuators."""
from models.reservoir import Reservoir as ReservoirModel, ReservoirParams, draw
from fmus.base import UnitSlave, input_, output, parameters_of, params_from

_META = {
    "V": ("m3", "Reservoir volume", {"min": 0.0}),
    "p0": ("Pa", "Initial pressure, absolute", {"min": 0.0}),
    "T0": ("K", "Air temperature (isothermal)", {"min": 0.0}),
    "R": ("J/(kg.K)", "Gas constant of air", {"min": 0.0}),
    "compressor": (None, "Whether a compressor refills the reservoir", {"type": "Boolean"}),
    "p_cut_in": ("Pa", "Compressor switches on at or below this pressure, absolute",
                 {"min": 0.0}),
    "p_cut_out": ("Pa", "Compressor switches off at or above this pressure, absolute",
                  {"min": 0.0}),
    "m_dot_compressor": ("kg/s", "Compressor delivery", {"min": 0.0}),
}


class Reservoir(UnitSlave):
    """FMU ``Reservoir``: p_supply and m_used from the actuators' draw."""

    DESCRIPTION = ("Isothermal air reservoir (90 L, 900 kPa gauge by default) with optional "
                   "compressor hysteresis; exact steps with the draw held (docs/physics.md "
                   "section 4)")
    VARIABLES = parameters_of(ReservoirParams, _META) + (
        input_("m_dot_1", "kg/s", "Mass flow drawn by actuator 1", min=0.0),
        input_("m_dot_2", "kg/s", "Mass flow drawn by actuator 2", min=0.0),
        output("p_supply", "Pa", "Reservoir pressure, absolute", min=0.0),
        output("m_used", "kg", "Air drawn by the actuators since the start", start=0.0,
               min=0.0),
        output("m_compressed", "kg", "Air delivered by the compressor since the start",
               start=0.0, min=0.0),
        output("compressor_on", None, "Compressor running", type="Boolean"),
    )

    def build(self):
        self.model = ReservoirModel(params_from(self, ReservoirParams))

    def compute_outputs(self):
        m = self.model
        self.p_supply, self.m_used = float(m.p_supply), float(m.m_used)
        self.m_compressed, self.compressor_on = float(m.m_compressed), bool(m.compressor_on)

    def advance(self, t, h):
        m1, m2 = self.m_dot_1, self.m_dot_2
        if not (m1 >= 0.0 and m2 >= 0.0):
            # below zero by rounding: none; beyond it, an error naming the inlet
            name = self.instance_name
            m1, m2 = draw(m1, f"{name}.m_dot_1"), draw(m2, f"{name}.m_dot_2")
        self.model.step(m1 + m2, h)

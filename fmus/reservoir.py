"""Reservoir unit: isothermal supply tank feeding one or two actuators, and its air budget.

Beside the supply pressure it reports the run's air budget as it goes (mean and peak
draw, when the supply fell below the chambers' bias pressure, the compressor delivery
the run needs), so that any run of a system with it states them (docs/physics.md §4).
"""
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
    "p_min": ("Pa", "Lowest useful supply pressure, absolute: the chambers' bias "
              "pressure p_atm + p_bias", {"min": 0.0}),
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
        output("m_dot_out", "kg/s", "Air drawn over the last step, m_dot_1 + m_dot_2",
               start=0.0, min=0.0),
        output("m_dot_mean", "kg/s", "Mean draw since the start", start=0.0, min=0.0),
        output("m_dot_peak", "kg/s", "Largest draw of a step since the start", start=0.0,
               min=0.0),
        output("m_dot_needed", "kg/s", "Compressor delivery the run needs: the mean draw "
               "while the supply was above p_min", start=0.0, min=0.0),
        output("t_supply_low", "s", "Time the supply first fell below p_min (-1: not yet)"),
        output("supply_low", None, "Supply below p_min now", type="Boolean"),
    )
    CHECKS = {"supply_low": (None, 0.0, "supply below the chambers' bias pressure p_min: "
                             "the actuators cannot hold their preload")}
    SUMMARY = ("m_used", "m_dot_mean", "m_dot_peak", "m_dot_needed", "t_supply_low")
    LABELS = {"t_supply_low": {-1.0: "never"}}

    def build(self):
        self.model = ReservoirModel(params_from(self, ReservoirParams))

    def compute_outputs(self):
        m = self.model
        self.p_supply, self.m_used = float(m.p_supply), float(m.m_used)
        self.m_compressed, self.compressor_on = float(m.m_compressed), bool(m.compressor_on)
        self.m_dot_out, self.m_dot_peak = m.m_dot_out, m.m_dot_peak
        self.m_dot_mean, self.m_dot_needed = m.m_dot_mean, m.m_dot_needed
        self.t_supply_low = -1.0 if m.t_low is None else m.t_low
        self.supply_low = self.p_supply < m.params.p_min

    def advance(self, t, h):
        m1, m2 = self.m_dot_1, self.m_dot_2
        if not (m1 >= 0.0 and m2 >= 0.0):
            # below zero by rounding: none; beyond it, an error naming the inlet
            name = self.instance_name
            m1, m2 = draw(m1, f"{name}.m_dot_1"), draw(m2, f"{name}.m_dot_2")
        self.model.step(m1 + m2, h)

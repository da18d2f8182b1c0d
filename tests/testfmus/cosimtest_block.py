"""A tiny test FMU for the master's tests: a ramp, a gain and an integrator in one block.

Outputs (PythonFMU getters, so they follow the inputs at once where they should):
- ``ramp = slope * t + ramp0`` (no feedthrough; ``t`` the FMU's time),
- ``y = a * u + b`` (direct feedthrough from ``u``),
- ``x``: ``x += u * h`` per step (no feedthrough; exact for an input held over the step),
- ``n_steps`` (Integer), ``last_h`` (s): how it was stepped,
- ``positive`` (Boolean): ``u > 0``, with feedthrough.
A step that would end after ``fail_at`` raises (an error: PythonFMU reports it as
fatal), one that would end after ``end_at`` is refused (``do_step`` returns False:
PythonFMU answers fmi2Discard and fmi2Terminated true, the model ending the run), and a
get of ``y`` at or after ``fail_get_at`` raises (to test the master's handling of each).
"""
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Boolean, Integer, Real

FEEDTHROUGH = {"y": ["u"], "positive": ["u"], "ramp": [], "x": [], "n_steps": [], "last_h": []}


class CosimTestBlock(Fmi2Slave):

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a, self.b, self.slope, self.ramp0, self.fail_at = 1.0, 0.0, 1.0, 0.0, 1e300
        self.fail_get_at, self.end_at = 1e300, 1e300
        self.u, self.x, self.t, self.n_steps, self.last_h = 0.0, 0.0, 0.0, 0, 0.0
        for name in ("a", "b", "slope", "ramp0", "fail_at", "fail_get_at", "end_at"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=self._y))
        self.register_variable(Boolean("positive", causality=Fmi2Causality.output,
                                       getter=lambda: self.u > 0))
        self.register_variable(Real("ramp", causality=Fmi2Causality.output,
                                    getter=lambda: self.slope * self.t + self.ramp0))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Integer("n_steps", causality=Fmi2Causality.output))
        self.register_variable(Real("last_h", causality=Fmi2Causality.output))

    def _y(self):
        if self.t >= self.fail_get_at - 1e-12:
            raise ValueError(f"CosimTestBlock: y asked at t = {self.t:g} s")
        return self.a * self.u + self.b

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = start_time

    def do_step(self, current_time, step_size):
        if self.a != self.a:  # NaN: an exception inside the FMU, its reason must reach the user
            raise ValueError("CosimTestBlock: parameter a is NaN")
        if current_time + step_size > self.fail_at + 1e-12:
            raise RuntimeError(f"CosimTestBlock: a step to t = {current_time + step_size:g} s "
                               f"is past fail_at = {self.fail_at:g} s")
        if current_time + step_size > self.end_at + 1e-12:
            return False
        self.x += self.u * step_size
        self.t = current_time + step_size
        self.n_steps += 1
        self.last_h = step_size
        return True

    def to_xml(self, model_options=dict()) -> Element:
        """PythonFMU lists outputs without dependencies (= on every input): declare them."""
        root = super().to_xml(model_options)
        index = {v.get("name"): str(i + 1) for i, v in enumerate(root.find("ModelVariables"))}
        for unknown in root.find("ModelStructure").find("Outputs"):
            name = next(n for n, i in index.items() if i == unknown.get("index"))
            unknown.set("dependencies", " ".join(index[d] for d in FEEDTHROUGH[name]))
        return root

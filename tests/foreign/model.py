"""A foreign PythonFMU FMU for the collision test: a generic script name (``model``) and
its own top-level ``models`` package, as a third party might write it."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from models.gain import gain


class Model(Fmi2Slave):
    """y = gain(u), computed by the FMU's own ``models.gain``."""

    description = "Foreign gain block with a top-level models package"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = gain(self.u)
        return True

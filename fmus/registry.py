"""The project's units: the one list that the build, the tests and the docs read.

:data:`UNITS` maps each FMU's name (its class, its ``modelIdentifier``) to the runtime
module of ``fmus`` that defines the class. ``fmus.build`` (``pneusim build``) builds
exactly these; ``docs/interfaces.md`` has a row for each, which
``tests/test_fmus_build.py`` checks against the built FMU; and the tests that exercise
every unit take their list from here and fail, naming the unit, where one has no case
yet. Adding a unit: docs/extending.md.

Build time only: no FMU bundles this module.
"""
from __future__ import annotations

import importlib

#: FMU name -> runtime module of ``fmus`` holding the class of that name.
UNITS = {
    "Road": "road",
    "Manoeuvre": "manoeuvre",
    "Table": "table",
    "Tyre": "tyre",
    "QuarterCar": "quarter_car",
    "HalfCarRoll": "half_car",
    "LqrQuarterCar": "lqr",
    "LqrHalfCar": "lqr",
    "PressureController": "pressure_controller",
    "PneumaticActuator": "pneumatic_actuator",
    "Reservoir": "reservoir",
    "Damper": "damper",
}


def unit_class(name):
    """The runtime class of unit ``name``, imported from the source tree."""
    module = importlib.import_module(f"fmus.{UNITS[name]}")
    return getattr(module, name)

"""Every parameter dataclass of models/ refuses NaN and ±inf in each number field.

``1e400`` on a command line is read as inf, which passes ``> 0`` checks; the dataclasses
refuse it (and NaN) first, in one line naming the class and the field
(``models.units.require_finite``). The classes are found by walking the package, so a
new parameter dataclass is covered without being listed here.
"""
import dataclasses
import importlib
import math
import pkgutil

import pytest

import models
from models import half_car, quarter_car
from models.actuator import Actuator
from models.pneumatic import PneumaticParams

BAD = (math.inf, -math.inf, math.nan)


def _param_classes():
    found = {}
    for info in pkgutil.iter_modules(models.__path__):
        mod = importlib.import_module(f"models.{info.name}")
        for obj in vars(mod).values():
            if (dataclasses.is_dataclass(obj) and isinstance(obj, type)
                    and obj.__module__ == mod.__name__):
                found[obj.__name__] = obj
    return [found[k] for k in sorted(found)]


CLASSES = _param_classes()
CASES = [(cls, f.name) for cls in CLASSES for f in dataclasses.fields(cls)
         if isinstance(f.default, float)]


def test_every_parameter_dataclass_is_found():
    assert {c.__name__ for c in CLASSES} == {
        "QuarterCarParams", "HalfCarParams", "TyreParams", "PneumaticParams",
        "ReservoirParams", "PressureControlParams", "RoadParams", "ManoeuvreParams",
        "DamperParams"}
    assert len(CASES) > 60


@pytest.mark.parametrize("value", BAD, ids=["inf", "-inf", "nan"])
@pytest.mark.parametrize("cls, name", CASES, ids=[f"{c.__name__}.{n}" for c, n in CASES])
def test_non_finite_float_field_is_refused_in_one_line(cls, name, value):
    with pytest.raises(ValueError) as info:
        cls(**{name: value})
    assert str(info.value) == f"{cls.__name__}.{name} must be finite, got {value!r}"


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_defaults_and_large_finite_values_still_pass(cls):
    cls()
    # a large finite value is not refused by the finiteness check (its range may be)
    name = next(f.name for f in dataclasses.fields(cls) if isinstance(f.default, float)
                and f.default > 0.0)
    cls(**{name: 1e300})


@pytest.mark.parametrize("model, n", [(quarter_car, 4), (half_car, 6)])
def test_lqr_weights_refuse_non_finite_rho(model, n):
    p = quarter_car.QuarterCarParams() if model is quarter_car else half_car.HalfCarParams()
    what = "quarter-car" if model is quarter_car else "half-car"
    for value in BAD:
        rho = [1.0] * n
        rho[n - 2] = value
        with pytest.raises(ValueError) as info:
            model.lqr_weights(p, rho)
        assert str(info.value) == f"{what} rho{n - 1} must be finite, got {value!r}"


def test_actuator_refuses_non_finite_initial_pressure():
    for value in BAD:
        with pytest.raises(ValueError, match="p0 must be finite and > 0 Pa"):
            Actuator(PneumaticParams(), p0=value)

"""Where the time goes: cProfile of a master run, and micro-timings of the FMUs' work.

    python -m benchmarks.profile SYSTEM --stop 2      # prints one JSON line

The FMUs are PythonFMU FMUs and run in the master's interpreter, so one cProfile run
sees the master, fmpy/ctypes and the units' Python code together. Functions are grouped
into the layers the report names (by the file they live in: the bundled copies of
``models``/``fmus`` inside an FMU keep those directory names). cProfile's own overhead
per Python call inflates many-small-call layers; the micro-timings (``timeit``, no
profiler) give the unprofiled cost of single operations.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import timeit

FMI_LAYER = ("master's loop and FMI crossings: the C loop and the shim (self time of "
             "cosim/fastloop.py's calls into C), or ctypes + PythonFMU (self time of the "
             "Python loop's calls of the raw entry points)")
ACTUATOR_LAYER = "actuator sub-steps (models/actuator.py, models/pneumatic.py)"
LAYERS = (  # (layer, substring of the file path), first match wins
    (ACTUATOR_LAYER, "models/actuator.py"),
    (ACTUATOR_LAYER, "models/pneumatic.py"),
    ("pressure law (models/pressure_control.py)", "models/pressure_control.py"),
    ("linear units, numpy (models/linear.py)", "models/linear.py"),
    ("other models", "/models/"),
    ("unit get/set/step (fmus/base.py)", "fmus/base.py"),
    ("unit wrappers (fmus/*.py)", "/fmus/"),
    ("PythonFMU runtime", "pythonfmu"),
    ("master, rest of cosim/", "/cosim/"),
    ("fmpy", "fmpy"),
    ("numpy", "numpy"),
)


def _layer(filename, func):
    where = f"{filename}:{func}"
    if filename.endswith("cosim/slave.py") and func in ("get", "set", "do_step"):
        return FMI_LAYER
    # the Python executor calls fmi2Get*/fmi2Set*/fmi2DoStep directly (ctypes is not
    # a profiled entry): its self time is the FMI calls plus a loop of tuple unpackings
    if filename.endswith("cosim/executor.py") and func in ("run_ticks", "get", "set_"):
        return FMI_LAYER
    # the C loop (cosim/fastloop.c) makes every call of a block: its self time is the
    # loop, the shim and what is left of the crossing, the units' Python not included
    if filename.endswith("cosim/fastloop.py") and func in ("run_ticks", "run_steps"):
        return FMI_LAYER
    for name, key in LAYERS:
        if key in where:
            return name
    if filename == "~":
        return "built-ins (numpy C functions, math, ...)"
    return "other Python"


class ProfileWindow:
    """An observer of the master that profiles from the first sample to the end of the run.

    So the profile holds the stepping phase only, not imports and FMU loading. ctypes
    calls are not profiled entries of their own: the time inside an FMI call, less the
    unit's Python code it runs, is the self time of the ``cosim.slave`` method that
    made the call.
    """

    def __init__(self):
        self.prof = cProfile.Profile()
        self.on = False

    def start(self, columns, units, meta):
        pass

    def observe(self, t, values):
        if not self.on:
            self.on = True
            self.prof.enable()

    def finish(self, error):
        self.prof.disable()


def profile_run(path, stop, top=20):
    """cProfile the stepping of ``cosim.simulate(path, stop)``: layers, top self times."""
    import cosim

    window = ProfileWindow()
    cosim.simulate(path, stop=stop, observers=[window])
    stats = pstats.Stats(window.prof).stats
    total = sum(v[2] for v in stats.values())
    layers, rows = {}, []
    for (filename, line, func), (cc, nc, tt, ct, _) in stats.items():
        layer = _layer(filename, func)
        layers[layer] = layers.get(layer, 0.0) + tt
        short = "/".join(filename.split("/")[-2:])
        rows.append({"function": f"{short}:{line}({func})", "calls": nc, "self": tt,
                     "cumulative": ct, "layer": layer})
    rows.sort(key=lambda r: -r["self"])
    return {"total": total, "layers": dict(sorted(layers.items(), key=lambda kv: -kv[1])),
            "top": rows[:top]}


def _per_call(stmt, number, **ns):
    return min(timeit.repeat(stmt, globals=ns, number=number, repeat=5)) / number


def micro():
    """Unprofiled cost (s per call) of the units' per-step operations, in this process."""
    import numpy as np

    from fmus.pneumatic_actuator import PneumaticActuator
    from fmus.quarter_car import QuarterCar
    from models.linear import LinearUnit, zoh
    from models.actuator import Actuator
    from models.pneumatic import PneumaticParams
    from models.quarter_car import QuarterCarParams, split_state_space

    A, B, C, D = split_state_space(QuarterCarParams())
    unit = LinearUnit(A, B, C, D)
    Ad, Bd = zoh(A, B, 1e-3)
    car = QuarterCar(instance_name="car")
    car._sync()
    vrs = [vr for vr, v in enumerate(car.VARIABLES) if v.causality == "output"]
    ins = [vr for vr, v in enumerate(car.VARIABLES) if v.causality == "input"]
    act = Actuator(PneumaticParams())
    out = {
        "LinearUnit.step_values (plain floats)": _per_call("unit.step_values(u, 1e-3)", 20000,
                                                           unit=unit, u=[1.0, 2.0]),
        "same step, numpy 4x4 @ + 4x2 @": _per_call("Ad @ x + Bd @ np.asarray(u)", 20000,
                                                    Ad=Ad, Bd=Bd, x=np.zeros(4), u=[1.0, 2.0],
                                                    np=np),
        "LinearUnit.output_values (nonzeros of C, D)": _per_call(
            "unit.output_values(u)", 20000, unit=unit, u=[1.0, 2.0]),
        "same output, numpy 8x4 @ + 8x2 @": _per_call("C @ x + D @ np.asarray(u)", 20000,
                                                      C=C, D=D, x=np.zeros(4), u=[1.0, 2.0],
                                                      np=np),
        "QuarterCar.get_real, 8 outputs (clean)": _per_call("car.get_real(vrs)", 20000,
                                                            car=car, vrs=vrs),
        "QuarterCar.set_real, 2 inputs": _per_call("car.set_real(ins, [1.0, 2.0])", 20000,
                                                   car=car, ins=ins),
        "QuarterCar set 2 + get 8 (recomputes outputs)": _per_call(
            "car.set_real(ins, [1.0, 2.0]); car.get_real(vrs)", 10000, car=car, ins=ins, vrs=vrs),
        "QuarterCar.do_step 1 ms": _per_call("car.do_step(0.0, 1e-3)", 10000, car=car),
    }
    # the examples step the actuator at the 1 ms base step (docs/physics.md §5)
    act.step(6.0, 0.0, 0.0, 1e6, 1e-3)
    n0 = []
    out["Actuator.step 1 ms, filling"] = _per_call(
        "act.step(6.0, 0.0, 0.0, 1e6, 1e-3); n0.append(act.n_substeps)", 2000, act=act, n0=n0)
    out["Actuator sub-steps per 1 ms step (filling)"] = sum(n0) / len(n0)
    hold = Actuator(PneumaticParams())
    n1 = []
    out["Actuator.step 1 ms, near equilibrium"] = _per_call(
        "act.step(5.0, 0.0, 0.0, 1e6, 1e-3); n1.append(act.n_substeps)", 2000, act=hold, n1=n1)
    out["Actuator sub-steps per 1 ms step (equilibrium)"] = sum(n1) / len(n1)
    pa = PneumaticActuator(instance_name="act")
    pa._sync()
    out["PneumaticActuator.do_step 1 ms (unit around Actuator.step)"] = _per_call(
        "pa.do_step(0.0, 1e-3)", 2000, pa=pa)
    out.update(_iso_road())
    return out


def _iso_road():
    """The Road unit on a class C road (2000 waves), stepped at 1 ms: the waves rotated
    on its step's grid (models.iso8608.SineGrid), against the direct sum of the waves
    that the unit made before (models.road.Road.zv off any grid)."""
    import itertools

    from fmus.road import Road
    from models.road import Road as RoadModel, RoadParams

    road = Road(instance_name="road")
    road.kind, road.t0 = "iso8608", 0.0
    road._sync()
    ticks = itertools.count()
    direct = RoadModel(RoadParams(kind="iso8608", t0=0.0))
    grid = RoadModel(RoadParams(kind="iso8608", t0=0.0))
    grid.use_step(1e-3)
    return {
        "Road.do_step 1 ms, ISO 8608 class C (unit, waves rotated)": _per_call(
            "road.do_step(next(k) * 1e-3, 1e-3)", 2000, road=road, k=ticks),
        "Road.zv, ISO 8608 class C, on the 1 ms grid (waves rotated)": _per_call(
            "grid.zv(next(k) * 1e-3)", 2000, grid=grid, k=ticks),
        "Road.zv, ISO 8608 class C, direct sum of 2000 waves (the unit before)": _per_call(
            "direct.zv(next(k) * 1e-3)", 500, direct=direct, k=ticks)}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.profile")
    ap.add_argument("system")
    ap.add_argument("--stop", type=float, default=2.0)
    args = ap.parse_args(argv)
    result = profile_run(args.system, args.stop)
    result["micro"] = micro()
    print(json.dumps(result))


if __name__ == "__main__":
    main()

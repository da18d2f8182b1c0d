"""One measured run in a fresh interpreter; prints one JSON line (``benchmarks.run`` reads it).

    python -m benchmarks.worker master SYSTEM --stop 20 [--instrument]
    python -m benchmarks.worker libcosim SYSTEM.ssd --stop 20 --step 0.001

``master`` runs ``cosim.simulate`` and reports the wall time of the call and of its
stepping phase (first to last communication point, seen by an observer). With
``--instrument`` the time inside the per-step FMI calls is reported too: timed by the C
loop itself (``cosim.fastloop.TIMER``) where it runs, else by timing slaves (the Python
loop, whose slaves' wrappers then add about 1 µs per call). ``libcosim`` runs a system
in libcosim (libcosimpy) the same way.
"""
from __future__ import annotations

import argparse
import json
import time


class StepClock:
    """An observer of the master that notes the time of the first and the last sample.

    Both wall time (``perf_counter``) and the CPU time of this thread (``thread_time``;
    the master and the FMUs it calls all run on it): on a shared machine that CPU time
    is what the run itself cost. Not the process's: numpy's OpenBLAS threads spin for a
    while after a BLAS call at initialization and would be counted.
    """

    def __init__(self):
        self.first = self.last = None
        self.cpu_first = self.cpu_last = None
        self.samples = 0

    def start(self, columns, units, meta):
        pass

    def observe(self, t, values):
        now, cpu = time.perf_counter(), time.thread_time()
        if self.first is None:
            self.first, self.cpu_first = now, cpu
        self.last, self.cpu_last = now, cpu
        self.samples += 1

    def observe_block(self, times, rows):
        if len(times):
            self.observe(times[-1], rows[-1])
            self.samples += len(times) - 1

    def finish(self, error):
        pass


def run_master(path, stop, step=None, instrument=False, record=None):
    """Run ``path`` in our master; return the timings as a dict (seconds)."""
    import cosim
    from benchmarks.timing import FmiClock, instrument_master
    from cosim import fastloop

    clock = FmiClock()
    c_loop = fastloop.library() is not None
    if instrument and c_loop:
        fastloop.TIMER = fastloop.CallTimer()
    elif instrument:
        instrument_master(clock)
    steps = StepClock()
    t0 = time.perf_counter()
    res = cosim.simulate(path, stop=stop, step=step, record=record, observers=[steps])
    wall = time.perf_counter() - t0
    out = {"simulate": wall, "stepping": steps.last - steps.first,
           "stepping_cpu": steps.cpu_last - steps.cpu_first, "samples": steps.samples,
           "columns": len(res.columns) - 1}
    out["inner_loop"] = "C" if c_loop else "Python"
    if instrument and c_loop:
        out.update(fmi_stepping=fastloop.TIMER.seconds, fmi_step_calls=fastloop.TIMER.calls)
    elif instrument:
        per_step = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetBoolean",
                    "fmi2SetBoolean", "fmi2GetInteger", "fmi2SetInteger")
        out.update(fmi_total=clock.total, fmi_stepping=clock.stepping(),
                   fmi_seconds=clock.seconds, fmi_calls=clock.calls,
                   fmi_step_calls=sum(clock.calls.get(k, 0) for k in per_step),
                   fmi_window=clock.last_step - clock.first_step)
    return out


def run_libcosim(path, stop, step, params=()):
    """Run an .ssd/.ssp in libcosim with base step ``step`` (s) and start values
    ``params`` (``"component.variable=value"``); return timings (s)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    t0 = time.perf_counter()
    # the SSD's own base step and step-size hints: libcosim can only slow a component
    # down from the base step, so the exported SSD sets the base to the fastest rate
    ex = (CosimExecution.from_ssp_file(str(path)) if step is None else
          CosimExecution.from_ssp_file(str(path), step_size=round(step * 1e9)))
    for item in params:
        _libcosim_start_value(ex, *item.split("=", 1))
    t1 = time.perf_counter()
    if not ex.simulate_until(round(stop * 1e9)):
        raise SystemExit(f"libcosim: {path}: the run failed before {stop} s")
    t2 = time.perf_counter()
    return {"setup": t1 - t0, "stepping": t2 - t1, "slaves": ex.num_slaves(),
            "time": ex.status().current_time / 1e9}


def _libcosim_start_value(ex, name, text):
    """Set ``component.variable`` to ``text`` (typed by the variable) before the run."""
    comp, var = name.split(".", 1)
    index = ex.slave_index_from_instance_name(comp)
    v = next(v for v in ex.slave_variables(index) if v.name.decode() == var)
    kind = {0: "real", 1: "integer", 2: "string", 3: "boolean"}[int(v.type)]
    value = {"real": float, "integer": int, "boolean": lambda t: t.lower() == "true",
             "string": str}[kind](text)
    getattr(ex, f"{kind}_initial_value")(index, v.reference, value)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.worker")
    ap.add_argument("mode", choices=("master", "libcosim"))
    ap.add_argument("system")
    ap.add_argument("--stop", type=float, required=True)
    ap.add_argument("--step", type=float)
    ap.add_argument("--instrument", action="store_true")
    ap.add_argument("--param", action="append", default=[], help="libcosim: COMPONENT.VAR=VALUE")
    args = ap.parse_args(argv)
    if args.mode == "master":
        out = run_master(args.system, args.stop, args.step, args.instrument)
    else:
        out = run_libcosim(args.system, args.stop, args.step, args.param)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

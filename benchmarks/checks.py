"""What the master's run-time checks cost: µs per base step with and without them.

    python -m benchmarks.checks examples/quarter_car_pneumatic.ssd --stop 3 --repeats 10

Two :class:`cosim.api.Simulator` of the same system in one process, one with the
check that outputs are finite (the default) and one with ``allow_nonfinite=True``,
run in turn (ABBA order, so that neither is always first); each run's CPU time over
its base steps. Prints one JSON line per variant: the median and the minimum. On a
loaded machine the spread of either is larger than the check: compare medians of
many repeats.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings


def measure(system, stop: float, repeats: int) -> dict:
    """``{"check": [µs per step ...], "no check": [...]}`` of ``repeats`` runs each."""
    from cosim.api import Simulator

    sims = {"check": Simulator(system, stop=stop),
            "no check": Simulator(system, stop=stop, allow_nonfinite=True)}
    out = {name: [] for name in sims}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the system's own warnings, once per run
        for sim in sims.values():
            sim.run()                    # loaded and instantiated: not timed
        for r in range(repeats):
            for name in (list(sims) if r % 2 == 0 else list(sims)[::-1]):
                c0 = time.process_time()
                res = sims[name].run()
                out[name].append(1e6 * (time.process_time() - c0) / (len(res["time"]) - 1))
    for sim in sims.values():
        sim.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("system")
    p.add_argument("--stop", type=float, default=3.0)
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args(argv)
    for name, us in measure(args.system, args.stop, args.repeats).items():
        print(json.dumps({"variant": name, "cpu_us_per_step_median": round(statistics.median(us), 2),
                          "cpu_us_per_step_min": round(min(us), 2), "runs": len(us)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Long runs of the pneumatic systems: 60 s and more, rough roads, repeated manoeuvres.

The report's runs last 1–10 s; a vehicle engineer runs minutes. This matrix runs the
pneumatic quarter car for 60 s on ISO 8608 class C and D roads at 60 km/h and the
pneumatic half car for 60 s of double lane changes (the paper's 1/10 scale) at
seeded random times, each with two seeds, and states for each run whether it
finished and its air budget (``models.metrics.air_budget``: mean and peak draw, when
the supply fell below the chambers' bias pressure, the compressor delivery needed).

    python -m examples.long_runs --out out/long        # or: make long

The suite runs one run of each car (tests/test_long_runs.py); this is the whole matrix.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from models import metrics
from models.manoeuvre import double_lane_change
from models.pneumatic import PneumaticParams

from .paper.replay import write_table
from .paper.runner import PaperError, Run, ensure_dir, run_all
from .paper.scenarios import EXAMPLES, ISO_SPEED, STEP, system_path

STOP = 60.0
SEEDS = (1, 2)
CLASSES = ("C", "D")
#: what every long run records: enough for the air budget and the physical ranges
RECORD = {"quarter": ["reservoir.p_supply", "reservoir.m_used", "reservoir.m_dot_mean",
                      "reservoir.m_dot_needed", "reservoir.t_supply_low", "actuator.p",
                      "actuator.T", "actuator.m_dot", "controller.v_reg", "car.z_s",
                      "tyre.contact"],
          "half": ["reservoir.p_supply", "reservoir.m_used", "reservoir.m_dot_mean",
                   "reservoir.m_dot_needed", "reservoir.t_supply_low", "actuator_r.p",
                   "actuator_l.p", "actuator_r.T", "actuator_l.T", "car.alpha_s"]}
#: one double lane change lasts 95 m / 13.9 m/s = 6.8 s; one starts every ~10 s
DLC_EVERY = 10.0


def quarter_run(iso_class, seed, stop=STOP):
    """The pneumatic quarter car on an ISO 8608 road at 60 km/h, from t = 0."""
    params = {"road.kind": "iso8608", "road.iso_class": iso_class, "road.speed": ISO_SPEED,
              "road.seed": seed, "road.t0": 0.0}
    return Run(f"quarter_{iso_class}_{seed}", system_path("quarter_car_pneumatic"), stop,
               STEP, params=params, record=RECORD["quarter"],
               label=f"quarter car, ISO 8608 class {iso_class}, seed {seed}, {stop:g} s")


def lane_changes(t, seed, every=DLC_EVERY):
    """Lateral acceleration of double lane changes, one per `every` s, m/s².

    Each starts at a seeded random time within its slot and goes left or right at
    random (the paper's 1/10 scale, 50 km/h), so the chambers fill and vent repeatedly.
    """
    rng = np.random.default_rng(seed)
    a = np.zeros_like(t)
    for start in np.arange(0.0, t[-1], every):
        t0 = start + rng.uniform(0.2, every - 7.0)
        a += rng.choice((-1.0, 1.0)) * double_lane_change(t, t0=t0)
    return a


def half_system(csv):
    """examples/half_car_pneumatic.ssd with its Manoeuvre swapped for a Table of `csv`."""
    import cosim
    from cosim.system import Connector

    system = cosim.load(system_path("half_car_pneumatic"))
    system.components.pop("manoeuvre")
    table = system.add_component("manoeuvre", EXAMPLES.parent / "build" / "fmus" / "Table.fmu",
                                 parameters={"file": str(csv), "min_columns": 1})
    table.connectors = {"y[1]": Connector("y[1]", "output", "Real")}
    for conn in system.connections:
        if conn.start[0] == "manoeuvre":
            conn.start = ("manoeuvre", "y[1]")
    return system


def half_run(seed, tables, stop=STOP):
    """The pneumatic half car through seeded double lane changes."""
    t = np.arange(0.0, stop + STEP / 2, STEP)
    csv = write_table(Path(tables) / f"lane_changes_{seed}.csv", t,
                      {"a_y": lane_changes(t, seed)})
    return Run(f"half_dlc_{seed}", half_system(csv), stop, STEP, record=RECORD["half"],
               label=f"half car, double lane changes, seed {seed}, {stop:g} s")


def matrix(out, stop=STOP):
    """Every long run: quarter car class C, D x seeds, half car x seeds."""
    tables = ensure_dir(Path(out).resolve() / "tables")
    return ([quarter_run(c, s, stop) for c in CLASSES for s in SEEDS]
            + [half_run(s, tables, stop) for s in SEEDS])


def summary(res):
    """The numbers of one run: its end time, air budget and physical ranges."""
    p_min = PneumaticParams().p_init
    b = metrics.air_budget(res["time"], res["reservoir.m_used"], res["reservoir.p_supply"],
                           p_min)
    chambers = [k for k in res if k.startswith("actuator") and k.endswith(".p")]
    temps = [k for k in res if k.startswith("actuator") and k.endswith(".T")]
    return {"t_end": float(res["time"][-1]), **b,
            "p_min": float(min(res[k].min() for k in chambers)),
            "T_min": float(min(res[k].min() for k in temps)),
            "T_max": float(max(res[k].max() for k in temps))}


def table(runs, results):
    """Markdown table of the matrix."""
    rows = ["| run | t end, s | mean draw, g/s (L/min) | peak 1 s, g/s | supply < bias at, s "
            "| compressor needed, L/min | T, K |", "|" + "---|" * 7]
    for r in runs:
        s = summary(results[r.name])
        low = "never" if s["t_low"] is None else f"{s['t_low']:.1f}"
        rows.append(f"| {r.name} | {s['t_end']:g} | {1e3 * s['mean']:.1f} "
                    f"({s['mean_l_min']:.0f}) | {1e3 * s['peak_window']:.1f} | {low} | "
                    f"{s['needed_l_min']:.0f} | {s['T_min']:.0f}–{s['T_max']:.0f} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m examples.long_runs", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/long")
    ap.add_argument("--stop", type=float, default=STOP, help="simulated time per run, s")
    args = ap.parse_args(argv)
    out = ensure_dir(args.out)
    runs = matrix(out, args.stop)
    try:
        results = run_all(runs, workers=2)
    except PaperError as exc:
        print(f"long runs: {exc}", file=sys.stderr)
        return 2
    text = f"# Long runs ({args.stop:g} s each)\n\n{table(runs, results)}\n"
    (out / "long_runs.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``pneusim paper``: plan the runs, co-simulate them in parallel, analyse, write the report.

Nothing is cached between invocations: the input tables are written afresh into
``out_dir/tables`` and every number comes from this invocation's runs.
"""
from __future__ import annotations

import time
from pathlib import Path

from cosim.view.document import write as write_document

from fmus.registry import UNITS

from . import freqresp
from .replay import SYSTEMS, TABLE_FILE, columns_read, table_from_run, table_output, write_table
from .runner import PaperError, Run, ensure_dir, run_all
from .scenarios import (EVENTS, EXAMPLES, HC_REPLAY, QC_REPLAY, STEP, air_run, event_runs,
                        iso_runs, system_path)

FMU_DIR = EXAMPLES.parent / "build" / "fmus"

#: Multisine of Figs 3-4: 10 s period (0.1 Hz grid), 0.1-30 Hz, both resonances excited.
MULTISINE = freqresp.Multisine(period=10.0, bins=freqresp.log_bins(
    10.0, 0.1, 30.0, 45, freqresp.resonances()))

_PRESSURE_REC = {
    "quarter": ["controller.p_des", "controller.v_reg", "actuator.p", "actuator.F_act",
                "actuator.m_dot", "reservoir.p_supply", "reservoir.m_used"],
    "half": [f"{u}_{s}.{v}" for s in "rl" for u, v in
             (("controller", "p_des"), ("controller", "v_reg"), ("actuator", "p"),
              ("actuator", "F_act"))] + ["reservoir.p_supply", "reservoir.m_used"],
}


def check_inputs():
    """Refuse early, in one line, when the FMUs or the systems are missing."""
    for fmu in UNITS:   # what `pneusim build` writes
        if not (FMU_DIR / f"{fmu}.fmu").is_file():
            raise PaperError(f"paper: {FMU_DIR / (fmu + '.fmu')} not found; build the FMUs "
                             f"first (make fmus, or pneusim build)")
    for path in list(SYSTEMS.values()):
        if not Path(path).is_file():
            raise PaperError(f"paper: system {path} not found")


def table_road_system(variant, csv):
    """examples/quarter_car_<variant>.ssd with its Road unit swapped for a Table of `csv`.

    The Table's outputs ``y[1]``, ``y[2]`` are the CSV's ``z_r``, ``v_r`` columns; the
    road's connections are re-pointed at them, the rest of the system is unchanged.
    """
    import cosim
    from cosim.system import Connector

    system = cosim.load(system_path(f"quarter_car_{variant}"))
    system.components.pop("road")
    new = system.add_component("road", FMU_DIR / "Table.fmu", parameters={"file": str(csv)})
    port = {"z_r": "y[1]", "v_r": "y[2]"}
    new.connectors = {y: Connector(y, "output", "Real") for y in port.values()}
    for conn in system.connections:
        if conn.start[0] == "road":
            conn.start = ("road", port[conn.start[1]])
    new.parameters["min_columns"] = columns_read(system, "road")
    return system


def frequency_runs(tables):
    """Figs 3-4: the multisine road through the passive and the LQR quarter car."""
    t = [i * STEP for i in range(int(round(MULTISINE.duration / STEP)) + 1)]
    z, v = MULTISINE.road(t)
    csv = write_table(tables / "multisine_road.csv", t, {"z_r": z, "v_r": v})
    rec = ["road.y[1]", "car.a_s", "tyre.defl_tyre", "tyre.contact"]
    return [Run(f"fr_{variant}", table_road_system(variant, csv), MULTISINE.duration, STEP,
                record=rec, rename={"road.y[1]": "road.z_r"},
                label=f"Figs 3-4: multisine road, {variant}")
            for variant in ("passive", "lqr")]


def replay_run(ev, tables):
    """The paper's method for one pressure figure: replay the LQR run's demand."""
    csv = tables / f"{ev.key}_replay.csv"

    def prepare(parent):
        write_table(csv, *table_from_run(parent, ev.car))

    return Run(f"{ev.key}_replay", str(SYSTEMS[ev.car]), ev.stop, STEP,
               params={TABLE_FILE: str(csv)}, record=_PRESSURE_REC[ev.car] + [
                   table_output(ev.car, c) for c in (QC_REPLAY if ev.car == "quarter" else HC_REPLAY)],
               label=f"Fig {ev.figure}: {ev.title}, demand replayed",
               after=f"{ev.key}_lqr", prepare=prepare)


def plan(out_dir, events=EVENTS, frequency=True, iso=True):
    """All runs of the report, dependencies included.

    Parameters
    ----------
    out_dir : Path
        Report directory (the input tables go to ``out_dir/tables``).
    events : sequence of scenarios.Event
        Pressure figures to run.
    frequency, iso : bool
        Include the Figs 3-4 runs and the ISO 8608 ride table.
    """
    tables = ensure_dir(Path(out_dir) / "tables")
    runs = frequency_runs(tables) if frequency else []
    for ev in events:
        runs += event_runs(ev)
        runs.append(replay_run(ev, tables))
    if iso:
        runs += iso_runs() + [air_run()]
    # Longest chain first (a run and the replay waiting for it), so that the two
    # workers finish together.
    chain = {r.name: r.stop for r in runs}
    for r in runs:
        if r.after is not None:
            chain[r.after] += r.stop
    return sorted(runs, key=lambda r: -chain[r.name])


def main(out_dir="out/paper", workers=2):
    """Co-simulate every scenario and write ``out_dir/report.md`` with its figures.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created).
    workers : int
        Parallel worker processes, at most 2.

    Returns
    -------
    Path
        The report file.
    """
    from .report import write_report

    t0 = time.perf_counter()
    check_inputs()
    # absolute: the runs hand file paths (replay tables) to FMUs, which resolve a
    # relative path against their own resources folder, not our working directory
    out = ensure_dir(Path(out_dir).resolve())
    runs = plan(out)
    print(f"paper: {len(runs)} co-simulations on {min(workers, 2)} worker processes", flush=True)
    results = run_all(runs, workers=workers)
    wall = time.perf_counter() - t0     # the report states this very number
    print(f"paper: {len(runs)} co-simulations done in {wall:.0f} s wall time", flush=True)
    path = write_report(out, results, MULTISINE, wall=wall, runs=runs)
    page = write_document(path, path.with_suffix(".html"))  # the same report, interactive
    print(f"paper: wrote {path}, its figures and {page.name} in "
          f"{time.perf_counter() - t0 - wall:.0f} s more", flush=True)
    air = {r.name: r for r in runs}.get("air_budget")
    if air is not None:   # the reservoir's declared results (cosim.guards), as the run ends
        print(f"paper: {air.label}:", flush=True)
        for name, r in results["air_budget"].get("_summary", {}).items():
            print(f"  {name} = {r['text']}  ({r['description']})", flush=True)
    return path

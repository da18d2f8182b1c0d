"""The paper's pressure experiment: a recorded force demand replayed into the air loop.

In the paper (§VI) the desired force of the simulated ideal-actuator run was turned into
a desired chamber pressure and tracked by the controller on the test rig, whose chamber
moved as the simulated suspension did. Here a ``Table`` unit plays the role of that
recording: it replays ``F_des`` (or ``F_r_des``/``F_l_des``) and the deflection and its
rate of the ideal-actuator run into controller + actuator + reservoir, open loop: the
achieved force does not act back on the vehicle.

The systems are written to examples/paper/replay_{quarter,half}_car.ssd by
:func:`write_systems`; the table file is set per run (``-p table.file=...`` on the
command line), its columns in the order of ``QC_REPLAY``/``HC_REPLAY``.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .scenarios import EXAMPLES, HC_REPLAY, HERE, QC_REPLAY

SYSTEMS = {"quarter": HERE / "replay_quarter_car.ssd", "half": HERE / "replay_half_car.ssd"}

#: Name of the Table unit's file parameter (docs/interfaces.md: a CSV, time first).
TABLE_FILE = "table.file"


def write_table(path, time, columns):
    """Write a replay CSV: a ``time`` column (s) first, then one column per signal.

    Parameters
    ----------
    path : str or Path
    time : array_like
        Strictly increasing sample times, s.
    columns : dict
        Column name -> samples (SI units), same length as `time`.

    Returns
    -------
    Path
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError(f"replay: {path}: time must be strictly increasing with >= 2 samples")
    cols = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    for k, v in cols.items():
        if v.shape != t.shape:
            raise ValueError(f"replay: {path}: column {k!r} has {v.size} samples, time has {t.size}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *cols])
        # repr() round-trips a float exactly, so the replay is the recording bit for bit.
        for i in range(t.size):
            w.writerow([repr(float(t[i]))] + [repr(float(v[i])) for v in cols.values()])
    return path


def table_from_run(results, car):
    """Replay columns from an ideal-actuator run's results.

    Parameters
    ----------
    results : dict
        Arrays of the run (``"time"`` and the recorded ``component.variable``).
    car : str
        ``"quarter"`` or ``"half"``.

    Returns
    -------
    (ndarray, dict)
        Time (s) and the replay columns (N, m, m/s).
    """
    spec = QC_REPLAY if car == "quarter" else HC_REPLAY
    return results["time"], {col: results[var] for col, var in spec.items()}


def table_output(car, column):
    """The Table unit's output carrying replay `column`: ``y[k]``, k = CSV column − 1.

    The Table FMU has fixed outputs ``y[1]`` .. ``y[8]`` (data columns in file order),
    so the replay columns are written in the order of ``QC_REPLAY``/``HC_REPLAY``.
    """
    spec = QC_REPLAY if car == "quarter" else HC_REPLAY
    return f"table.y[{list(spec).index(column) + 1}]"


def columns_read(system, table="table"):
    """The highest k of the ``<table>.y[k]`` that ``system``'s connections read: the
    Table's ``min_columns``, so that a file without one of them is refused."""
    return max((int(c.start[1][2:-1]) for c in system.connections
                if c.start[0] == table and c.start[1].startswith("y[")), default=0)


def _controller_pair(sys, car, side, fmu_dir, rate):
    """Add controller/actuator of one side, fed from the table and the reservoir."""
    sfx = "" if side is None else f"_{side}"
    c, a = f"controller{sfx}", f"actuator{sfx}"
    sys.add_component(c, f"{fmu_dir}/PressureController.fmu", rate=rate)
    sys.add_component(a, f"{fmu_dir}/PneumaticActuator.fmu", rate=rate)
    sys.connect(table_output(car, f"F{sfx}_des"), f"{c}.F_des")
    for var in ("defl", "defl_rate"):
        sys.connect(table_output(car, f"{var}{sfx}"), f"{c}.{var}")
        sys.connect(table_output(car, f"{var}{sfx}"), f"{a}.{var}")
    sys.connect(f"{a}.p", f"{c}.p")
    sys.connect(f"{c}.v_reg", f"{a}.v_reg")
    sys.connect("reservoir.p_supply", f"{c}.p_supply")
    sys.connect("reservoir.p_supply", f"{a}.p_supply")
    return a


def build_system(car, fmu_dir=None, rate=1):
    """The replay system of the quarter (one chamber) or half car (two), in memory.

    Parameters
    ----------
    car : str
        ``"quarter"`` or ``"half"``.
    fmu_dir : str or Path, optional
        FMU directory, default the project's build/fmus (absolute here; the .ssd
        writer makes it relative to the file).
    rate : str, int or Fraction
        Rate of controller and actuator relative to the base step; default 1 (the
        1 ms base step), as in examples/*_pneumatic.ssd, so the replay and the closed
        loop sample the control law alike (docs/physics.md §5).

    Returns
    -------
    cosim.system.System
    """
    from cosim.system import System

    fmu_dir = Path(fmu_dir) if fmu_dir else EXAMPLES.parent / "build" / "fmus"
    sys = System(f"replay_{car}_car", description=(
        "Paper's pressure experiment: recorded force demand and deflection replayed "
        "into pressure controller, pneumatic actuator and reservoir"))
    sys.step, sys.stop_time = 1e-3, 2.0
    table = sys.add_component("table", f"{fmu_dir}/Table.fmu")
    sides = (None,) if car == "quarter" else ("r", "l")
    # One chamber leaves the reservoir's second inlet unconnected: say it is zero.
    sys.add_component("reservoir", f"{fmu_dir}/Reservoir.fmu",
                      parameters={"m_dot_2": 0.0} if car == "quarter" else {})
    for i, side in enumerate(sides, start=1):
        act = _controller_pair(sys, car, side, fmu_dir, rate)
        sys.connect(f"{act}.m_dot", f"reservoir.m_dot_{i}")
    table.parameters["min_columns"] = columns_read(sys)   # a short file is refused
    return sys


def write_systems():
    """Write examples/paper/replay_{quarter,half}_car.ssd with ``cosim.ssp.write``."""
    from cosim import ssp

    return [ssp.write(build_system(car), path) for car, path in SYSTEMS.items()]

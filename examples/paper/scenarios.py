"""The report's scenarios: which system, which input, how long, what to record.

Every number and figure of the report comes from one of these runs. Inputs are chosen
to stay near the actuators' range, as the paper's figures do (quarter-car road
events of 10 mm, half-car lateral pulses of 0.3–0.4 m/s²), so that the pressure figures show
tracking rather than saturation; the lane change is the paper's (scaled by 1/10), and
there the half car's actuators saturate (docs/physics.md §3), which the report counts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .runner import Run

EXAMPLES = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent

#: Base communication step of every run, s. The controller–actuator pair needs 1 ms or
#: less (docs/physics.md §5: e(k+1) = (1 − C h) e(k), C = 400 1/s); the Wk weighting and
#: the 30 Hz top of Figs 3–4 are well resolved at 1 kHz.
STEP = 1e-3

#: Speed over the ISO 8608 roads, m/s (60 km/h).
ISO_SPEED = 60.0 / 3.6

_QC_REC = ["road.z_r", "road.v_r", "car.a_s", "car.z_s", "car.defl", "car.defl_rate",
           "tyre.F_tyre", "tyre.defl_tyre", "tyre.contact"]
_HC_REC = ["manoeuvre.a_y", "car.alpha_s", "car.alpha_u", "car.defl_r", "car.defl_l",
           "car.defl_rate_r", "car.defl_rate_l"]
_QC_PNEU = ["controller.p_des", "controller.v_reg", "actuator.p", "actuator.F_act",
            "actuator.m_dot", "reservoir.p_supply", "reservoir.m_used"]
_HC_PNEU = [f"{u}_{s}.{v}" for s in "rl" for u, v in
            (("controller", "p_des"), ("controller", "v_reg"), ("actuator", "p"),
             ("actuator", "F_act"))] + ["reservoir.p_supply", "reservoir.m_used"]

#: Columns of the replay tables: what the ideal-actuator run hands the pressure loop.
QC_REPLAY = {"F_des": "lqr.F_des", "defl": "car.defl", "defl_rate": "car.defl_rate"}
HC_REPLAY = {"F_r_des": "lqr.F_r_des", "F_l_des": "lqr.F_l_des",
             "defl_r": "car.defl_r", "defl_l": "car.defl_l",
             "defl_rate_r": "car.defl_rate_r", "defl_rate_l": "car.defl_rate_l"}


@dataclass(frozen=True)
class Event:
    """A pressure-figure input (Figs 8–13).

    Attributes
    ----------
    key : str
        Short name, e.g. ``"qc_step"``.
    figure : int
        The paper's figure number.
    title : str
        Caption text.
    car : str
        ``"quarter"`` or ``"half"``.
    params : dict
        Start values of the input unit (``road.*`` or ``manoeuvre.*``).
    stop : float
        Simulated time, s.
    """

    key: str
    figure: int
    title: str
    car: str
    params: dict = field(default_factory=dict)
    stop: float = 2.0


EVENTS = (
    Event("qc_impulse", 8, "impulse road input, quarter car", "quarter",
          {"road.kind": "impulse", "road.amplitude": 0.01, "road.width": 0.02,
           "road.t0": 0.2}, 1.0),
    Event("hc_impulse", 9, "lateral-acceleration impulse, half car", "half",
          {"manoeuvre.kind": "pulse", "manoeuvre.amplitude": 0.4,
           "manoeuvre.t0": 0.2, "manoeuvre.duration": 0.1}, 1.5),
    Event("qc_step", 10, "step road input, quarter car", "quarter",
          {"road.kind": "step", "road.amplitude": 0.01, "road.ramp": 0.01,
           "road.t0": 0.2}, 1.0),
    Event("qc_rect", 11, "rectangular road input, quarter car", "quarter",
          {"road.kind": "pulse", "road.amplitude": 0.01, "road.ramp": 0.01,
           "road.t0": 0.2, "road.duration": 0.4}, 1.2),
    Event("hc_rect", 12, "rectangular lateral-acceleration input, half car", "half",
          {"manoeuvre.kind": "pulse", "manoeuvre.amplitude": 0.3,
           "manoeuvre.t0": 0.2, "manoeuvre.duration": 1.0}, 2.5),
    Event("hc_dlc", 13, "double lane change, half car", "half",
          {"manoeuvre.kind": "dlc"}, 9.0),
)

#: ISO 8608 roads of the ride table and their simulated time, s (the first `ISO_SKIP`
#: seconds, the road's fade-in, are left out of the statistics).
ISO_CLASSES = ("B", "C")
ISO_STOP, ISO_SKIP = 10.0, 1.0

#: The passive half car in the lane change runs on until its body settles (its roll
#: mode, 0.27 Hz at 10 % damping, decays in ~24 s), s.
PASSIVE_DLC_STOP = 30.0

#: The air-budget run: the pneumatic quarter car on class C at 60 km/h, long enough for
#: the 90 L reservoir to fall below the chambers' bias pressure, s.
AIR_CLASS, AIR_STOP = "C", 30.0


def system_path(name):
    """Path of an example system, e.g. ``"quarter_car_lqr"`` -> examples/quarter_car_lqr.ssd."""
    return str(EXAMPLES / f"{name}.ssd")


def _records(car, variant):
    base = list(_QC_REC if car == "quarter" else _HC_REC)
    if variant == "lqr":
        base += ["lqr.F_des"] if car == "quarter" else ["lqr.F_r_des", "lqr.F_l_des"]
    if variant == "pneumatic":
        base += ["lqr.F_des"] if car == "quarter" else ["lqr.F_r_des", "lqr.F_l_des"]
        base += _QC_PNEU if car == "quarter" else _HC_PNEU
    return base


def vehicle_run(name, car, variant, params, stop, label):
    """A run of one of examples/{quarter,half}_car_{passive,lqr,pneumatic}.ssd."""
    return Run(name=name, system=system_path(f"{car}_car_{variant}"), stop=stop, step=STEP,
               params=dict(params), record=_records(car, variant), label=label)


def event_runs(ev):
    """The closed-loop runs of one pressure figure: ideal actuator and pneumatic.

    For the lane change the passive car runs too (Figs 5–6).
    """
    runs = [vehicle_run(f"{ev.key}_lqr", ev.car, "lqr", ev.params, ev.stop,
                        f"Fig {ev.figure}: {ev.title}, LQR ideal actuator"),
            vehicle_run(f"{ev.key}_pneumatic", ev.car, "pneumatic", ev.params, ev.stop,
                        f"Fig {ev.figure}: {ev.title}, LQR pneumatic")]
    if ev.key == "hc_dlc":
        runs.append(vehicle_run("hc_dlc_passive", "half", "passive", ev.params,
                                PASSIVE_DLC_STOP, "Figs 5-6: double lane change, passive"))
    return runs


def iso_params(cls):
    """Start values of an ISO 8608 road at 60 km/h from t = 0 (seed 1)."""
    return {"road.kind": "iso8608", "road.iso_class": cls, "road.speed": ISO_SPEED,
            "road.seed": 1, "road.t0": 0.0}


def air_run():
    """The air budget: the pneumatic quarter car on a class C road for AIR_STOP s."""
    return vehicle_run("air_budget", "quarter", "pneumatic", iso_params(AIR_CLASS), AIR_STOP,
                       f"Air budget: ISO 8608 class {AIR_CLASS}, pneumatic, {AIR_STOP:g} s")


def iso_runs():
    """Ride-table runs: passive / LQR / pneumatic on ISO 8608 class B and C at 60 km/h."""
    runs = []
    for cls in ISO_CLASSES:
        params = iso_params(cls)
        for variant in ("passive", "lqr", "pneumatic"):
            runs.append(vehicle_run(f"iso_{cls}_{variant}", "quarter", variant, params,
                                    ISO_STOP, f"Table: ISO 8608 class {cls}, {variant}"))
    return runs

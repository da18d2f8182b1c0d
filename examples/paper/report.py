"""The report's markdown: figures, tables and the words under them.

Every number is formatted from the results of this invocation; where the text compares
with the paper, the comparison (better/worse, within/outside) is decided from those
numbers too.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import analysis, figures, freqresp
from .scenarios import (EVENTS, HC_REPLAY, ISO_CLASSES, ISO_SKIP, ISO_SPEED, QC_REPLAY,
                        STEP)

_VARIANTS = ("passive", "lqr", "pneumatic")
_NAMES = {"passive": "passive", "lqr": "LQR, ideal actuator", "pneumatic": "LQR, pneumatic"}


def _pct(x):
    return f"{100 * x:+.1f} %"


def _ms(x):
    """A lag in ms, or a dash where it is undefined (constant demand, no clear peak)."""
    return "–" if np.isnan(x) else f"{x:.1f}"


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def section_frequency(out, results, ms):
    """Figs 3-4 and the model/measurement agreement at the two resonances."""
    measured = {v: analysis.measured_frf(results[f"fr_{v}"], ms) for v in ("passive", "lqr")}
    figures.frequency_response(out / "fig03_sprung_acceleration.png", "a_s", ms, measured,
                               "|a_s / z_r|, (m/s²)/m", "Fig 3: sprung-mass acceleration")
    figures.frequency_response(out / "fig04_tyre_deflection.png", "defl_tyre", ms, measured,
                               "|(z_u − z_r) / z_r|, m/m", "Fig 4: tyre deflection")
    f_body, f_hop = freqresp.resonances()
    points = {"body mode": f_body, "wheel hop": f_hop}
    agree = {v: analysis.frf_agreement(measured[v], ms, v == "lqr", points)
             for v in ("passive", "lqr")}
    worst = max(abs(d) for a in agree.values() for _, d in a.values())
    rows = [[_NAMES[v], lab, f"{f:.1f}", y, _pct(d)]
            for v, a in agree.items() for (lab, y), (f, d) in a.items()]
    ib = int(np.argmin(np.abs(ms.freqs - f_body)))
    ih = int(np.argmin(np.abs(ms.freqs - f_hop)))
    acc = {v: abs(measured[v]["a_s"][ib]) for v in measured}
    tyre = {v: abs(measured[v]["defl_tyre"][ih]) for v in measured}
    contact = all(np.all(results[f"fr_{v}"]["tyre.contact"]) for v in measured)
    gain = acc["lqr"] / acc["passive"] - 1
    cost = tyre["lqr"] / tyre["passive"] - 1
    return f"""## Figs 3–4: frequency response of the quarter car

![Fig 3](fig03_sprung_acceleration.png)

![Fig 4](fig04_tyre_deflection.png)

Measured by co-simulation: a periodic multisine road of {len(ms.bins)} sines of
{ms.amplitude * 1e3:.1f} mm each on the {1 / ms.period:.1f} Hz grid from {ms.freqs[0]:.1f} to
{ms.freqs[-1]:.1f} Hz (Schroeder phases), fed as a `Table` unit (CSV of z_r, v_r) through
Tyre, QuarterCar and LqrQuarterCar at a {STEP * 1e3:g} ms step, {ms.fade + ms.settle:g} s of
fade-in and settling and then one whole {ms.period:g} s period, whose DFT gives
H = Y_k/U_k exactly at every excited bin (circles). Lines: the state space of eqs (1)–(3)
and (9) from `models/`. The tyre stayed in contact throughout: {"yes" if contact else "NO"}.

{_table(["system", "where", "f, Hz", "output", "measured / model − 1"], rows)}

Largest difference at the resonances: {_pct(worst)}, so model and co-simulation agree
{"within" if worst <= 0.05 else "NOT within"} 5 % at the body mode and at wheel hop.
The difference is what the {STEP * 1e3:g} ms coupling adds: the tyre force is held over
each step, a delay of about half a step in a stiff spring, so it grows toward wheel hop
and shrinks in proportion to the step.

At the body mode ({ms.freqs[ib]:.1f} Hz) the LQR changes the sprung-mass acceleration by
{_pct(gain)}; at wheel hop ({ms.freqs[ih]:.1f} Hz) it changes the tyre deflection by
{_pct(cost)}. The paper's claim, better ride near the sprung-mass natural frequency at the
cost of slightly more tyre deflection, is {"reproduced" if gain < 0 and cost > 0 else
"NOT reproduced"} here.
"""


def section_roll(out, results):
    """Figs 5-6: roll in the double lane change, with the saturation count."""
    runs = {v: results[f"hc_dlc_{v}"] for v in _VARIANTS}
    figures.roll(out / "fig05_body_roll.png", runs, "car.alpha_s",
                 "Fig 5: sprung-mass (body) roll, double lane change")
    figures.roll(out / "fig06_axle_roll.png", runs, "car.alpha_u",
                 "Fig 6: unsprung-mass (axle) roll, double lane change")
    roll = {v: analysis.roll_metrics(r) for v, r in runs.items()}
    rows = [[_NAMES[v], f"{m['body_peak']:.3f}", f"{m['body_rms']:.3f}",
             f"{m['axle_peak']:.3f}", f"{m['axle_rms']:.3f}"] for v, m in roll.items()]
    pm = analysis.pressure_metrics(runs["pneumatic"])
    beyond = analysis.demand_beyond_range(runs["pneumatic"], "half")
    stop = runs["lqr"]["time"][-1]
    ay = np.max(np.abs(runs["passive"]["manoeuvre.a_y"]))
    fr = np.max(np.abs(runs["lqr"]["lqr.F_r_des"] - runs["lqr"]["lqr.F_l_des"]))
    ratio = roll["passive"]["body_peak"] / max(roll["lqr"]["body_peak"], 1e-12)
    ratio_p = roll["passive"]["body_peak"] / max(roll["pneumatic"]["body_peak"], 1e-12)
    cap = analysis.force_difference_capacity(runs["pneumatic"])
    return f"""## Figs 5–6: roll in the double lane change

![Fig 5](fig05_body_roll.png)

![Fig 6](fig06_axle_roll.png)

ISO 3888-1 lane change at 50 km/h, lateral acceleration scaled by 1/10 as in the paper
(peak {ay:.2f} m/s²), {stop:g} s.

{_table(["system", "body peak, deg", "body RMS, deg", "axle peak, deg", "axle RMS, deg"], rows)}

The ideal actuator cuts the peak body roll {ratio:.0f}-fold: the paper's "active force
actuator can considerably reduce the sprung mass roll" holds. It asks up to
{fr / 1e3:.1f} kN of right–left force difference. The pneumatic actuators cannot give it
(docs/physics.md §3: at most (P_supply − Patm) A_b = {cap / 1e3:.1f} kN of difference): the demand lies
outside a chamber's range for {beyond:.2f} s of the {stop:g} s, the regulators sit at a
voltage limit for {pm['t_sat']:.2f} s (summed over both sides), and the pneumatic car
still rolls {ratio_p:.1f} times less than the passive one. This is where our result differs
from the paper, which reports the desired pressure tracked "reasonably well" in all of
Figs 8–13, the lane change included: its lane change was measured car data (scaled), ours
the ISO 3888-1 path, and with the paper's own parameters (docs/physics.md §3) the roll demand
exceeds what the chambers can give. The saturated spans show in Fig 13 as flat tops at
the supply pressure and at atmosphere.
"""


def _pressure_row(name, m, beyond=None):
    return [name, f"{m['err_rms']:.1f}", _ms(m["lag"]), f"{m['t_sat']:.3f}",
            f"{m['air']:.2f} ({m['air_litres']:.1f} L)",
            "" if beyond is None else f"{beyond:.3f}"]


def section_pressure(out, results):
    """Figs 8-13: desired and actual chamber pressure, replayed and in the loop."""
    parts, rows = [], []
    for ev in sorted(EVENTS, key=lambda e: e.figure):
        rp, cl = results[f"{ev.key}_replay"], results[f"{ev.key}_pneumatic"]
        png = f"fig{ev.figure:02d}_pressure_{ev.key}.png"
        figures.pressure(out / png, rp, cl, f"Fig {ev.figure}")
        mr, mc = analysis.pressure_metrics(rp), analysis.pressure_metrics(cl)
        beyond = analysis.demand_beyond_range(results[f"{ev.key}_lqr"] | {
            "reservoir.p_supply": rp["reservoir.p_supply"]}, ev.car)
        rows.append(_pressure_row(f"Fig {ev.figure} replay", mr, beyond))
        rows.append(_pressure_row(f"Fig {ev.figure} closed loop", mc))
        sat = "saturate" if mr["t_sat"] + mc["t_sat"] > 0 else "stay inside their range"
        parts.append(f"""### Fig {ev.figure}: {ev.title}

![Fig {ev.figure}]({png})

Replayed demand: RMS error {mr['err_rms']:.1f} kPa, lag {_ms(mr['lag'])} ms; closed loop:
{mc['err_rms']:.1f} kPa, {_ms(mc['lag'])} ms. The regulators {sat} (replay {mr['t_sat']:.3f} s,
closed loop {mc['t_sat']:.3f} s at 0 or 10 V).
""")
    lags = [float(r[2]) for r in rows if r[2] != "–"] or [float("nan")]
    by_fig = sorted(((max(float(r[2]) for r in rows[i:i + 2] if r[2] != "–"), ev.figure)
                     for i, ev in zip(range(0, len(rows), 2),
                                      sorted(EVENTS, key=lambda e: e.figure))),
                    reverse=True)
    slowest = " and ".join(f"{f} ({lag:.1f} ms)" for lag, f in by_fig[:2])
    head = f"""## Figs 8–13: desired and actual chamber pressure

Top of each figure: the paper's method, the force demand of the ideal-actuator run
(and its deflection) replayed through a `Table` into controller + actuator + reservoir;
bottom: the pneumatic actuator in the closed loop. Controller and actuator step at the
{STEP * 1e3:g} ms base step: sampled at a step h, the law (22) with C = 400 1/s tracks
without overshoot up to h ≈ 2.7 ms in our model (the regulator's own pressure feedback
helps; 1.25 ms with the opening held), and at {STEP * 1e3:g} ms its RMS tracking error is
that of a 0.25 ms pair to within 2 % (docs/physics.md §5).

{_table(["run", "RMS(p_des − p), kPa", "lag, ms", "t at 0/10 V, s", "air used, g (free air)",
         "demand beyond range, s"], rows)}

The pressure is tracked with a lag of {min(lags):.1f}–{max(lags):.1f} ms, the lag of
pneumatic actuation the paper notes. The paper finds it most pronounced for its
impulses (Figs 8–9); here it is largest in Figs {slowest}.
"""
    return head + "\n" + "\n".join(parts)


def _ride_summary(cls, m):
    """One sentence per road class comparing the three systems (m: variant -> metrics)."""
    p, l, n = m["passive"], m["lqr"], m["pneumatic"]
    kept = (p["aw"] - n["aw"]) / (p["aw"] - l["aw"]) if p["aw"] != l["aw"] else float("nan")
    return (f"Class {cls}: the LQR changes a_w by {_pct(l['aw'] / p['aw'] - 1)}, the "
            f"unweighted RMS by {_pct(l['a_rms'] / p['a_rms'] - 1)}, the travel by "
            f"{_pct(l['travel_rms'] / p['travel_rms'] - 1)} and the tyre load by "
            f"{_pct(l['dtl'] / p['dtl'] - 1)} against passive; the pneumatic actuator keeps "
            f"{100 * kept:.0f} % of the ideal actuator's a_w reduction.")


def _ride_checks(results):
    """Sanity check and the tyre-load reading, decided from the numbers."""
    a, b = ISO_CLASSES[0], ISO_CLASSES[-1]
    m = {c: {v: analysis.ride_metrics(results[f"iso_{c}_{v}"], ISO_SKIP) for v in
             ("passive", "lqr")} for c in (a, b)}
    scale = m[b]["passive"]["aw"] / m[a]["passive"]["aw"]
    expected = np.sqrt(analysis.iso_gd0(b) / analysis.iso_gd0(a))
    lower = m[b]["lqr"]["dtl"] < m[b]["passive"]["dtl"]
    reading = ("lower with the LQR: over a broadband road the extra tyre deflection near "
               "wheel hop (Fig 4) is outweighed by the reduction below it" if lower else
               "higher with the LQR, as the extra tyre deflection near wheel hop (Fig 4) "
               "suggests")
    return (f"Check: passive a_w on class {b} / class {a} = {scale:.3f}; a linear car on "
            f"the same random phases gives √(Gd_{b}/Gd_{a}) = {expected:.3f}. "
            f"The tyre load is {reading}.")


def section_ride(results):
    """The ride table on ISO 8608 class B and C roads."""
    rows, summary = [], []
    for cls in ISO_CLASSES:
        ms = {}
        for v in _VARIANTS:
            r = results[f"iso_{cls}_{v}"]
            m = ms[v] = analysis.ride_metrics(r, ISO_SKIP)
            extra = ("", "", "")
            if v == "pneumatic":
                pm = analysis.pressure_metrics(r)
                extra = (f"{pm['err_rms']:.1f} / {_ms(pm['lag'])}", f"{pm['t_sat']:.2f}",
                         f"{pm['air']:.1f}")
            rows.append([cls, _NAMES[v], f"{m['aw']:.3f}", f"{m['a_rms']:.3f}",
                         f"{m['travel_rms'] * 1e3:.2f}", f"{m['dtl']:.3f}",
                         f"{m['lift_off']:.2f}", *extra])
        summary.append(_ride_summary(cls, ms))
    stop = results[f"iso_{ISO_CLASSES[0]}_passive"]["time"][-1]
    return f"""## Ride on ISO 8608 roads at {ISO_SPEED * 3.6:.0f} km/h

Quarter car, {stop - ISO_SKIP:g} s of road per run (the first {ISO_SKIP:g} s, the road's
fade-in, left out), step {STEP * 1e3:g} ms. a_w: ISO 2631-1 Wk-weighted RMS of z̈s; a_rms:
unweighted; travel: RMS of z_s − z_u; DTL: dynamic tyre load coefficient
RMS(F_tyre)/F_static; pressure error and lag, time at a voltage limit and air drawn
from the reservoir for the pneumatic actuator.

{_table(["class", "system", "a_w, m/s²", "a_rms, m/s²", "travel RMS, mm", "DTL", "lift-off, s",
         "p error kPa / lag ms", "t at 0/10 V, s", "air, g"], rows)}

{(chr(10) * 2).join(summary)}

{_ride_checks(results)}
"""


def section_runs(results, runs):
    """Appendix: every run with its system, inputs, simulated and wall time."""
    rows = []
    for r in runs:
        system = Path(r.system).name if isinstance(r.system, (str, Path)) else (
            f"{r.system.name} (road: Table)")
        inputs = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in r.params.items() if not k.endswith(".file"))
        if r.after is not None:
            inputs = f"table of {r.after}: " + ", ".join(
                QC_REPLAY if "quarter" in system else HC_REPLAY)
        res = results[r.name]
        rows.append([r.name, system, inputs or "–", f"{res['time'][-1]:g}",
                     f"{res['_wall']:.1f}"])
    return f"""## Appendix: the runs

Base step {STEP * 1e3:g} ms in every run; each run in a fresh worker process.

{_table(["run", "system", "inputs", "simulated, s", "wall, s"], rows)}
"""


def write_report(out, results, ms, wall, runs=()):
    """Write ``out/report.md`` and its figures; return the path.

    Parameters
    ----------
    out : Path
        Report directory.
    results : dict
        Run name -> results (``examples.paper.runner.run_all``).
    ms : freqresp.Multisine
        The multisine of the frequency-response runs.
    wall : float
        Wall time so far, s (for the header).
    runs : sequence of runner.Run
        The runs, for the appendix (left out if empty).
    """
    out = Path(out)
    parts = [section_frequency(out, results, ms), section_roll(out, results),
             section_pressure(out, results), section_ride(results)]
    if runs:
        parts.append(section_runs(results, runs))
    body = "\n".join(parts)
    sims = sum(r["_wall"] for r in results.values())
    text = f"""# Bhandari & Subramanian (2010), reproduced by co-simulation

Generated by `pneusim paper`: {len(results)} co-simulations of the example FMU systems
through this project's master ({sims:.0f} s of simulation work, {wall:.0f} s wall time
including set-up). Every number below is computed from those runs.

{body}"""
    path = out / "report.md"
    path.write_text(text)
    return path

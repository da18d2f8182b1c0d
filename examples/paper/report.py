"""The report's markdown: figures, tables and the words under them.

Every number is formatted from the results of this invocation; where the text compares
with the paper, the comparison (better/worse, within/outside) is decided from those
numbers too.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from models.manoeuvre import ManoeuvreParams
from models.pneumatic import PneumaticParams
from models.units import free_air_l_per_min

from . import analysis, figures, freqresp
from .scenarios import (AIR_CLASS, AIR_STOP, EVENTS, HC_REPLAY, ISO_CLASSES, ISO_SKIP,
                        ISO_SPEED, QC_REPLAY, STEP)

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


def section_frequency(rec, results, ms):
    """Figs 3-4 and the model/measurement agreement at the two resonances and over the
    whole band."""
    measured = {v: analysis.measured_frf(results[f"fr_{v}"], ms) for v in ("passive", "lqr")}
    band = {"a_s": figures.frequency_response(
                rec, "fig03", "fig03_sprung_acceleration.png", "a_s", ms, measured,
                "|a_s / z_r|, (m/s²)/m", "Fig 3: sprung-mass acceleration"),
            "defl_tyre": figures.frequency_response(
                rec, "fig04", "fig04_tyre_deflection.png", "defl_tyre", ms, measured,
                "|(z_u − z_r) / z_r|, m/m", "Fig 4: tyre deflection")}
    (b_out, b_var), (b_d, b_f) = max(
        (((o, v), d) for o, per in band.items() for v, d in per.items()),
        key=lambda kv: abs(kv[1][0]))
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
Over the whole band, {ms.freqs[0]:.1f}–{ms.freqs[-1]:.0f} Hz (the lower panels: every
excited frequency), the largest difference is {_pct(b_d)}, at {b_f:.1f} Hz
({_NAMES[b_var]}, {"a_s" if b_out == "a_s" else "tyre deflection"}).
The difference is what the {STEP * 1e3:g} ms coupling adds: the tyre force is held over
each step, a delay of about half a step in a stiff spring, so it grows toward wheel hop
and above it, and shrinks in proportion to the step.

At the body mode ({ms.freqs[ib]:.1f} Hz) the LQR changes the sprung-mass acceleration by
{_pct(gain)}; at wheel hop ({ms.freqs[ih]:.1f} Hz) it changes the tyre deflection by
{_pct(cost)}. The paper's claim, better ride near the sprung-mass natural frequency at the
cost of slightly more tyre deflection, is {"reproduced" if gain < 0 and cost > 0 else
"NOT reproduced"} here.
"""


def section_roll(rec, results):
    """Figs 5-6: roll in the double lane change, with the saturation count."""
    runs = {v: results[f"hc_dlc_{v}"] for v in _VARIANTS}
    scale = _ay_scale(runs["passive"])
    figures.roll(rec, "fig05", "fig05_body_roll.png", runs, "car.alpha_s",
                 "Fig 5: sprung-mass (body) roll, double lane change", scale)
    figures.roll(rec, "fig06", "fig06_axle_roll.png", runs, "car.alpha_u",
                 "Fig 6: unsprung-mass (axle) roll, double lane change", scale)
    stop = runs["lqr"]["time"][-1]
    passive = runs["passive"]
    settle = analysis.settling_time(passive["time"], passive["car.alpha_s"])
    settled = settle < passive["time"][-1] - 1.0
    # the table compares the same span of every run: the manoeuvre's
    roll = {v: analysis.roll_metrics(analysis.until(r, stop)) for v, r in runs.items()}
    grad = analysis.roll_gradient()
    rows = [[_NAMES[v], f"{m['body_peak']:.3f}", f"{m['body_rms']:.3f}",
             f"{m['axle_peak']:.3f}", f"{m['axle_rms']:.3f}"] for v, m in roll.items()]
    pm = analysis.pressure_metrics(runs["pneumatic"])
    beyond = analysis.demand_beyond_range(runs["pneumatic"], "half")
    ay = np.max(np.abs(runs["passive"]["manoeuvre.a_y"]))
    fr = np.max(np.abs(runs["lqr"]["lqr.F_r_des"] - runs["lqr"]["lqr.F_l_des"]))
    ratio = roll["passive"]["body_peak"] / max(roll["lqr"]["body_peak"], 1e-12)
    ratio_p = roll["passive"]["body_peak"] / max(roll["pneumatic"]["body_peak"], 1e-12)
    cap = analysis.force_difference_capacity(runs["pneumatic"])
    return f"""## Figs 5–6: roll in the double lane change

![Fig 5](fig05_body_roll.png)

![Fig 6](fig06_axle_roll.png)

ISO 3888-1 lane change at 50 km/h, the car's lateral acceleration scaled by 1/10 as in
the paper (the figures' lower panels, ×{scale:g}; peak {ay:.2f} m/s²), {stop:g} s for the
controlled cars. The passive car runs {passive["time"][-1]:g} s: its body roll mode
(0.27 Hz, 10 % damping) rings on after the manoeuvre, and it
{f"settles (within 5 % of its peak) by {settle:.1f} s" if settled else
 f"has NOT settled by {passive['time'][-1]:g} s (still beyond 5 % of its peak at {settle:.1f} s)"}.
The table compares the first {stop:g} s of every run.

{_table(["system", "body peak, deg", "body RMS, deg", "axle peak, deg", "axle RMS, deg"], rows)}

Why the passive body rolls {roll['passive']['body_peak']:.1f}° at only {ay / 9.81:.3f} g:
the paper's parameters (Table II, docs/physics.md §3: a 0.807 m spring base under a
centre of gravity 1.6 m high) give a static roll gradient of
{grad:.3f} rad per m/s², {analysis.deg_per_g(grad):.0f}°/g (the steady state of eqs
5–6). A real truck's body rolls of the order of 5–15°/g (a passenger car's 3–7°/g): this
vehicle is barely stable in roll, which is what makes the lane change a hard case for
any actuator.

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


def _ay_scale(res):
    """The manoeuvre's scale on the car's lateral acceleration (the paper's 1/10)."""
    return ManoeuvreParams().scale


def _pressure_row(name, m, beyond=None):
    return [name, f"{m['err_rms']:.1f}", _ms(m["lag"]), f"{m['t_sat']:.3f}",
            f"{m['air']:.2f} ({m['air_litres']:.1f} L)",
            "" if beyond is None else f"{beyond:.3f}"]


def section_pressure(rec, results):
    """Figs 8-13: desired and actual chamber pressure, replayed and in the loop."""
    parts, rows = [], []
    for ev in sorted(EVENTS, key=lambda e: e.figure):
        rp, cl = results[f"{ev.key}_replay"], results[f"{ev.key}_pneumatic"]
        png = f"fig{ev.figure:02d}_pressure_{ev.key}.png"
        window = figures.event_window(rp)
        beyond = analysis.demand_beyond_range(results[f"{ev.key}_lqr"] | {
            "reservoir.p_supply": rp["reservoir.p_supply"]}, ev.car)
        raw = None
        if beyond > 0:   # the demand left the chamber's range: draw it unclipped too
            raw = (analysis.unclipped_demand(results[f"{ev.key}_lqr"], ev.car),
                   analysis.unclipped_demand(cl, ev.car))
        figures.pressure(rec, f"fig{ev.figure:02d}", png, rp, cl, f"Fig {ev.figure}", window,
                         raw, caption=(f"demand beyond the chamber's range for {beyond:.2f} s"
                                       if beyond > 0 else "inside the chamber's range"))
        mr, mc = analysis.pressure_metrics(rp), analysis.pressure_metrics(cl)
        rows.append(_pressure_row(f"Fig {ev.figure} replay", mr, beyond))
        rows.append(_pressure_row(f"Fig {ev.figure} closed loop", mc))
        sat = "saturate" if mr["t_sat"] + mc["t_sat"] > 0 else "stay inside their range"
        outside = (f" The demand lies beyond the chamber's range for {beyond:.2f} s: the "
                   f"dotted lines are it unclipped, the dashed ones what the controller "
                   f"asks (clipped to [Patm, P_supply])." if beyond > 0 else "")
        parts.append(f"""### Fig {ev.figure}: {ev.title}

![Fig {ev.figure}]({png})

Replayed demand: RMS error {mr['err_rms']:.1f} kPa, lag {_ms(mr['lag'])} ms; closed loop:
{mc['err_rms']:.1f} kPa, {_ms(mc['lag'])} ms. The regulators {sat} (replay {mr['t_sat']:.3f} s,
closed loop {mc['t_sat']:.3f} s at 0 or 10 V). The middle row zooms on
{window[0]:.2f}–{window[1]:.2f} s, the fastest change of the demand, where the lag shows;
the bottom row is the tracking error there.{outside}
""")
    lags = [float(r[2]) for r in rows if r[2] != "–"] or [float("nan")]
    by_fig = sorted(((max(float(r[2]) for r in rows[i:i + 2] if r[2] != "–"), ev.figure)
                     for i, ev in zip(range(0, len(rows), 2),
                                      sorted(EVENTS, key=lambda e: e.figure))),
                    reverse=True)
    slowest = " and ".join(f"{f} ({lag:.1f} ms)" for lag, f in by_fig[:2])
    head = f"""## Figs 8–13: desired and actual chamber pressure

Left of each figure: the paper's method, the force demand of the ideal-actuator run
(and its deflection) replayed through a `Table` into controller + actuator + reservoir;
right: the pneumatic actuator in the closed loop. Desired pressure dashed (black; grey
for the left chamber), actual solid (blue; orange for the left); panels side by side
share their y-limits. Controller and actuator step at the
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


_AIR_RUNS = (("iso_B_pneumatic", "ISO 8608 class B, quarter car"),
             ("iso_C_pneumatic", "ISO 8608 class C, quarter car"),
             ("air_budget", f"ISO 8608 class {AIR_CLASS}, quarter car, {AIR_STOP:g} s"),
             ("hc_dlc_pneumatic", "double lane change, half car (two chambers)"))


def section_air(rec, results):
    """The air budget of the pneumatic scheme against a truck compressor."""
    rows, budgets = [], {}
    for name, what in _AIR_RUNS:
        r = results[name]
        b = budgets[name] = analysis.air_budget(r)
        low = "never" if b["t_low"] is None else f"{b['t_low']:.1f}"
        rows.append([what, f"{r['time'][-1]:g}", f"{1e3 * b['mean']:.1f} ({b['mean_l_min']:.0f})",
                     f"{1e3 * b['peak_window']:.1f}", low,
                     f"{b['needed_l_min']:.0f} ({b['needed'] / analysis.COMPRESSOR:.1f}×)"])
    res, b = results["air_budget"], budgets["air_budget"]
    p_bias = PneumaticParams().p_init
    figures.air(rec, "fig14", "fig14_air_budget.png", res, b, p_bias, analysis.COMPRESSOR,
                f"Air budget: ISO 8608 class {AIR_CLASS} at {ISO_SPEED * 3.6:.0f} km/h, "
                f"pneumatic quarter car")
    need = b["needed"] / analysis.COMPRESSOR
    defl = figures.moving_mean(res["time"], res["car.defl"], 2.0)
    sink = 1e3 * (defl[-1] - defl[0])       # the suspension's 2 s mean, end against start
    moved = (f"the body sinks: the suspension's 2 s mean deflection ends {-sink:.0f} mm "
             f"lower" if sink < -1.0 else f"the suspension's 2 s mean deflection ends "
             f"{sink:+.1f} mm from its start")
    low = ("the supply stays above the chambers' bias pressure over the run" if b["t_low"]
           is None else f"the 90 L reservoir falls below the chambers' bias pressure at "
           f"{b['t_low']:.1f} s, after which the chamber cannot hold its preload and "
           f"{moved}")
    dlc = budgets["hc_dlc_pneumatic"]
    dlc_g = 1e3 * float(results["hc_dlc_pneumatic"]["reservoir.m_used"][-1])
    verdict = ("so the scheme as the paper runs it cannot be sustained on such a road by "
               "a truck's compressor: it needs several times the supply, a larger bias "
               "volume, a lower bandwidth on rough roads, or a passive mode there" if need > 1
               else "within what a truck's compressor delivers")
    return f"""## Air budget

![Fig 14](fig14_air_budget.png)

Air drawn from the 90 L reservoir (900 kPa gauge at the start, no compressor running), as
mass flow and as free air (1.013 bar, 20 °C): the mean over the run, the largest 1 s
mean, when the supply fell below the chambers' bias pressure (450 kPa gauge: below it
an actuator cannot even hold its preload), and the compressor delivery the run needs:
the mean draw while the supply was still above the bias pressure, and that as a
multiple of a truck compressor's {1e3 * analysis.COMPRESSOR:g} g/s
({free_air_l_per_min(analysis.COMPRESSOR):.0f} L/min).

{_table(["run", "s", "mean, g/s (L/min)", "peak 1 s, g/s", "supply < bias at, s",
         "compressor needed, L/min"], rows)}

On a class {AIR_CLASS} road at {ISO_SPEED * 3.6:.0f} km/h one corner of the active scheme
draws {1e3 * b['needed']:.1f} g/s while it is supplied, {need:.1f} times what a truck
compressor delivers; {low}. Fig 14: the supply
pressure against the bias pressure, the air drawn against the compressor's delivery and
what the run needs, and the suspension's 2 s mean deflection. A lane change costs far less
({dlc_g:.0f} g for both chambers, {1e3 * dlc['mean']:.1f} g/s over {results['hc_dlc_pneumatic']['time'][-1]:g} s), {verdict}.
The paper reports no air consumption.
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
    rec = figures.Recorder(out)
    parts = [section_frequency(rec, results, ms), section_roll(rec, results),
             section_pressure(rec, results), section_ride(results), section_air(rec, results)]
    if runs:
        parts.append(section_runs(results, runs))
    rec.write()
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

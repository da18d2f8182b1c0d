"""The markdown report of a benchmark run (``out/bench/results.md``)."""
from __future__ import annotations

TARGET_MINIMAL = 1.25   # our master within 1.25x of the minimal fmpy loop
TARGET_TOOLS = 5.0      # at least 5x faster than libcosim and ecos
TARGET_RTF = 10.0       # quarter-car pneumatic at least 10x faster than real time


def _s(x, digits=3):
    return "–" if x is None else f"{x:.{digits}g}"


def _ms(x):
    return "–" if x is None else f"{x * 1e3:.1f}"


def _us(x):
    return "–" if x is None else f"{x * 1e6:.1f}"


def table(header, rows):
    """A markdown table from a header tuple and rows of cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def examples_section(rows):
    body = []
    for r in rows:
        if "error" in r:
            body.append((r["system"], "failed: " + r["error"], *["–"] * 9))
            continue
        body.append((r["system"], r["n"], _s(r["process_wall"]), _s(r["stop"] / r["process_wall"]),
                     _s(r["stepping"]), _s(r.get("stepping_cpu")), _s(r["stop"] / r["stepping"]),
                     f"{100 * r['master_share']:.0f} %",
                     _us(r["stepping"] / r["steps"]), f"{r['fmi_step_calls'] / r['steps']:.0f}",
                     r.get("inner_loop", "?")))
    stop = next((r["stop"] for r in rows if "stop" in r), "?")
    return (f"## 1. Example systems, {stop} s simulated, our master\n\n"
            "Wall = whole process (start-up, FMU loading, run); stepping = first to last "
            "communication point; both from runs as a user makes them. Master share = "
            "stepping time outside the FMI calls, from instrumented runs in the same rounds "
            "(the C loop reads the clock around each call, about 40 ns counted as master; the "
            "Python loop's timing slaves about 1 µs: an upper bound either way).\n\n"
            + table(("system", "n", "wall s", "RTF (process)", "stepping s", "stepping CPU s",
                     "RTF (stepping)", "master share", "µs / step", "FMI calls / step",
                     "inner loop"), body))


def _failures(rows, key):
    """Footnotes for rows that have a median but also a failed run."""
    notes = [f"- {r[key]}: a run failed: `{r['error']}`" for r in rows
             if r.get("error") and r.get("process_wall")]
    return ("\n\n" + "\n".join(notes)) if notes else ""


def tools_section(res, minimal_key="minimal fmpy loop", ours="our master (cosim.simulate)"):
    rows = res["rows"]
    by = {r["tool"]: r for r in rows if r.get("process_wall")}
    base = by.get(ours)
    body = []
    for r in rows:
        if not r.get("process_wall"):
            body.append((r["tool"], "–", "failed: " + str(r.get("error")), *["–"] * 6))
            continue
        ratio = r["process_wall"] / base["process_wall"] if base else None
        steps = r.get("fmu_steps_per_s")
        per = (r["loop"] or r["process_wall"]) / (steps * r["stop"]) if steps else None
        body.append((r["tool"], r["n"], _s(r["process_wall"]), _s(r["process_cpu"]),
                     _s(r["loop"]), _s(r["stop"] / r["process_wall"]), _s(ratio),
                     f"{steps:.0f}" if steps else "–", _us(per)))
    return (f"## 2. Exported quarter-car pneumatic system (`{res['ssp']}`), whole processes\n\n"
            "Every tool runs the same .ssp (same FMUs, libpython shim inside), "
            f"{rows[0].get('stop', '?')} s simulated at the SSD's base step "
            f"({_s(res.get('osp_base_step', 1e-3) * 1e3)} ms; every unit at that step). Ratio = tool wall / our master's wall "
            "(> 1: we are faster). Loop = the tool's own stepping time where it reports one. "
            "FMU steps/s = fmi2DoStep calls per simulated second (ecos ignores the step-size "
            "hints and steps every unit at the base step); µs / FMU step = loop time (else "
            "wall) per FMU step.\n\n"
            + table(("tool", "n", "wall s", "CPU s", "loop s", "RTF (process)",
                     "wall / ours", "FMU steps / s", "µs / FMU step"), body)
            + _failures(rows, "tool"))


def monolithic_section(rows):
    body = []
    for r in rows:
        if "error" in r:
            body.append((r["mode"], "failed: " + str(r["error"]), "–", "–", "–"))
            continue
        label = {"ode": "one ODE, scipy solve_ivp (LSODA)",
                 "stepped": "models stepped at the co-sim steps, no FMI"}[r["mode"]]
        body.append((label, r["n"], _s(r["process_wall"]), _s(r["run"]), _s(r.get("price"))))
    cosim = next((r.get("cosim_stepping") for r in rows if r.get("cosim_stepping")), None)
    return ("## 3. Monolithic model of the same physics (no FMI), same simulated time\n\n"
            "Price = the co-simulation's stepping time (our master on "
            f"quarter_car_pneumatic, run in the same rounds: {_s(cosim)} s) / this run's "
            "time.\n\n"
            + table(("variant", "n", "wall s", "run s", "price of co-simulation ×"), body))


def scaling_section(res):
    body = []
    for r in res["rows"]:
        if "error" in r:
            body.append((r["N"], "failed: " + r["error"], *["–"] * 5))
            continue
        body.append((r["N"], r["n"], _s(r["stepping"]), _s(r["stepping_cpu"]),
                     _us(r["per_car_step"]), _us(r["per_car_step_wall"]),
                     f"{100 * r['vs_median']:+.0f} %"))
    verdict = "yes" if res["within_25"] else "no"
    fit = res.get("fit")
    fit_text = (f" Least squares over N, CPU per base step = a + b·N: b = {_us(fit['per_car_step'])} µs "
                f"per car, a = {_us(fit['fixed_per_step'])} µs per step for what does not grow "
                "with N (clock loop, sampling); an a of the order of the run-to-run noise "
                "(± 10 µs per car × N) may come out negative."
                if fit else "")
    return (f"## 4. Scaling: N independent `{res['base']}` cars in one system, "
            f"{res['rows'][0].get('stop', '?')} s simulated\n\n"
            "Cost per car per base step = the worker's CPU time over the stepping phase / "
            "(N × steps), uninstrumented; all N run in each round. The ±25 % check is on the "
            "CPU cost against its median over N.\n\n"
            + table(("N", "n", "stepping wall s", "stepping CPU s", "CPU µs / car / step",
                     "wall µs / car / step", "vs median over N"), body)
            + f"\n\nWithin ±25 % across N: **{verdict}**.{fit_text}")


def targets_section(ex_rows, tools_res):
    by = {r["tool"]: r for r in tools_res["rows"] if r.get("process_wall")}
    ours = by.get("our master (cosim.simulate)")
    lines = ["## Targets", ""]

    def verdict(ok):
        return "**met**" if ok else "**not met**"
    mini = by.get("minimal fmpy loop")
    if ours and mini:
        q = ours["process_wall"] / mini["process_wall"]
        ql = (ours["loop"] / mini["loop"]) if ours.get("loop") and mini.get("loop") else None
        lines.append(f"- Our master within {TARGET_MINIMAL}× of the minimal fmpy loop: "
                     f"{q:.2f}× whole process, {_s(ql)}× stepping only: "
                     f"{verdict(q <= TARGET_MINIMAL)}")
    for name in by:
        if name.startswith(("libcosim", "ecos")) and ours:
            q = by[name]["process_wall"] / ours["process_wall"]
            lines.append(f"- ≥ {TARGET_TOOLS:g}× faster than {name}: {q:.2f}×: "
                         f"{verdict(q >= TARGET_TOOLS)}")
    qcp = next((r for r in ex_rows if r.get("system") == "quarter_car_pneumatic"
                and "process_wall" in r), None)
    if qcp:   # the example over section 1's 20 s, as a user runs it
        rtf = qcp["stop"] / qcp["process_wall"]
        also = (f" (the exported .ssp of section 2 over {ours['stop']:g} s, where start-up "
                f"weighs twice as much: {ours['stop'] / ours['process_wall']:.2f}×)"
                if ours else "")
        lines.append(f"- Quarter-car pneumatic ≥ {TARGET_RTF:g}× faster than real time, whole "
                     f"process: {rtf:.2f}× over {qcp['stop']:g} s{also}: "
                     f"{verdict(rtf >= TARGET_RTF)}")
    return "\n".join(lines)


def profile_section(prof):
    if not prof or "error" in prof:
        return "## Profile\n\nfailed: " + str((prof or {}).get("error"))
    layers = table(("layer", "self s", "share"),
                   [(k, _s(v), f"{100 * v / prof['total']:.0f} %") for k, v in prof["layers"].items()])
    top = table(("function", "calls", "self s", "cumulative s"),
                [(f"`{r['function']}`", r["calls"], _s(r["self"]), _s(r["cumulative"]))
                 for r in prof["top"][:15]])
    micro = table(("operation", "µs per call (or count)"),
                  [(k, f"{v:.2g}" if "sub-steps per" in k else _us(v))
                   for k, v in prof["micro"].items()])
    return (f"## Profile: quarter_car_pneumatic, {prof.get('stop', '?')} s simulated, cProfile "
            "of the stepping phase\n\n"
            f"Self time by layer over the stepping phase (total {prof['total']:.2f} s under "
            "the profiler, which inflates layers of many small Python calls):\n\n" + layers + "\n\nTop functions by self time:\n\n" + top
            + "\n\nMicro-timings without the profiler (timeit, best of 5):\n\n" + micro)


def render(results):
    """The whole results.md text."""
    m = results["machine"]
    head = (f"# Benchmark results\n\nMachine: {m['cpu']}, {m['cores']} cores; Python "
            f"{m['python']}, numpy {m['numpy']}, fmpy {m['fmpy']}. Load average at start "
            f"{m['load_start']}, at end {m['load_end']}. Bench wall time {results['elapsed']:.0f} s. "
            "Medians over n runs.\n")
    parts = [head]
    if "examples" in results:
        parts.append(examples_section(results["examples"]))
    if "tools" in results:
        parts.append(tools_section(results["tools"]))
    if "monolithic" in results:
        parts.append(monolithic_section(results["monolithic"]))
    if "scaling" in results:
        parts.append(scaling_section(results["scaling"]))
    if "tools" in results:
        parts.append(targets_section(results.get("examples", []), results["tools"]))
    if "profile" in results:
        parts.append(profile_section(results["profile"]))
    if "studies" in results:
        from .studies import section as studies_section

        parts.append(studies_section(results["studies"]))
    if "view" in results:
        from .view import section

        parts.append(section(results["view"]))
    if "reliability" in results:
        from .reliability import section as reliability_section

        parts.append(reliability_section(results["reliability"]))
    return "\n\n".join(parts) + "\n"

"""The four measurements of ``make bench``; each returns plain dicts for the report.

Every run that loads FMUs is a subprocess (a fresh interpreter). Repeats are bounded
by a time budget per measurement: up to ``repeats`` runs, fewer when one run is so long
that the next would overrun the budget (the report gives the count ``n`` of each
median). Contenders that are compared with each other run in interleaved rounds, so a
change of load on the machine touches all of them alike.
"""
from __future__ import annotations

import time
from pathlib import Path

from benchmarks import external
from benchmarks.scaling import write_scaled
from benchmarks.timing import ROOT, median, python_cmd, run_process
from examples.thirdparty.hosts import ecos_executable

EXAMPLES = ("quarter_car_passive", "quarter_car_lqr", "quarter_car_pneumatic",
            "half_car_passive", "half_car_lqr", "half_car_pneumatic")


def _rounds(runners, repeats, budget, once=()):
    """Run every ``runner()`` once per round, up to ``repeats`` rounds within ``budget`` s.

    Runners named in ``once`` run in the first round only. Returns
    ``({name: [result, ...]}, {name: error})``. A runner that raises is recorded with its
    error message; it is not run again unless it had succeeded before (a run that
    crashes now and then should not cost the median its other runs).
    """
    out = {name: [] for name in runners}
    failed, last = {}, {}
    t0 = time.perf_counter()
    for k in range(repeats):
        for name, run in runners.items():
            if (name in failed and not out[name]) or (k and name in once):
                continue
            start = time.perf_counter()
            try:
                out[name].append(run())
            except Exception as exc:  # a tool that cannot run is reported, not fatal
                failed[name] = str(exc).splitlines()[0][:300]
            last[name] = time.perf_counter() - start
        # the next round costs what its runners took in this one
        upcoming = sum(t for n, t in last.items()
                       if (out[n] or n not in failed) and n not in once)
        if time.perf_counter() - t0 + upcoming > budget:
            break
    return out, failed


def examples(stop, repeats, budget):
    """Item 1: each example over ``stop`` s at its own steps, whole process.

    Two runs per round: as a user runs it (wall time, real-time factor, stepping) and
    instrumented (the time inside the FMI calls, for the master's own share).
    """
    rows = []
    for name in EXAMPLES:
        ssd = ROOT / "examples" / f"{name}.ssd"
        plain = python_cmd("benchmarks.worker", "master", ssd, "--stop", stop)
        timed = python_cmd("benchmarks.worker", "master", ssd, "--stop", stop, "--instrument")
        runs, failed = _rounds({"plain": lambda: run_process(plain),
                                "timed": lambda: run_process(timed)}, repeats, budget)
        if not runs["plain"] or not runs["timed"]:
            rows.append({"system": name, "error": failed.get("plain") or failed.get("timed")})
            continue
        walls = [w for w, _, _ in runs["plain"]]
        info = [j for _, _, j in runs["plain"]]
        timed_info = [j for _, _, j in runs["timed"]]
        share = [(j["stepping"] - j["fmi_stepping"]) / j["stepping"] for j in timed_info]
        rows.append({
            "system": name, "n": len(walls), "n_timed": len(timed_info), "stop": stop,
            "process_wall": median(walls), "process_cpu": median(c for _, c, _ in runs["plain"]),
            "simulate": median(j["simulate"] for j in info),
            "stepping": median(j["stepping"] for j in info),
            "stepping_cpu": median(j["stepping_cpu"] for j in info),
            "master_share": median(share),
            "steps": info[0]["samples"] - 1,
            "fmi_step_calls": timed_info[0]["fmi_step_calls"],
            "inner_loop": info[0].get("inner_loop", "?"),
        })
    return rows


def tools(stop, repeats, budget, out_dir):
    """Item 2: the exported quarter-car pneumatic .ssp in four masters, whole processes.

    libcosim runs with the SSD's own OSP base step and hints (``from_ssp_file`` without
    a step), ecos with ``--stepSize`` = that base step, so both run every unit at the
    steps our master does (since the pneumatic pair moved to the 1 ms base step, all at
    1 ms).
    """
    ssp = external.export(ROOT / "examples" / "quarter_car_pneumatic.ssd", out_dir / "interop")
    ssd = ssp.with_suffix("") / "SystemStructure.ssd"
    step = external.osp_base_step(ssd.read_text(encoding="utf-8")) or 1e-3
    pair = {
        "our master (cosim.simulate)": lambda: run_process(
            python_cmd("benchmarks.worker", "master", ssp, "--stop", stop)),
        "minimal fmpy loop": lambda: run_process(
            python_cmd("benchmarks.minimal_loop", ssp, "--stop", stop)),
    }
    others = {
        "libcosim (libcosimpy 0.0.6)": lambda: run_process(
            python_cmd("benchmarks.worker", "libcosim", ssd, "--stop", stop)),
    }
    if ecos_executable() is not None:
        # only PATH: the shimmed FMUs need no environment (docs/interop.md)
        others["ecos (ecospy 0.7.2)"] = lambda: run_process(
            external.ecos_cmd(ssp, stop, step), env={"PATH": "/usr/bin:/bin"})
    # ours and the floor decide the 1.25x target: interleaved rounds, the repeats go to
    # them; the other tools run once (their distance from us is far beyond the noise)
    runs, failed = _rounds(pair, repeats, budget)
    more, more_failed = _rounds(others, 1, float("inf"))
    runs.update(more)
    failed.update(more_failed)
    work = fmu_steps_per_second(ssp, step)
    rows = []
    for name, rs in runs.items():
        if not rs:
            rows.append({"tool": name, "error": failed.get(name, "no run")})
            continue
        inner = [j for _, _, j in rs if j]
        inner_key = "stepping" if inner and "stepping" in inner[0] else "run"
        rows.append({"tool": name, "n": len(rs), "stop": stop,
                     "process_wall": median(w for w, _, _ in rs),
                     "process_cpu": median(c for _, c, _ in rs),
                     "loop": median(j[inner_key] for j in inner) if inner else None,
                     "fmu_steps_per_s": work["ecos" if name.startswith("ecos") else "rates"],
                     "error": failed.get(name)})
    return {"ssp": str(ssp.relative_to(ROOT)) if ssp.is_relative_to(ROOT) else str(ssp),
            "rows": rows, "osp_base_step": step}


def fmu_steps_per_second(ssp, osp_base):
    """``fmi2DoStep`` calls per simulated second: with the rates honoured, and as ecos runs.

    ecos 0.7.2 ignores ``osp:StepSizeHint`` (its CPU time is the same with and without
    the hints, docs/performance.md), so it steps every unit at its ``--stepSize``.
    """
    from cosim import ssp as ssp_mod

    system = ssp_mod.read(ssp)
    rates = sum(1.0 / (float(c.rate) * system.step) for c in system.components.values())
    return {"rates": rates, "ecos": len(system.components) / osp_base}


def monolithic(stop, repeats, budget):
    """Item 3: the same closed loop as one scipy ODE, and the models stepped without FMI.

    The co-simulation of the same system runs in the same rounds (uninstrumented), so
    the price of co-simulation is a ratio of runs made side by side.
    """
    ssd = ROOT / "examples" / "quarter_car_pneumatic.ssd"
    runners = {mode: (lambda mode=mode: run_process(
        python_cmd("benchmarks.monolithic", "--stop", stop, "--mode", mode)))
        for mode in ("ode", "stepped")}
    runners["cosim"] = lambda: run_process(python_cmd("benchmarks.worker", "master", ssd,
                                                      "--stop", stop))
    runs, failed = _rounds(runners, repeats, budget)
    cosim_runs = [j for _, _, j in runs.pop("cosim")]
    cosim = median(j["stepping"] for j in cosim_runs) if cosim_runs else None
    rows = []
    for mode, rs in runs.items():
        if not rs:
            rows.append({"mode": mode, "error": failed.get(mode)})
            continue
        run = median(j["run"] for _, _, j in rs)
        rows.append({"mode": mode, "n": len(rs), "stop": stop,
                     "process_wall": median(w for w, _, _ in rs), "run": run,
                     "nfev": rs[0][2].get("nfev"), "cosim_stepping": cosim,
                     "price": cosim / run if cosim else None})
    return rows


def scaling(ns, stop, repeats, budget, out_dir, base="quarter_car_passive"):
    """Item 4: N independent copies of ``base``; cost per car per base step (stepping only).

    All N run in each round (interleaved), and the cost is taken from the worker's CPU
    time over the stepping phase, so that other load on the machine, which changes the
    wall time from one run to the next, does not pass for a scaling effect.
    """
    ssds = {n: write_scaled(ROOT / "examples" / f"{base}.ssd", n, out_dir / "scaling") for n in ns}
    runners = {n: (lambda ssd=ssd: run_process(
        python_cmd("benchmarks.worker", "master", ssd, "--stop", stop))) for n, ssd in ssds.items()}
    # the largest N is one long run (its noise averages out inside it): once
    runs, failed = _rounds(runners, repeats, budget, once={max(ns)})
    rows = []
    for n in ns:
        if not runs[n]:
            rows.append({"N": n, "error": failed.get(n, "no run")})
            continue
        info = [j for _, _, j in runs[n]]
        steps = info[0]["samples"] - 1
        rows.append({"N": n, "n": len(info), "stop": stop, "steps": steps,
                     "stepping": median(j["stepping"] for j in info),
                     "stepping_cpu": median(j["stepping_cpu"] for j in info),
                     "per_car_step": median(j["stepping_cpu"] for j in info) / (n * steps),
                     "per_car_step_wall": median(j["stepping"] for j in info) / (n * steps),
                     "ssd": str(Path(ssds[n]).name)})
    good = [r for r in rows if "per_car_step" in r]
    if good:
        ref = median(r["per_car_step"] for r in good)
        for r in good:
            r["vs_median"] = r["per_car_step"] / ref - 1.0
    fit = None
    if len(good) >= 2:  # CPU per base step = a + b N: a fixed per step, b per car
        import numpy as np

        n_arr = np.array([r["N"] for r in good], dtype=float)
        per_step = np.array([r["stepping_cpu"] / r["steps"] for r in good])
        b, a = np.polyfit(n_arr, per_step, 1)
        fit = {"fixed_per_step": float(a), "per_car_step": float(b)}
    return {"base": base, "rows": rows, "fit": fit,
            "within_25": bool(good) and all(abs(r["vs_median"]) <= 0.25 for r in good)}

"""What a design study costs: 200 cases of the pneumatic quarter car, 5 s each, on an
ISO 8608 class C road at 60 km/h with a random road seed per case.

The same cases, whole study against whole study:

- ``cosim.study`` on a local Dask cluster of 2 worker processes, and of 1;
- ``cosim run`` processes two at a time (``xargs -P 2``), one per case;
- libcosim processes two at a time (``benchmarks.worker libcosim`` on the exported
  .ssp, the seed set as a start value), one per case.

And the parts of a case: on a warm worker (cases one after the other on one
:class:`cosim.api.Simulator`, in a fresh process) the whole case and its stepping, in
CPU and wall time; one case as a ``cosim run`` process and as a libcosim process (CPU
from ``wait4``); in the study, the case in its worker (the table's ``wall_s``) and the
slot it holds on a worker (the study's wall x workers / cases); Dask's task overhead
(no-op tasks through the study's TaskPool, and through ``client.map``); a model of 100
nodes.

    python -m benchmarks.studies [--cases 200] [--out out/bench]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from benchmarks.timing import ROOT, python_cmd, run_process

SYSTEM = ROOT / "examples" / "quarter_car_pneumatic.ssd"
STOP = 5.0
ROAD = {"road.kind": "iso8608", "road.iso_class": "C", "road.speed": 60 / 3.6}
#: Dask's documented scheduler cost: "Each task suffers about 1ms of overhead"
#: (distributed.dask.org, Motivation), i.e. about 1000 tasks/s through one scheduler
DASK_TASK_S = 1e-3


def study_dict(cases: int) -> dict:
    return {"name": "bench_pneumatic", "system": str(SYSTEM), "stop": STOP,
            "params": ROAD,
            "sample": {"method": "random", "n": cases, "seed": 8608,
                       "params": {"road.seed": {"low": 0, "high": 2**31 - 1, "int": True}}},
            "kpis": {"a_w": {"function": "models.metrics:kpi_weighted_rms",
                             "args": {"column": "car.a_s", "t0": 1.0}},
                     "dtl": {"function": "models.metrics:kpi_dynamic_tyre_load",
                             "args": {"t0": 1.0}},
                     "air": {"function": "models.metrics:kpi_last",
                             "args": {"column": "reservoir.m_used"}}}}


def seeds(cases: int) -> list[int]:
    from cosim.studies import design, from_dict

    return [c["road.seed"] for c in design.cases(from_dict(study_dict(cases)))]


def run_study(cases: int, workers: int, out: Path) -> dict:
    """A whole study on a new local cluster; the cluster's start-up apart."""
    import cosim

    marks = {}
    t0 = time.perf_counter()
    res = cosim.study(study_dict(cases), out / f"study_w{workers}.parquet", workers=workers,
                      fresh=True, dashboard=None,
                      log=lambda s: marks.setdefault("up", time.perf_counter()))
    wall = time.perf_counter() - t0
    rows = res.table.to_pylist()
    walls = [r["wall_s"] for r in rows if r["status"] == "done"]
    running = wall - (marks["up"] - t0)
    return {"workers": workers, "cases": cases, "done": res.done, "failed": res.failed,
            "wall": wall, "startup": marks["up"] - t0, "running": running,
            "case_median": statistics.median(walls), "case_mean": statistics.mean(walls),
            "slot": running * workers / cases}


def _system_with_road() -> Path:
    """The pneumatic system with the study's road bound in the SSD (for libcosim's
    export; the seed is set per case as a start value)."""
    import cosim

    out = ROOT / "out" / "bench" / "studies"
    out.mkdir(parents=True, exist_ok=True)
    system = cosim.load(SYSTEM)
    system.components["road"].parameters.update(
        {k.split(".", 1)[1]: v for k, v in ROAD.items()})
    path = out / "quarter_car_pneumatic_iso.ssd"
    cosim.save(system, path)
    return path


def warm_probe(runs: int = 6) -> list[dict]:
    """Cases run one after the other on one :class:`cosim.api.Simulator`, as a warm
    worker runs them (in this process: call it in a fresh one): per case the wall and
    CPU time of the whole case (reset, initialization, run, KPIs) and of its stepping."""
    from benchmarks.worker import StepClock
    from cosim.api import Simulator
    from cosim.studies import from_dict
    from cosim.studies.worker import kpi_values, load_callable

    kpis = from_dict(study_dict(1)).kpis
    callables = {n: load_callable(k.function) for n, k in kpis.items()}
    out = []
    with Simulator(SYSTEM, stop=STOP) as sim:
        for seed in seeds(runs):
            clock = StepClock()
            w0, c0 = time.perf_counter(), time.thread_time()
            res = sim.run({**ROAD, "road.seed": seed}, observers=[clock])
            kpi_values(kpis, callables, res)
            w1, c1 = time.perf_counter(), time.thread_time()
            out.append({"wall": w1 - w0, "cpu": c1 - c0, "stepping": clock.last - clock.first,
                        "stepping_cpu": clock.cpu_last - clock.cpu_first})
    return out


def warm(runs: int = 6) -> dict:
    """:func:`warm_probe` in a fresh process; the first case (which loads and
    instantiates) apart from the warm ones (medians)."""
    _, _, probe = run_process(python_cmd("benchmarks.studies", "--probe", runs), timeout=3600)
    probe = probe["runs"]
    rest = probe[1:]
    med = {k: statistics.median(r[k] for r in rest) for k in rest[0]}
    return {"first": probe[0], "warm": med, "runs": runs,
            "overhead_cpu": med["cpu"] - med["stepping_cpu"],
            "overhead_wall": med["wall"] - med["stepping"]}


def process_costs(repeats: int = 3) -> dict:
    """One case as a whole process, wall and CPU (from ``wait4``; medians): ``cosim
    run`` and libcosim. CPU is what a case costs however loaded the machine is."""
    from benchmarks import external

    cosim = Path(sys.executable).parent / "cosim"
    seed = seeds(1)[0]
    run = [str(cosim), "run", str(SYSTEM), "--stop", str(STOP),
           *[a for k, v in ROAD.items() for a in ("--param", f"{k}={v}")],
           "--param", f"road.seed={seed}"]
    out = {"cosim_run": [run_process(run)[:2] for _ in range(repeats)]}
    try:
        ssp = external.export(_system_with_road(), ROOT / "out" / "bench" / "studies")
        ssd = ssp.with_suffix("") / "SystemStructure.ssd"
        cmd = python_cmd("benchmarks.worker", "libcosim", ssd, "--stop", STOP,
                         "--param", f"road.seed={seed}")
        out["libcosim"] = [run_process(cmd)[:2] for _ in range(repeats)]
    except (ImportError, subprocess.CalledProcessError, RuntimeError) as exc:
        out["libcosim_error"] = str(exc).splitlines()[0]
    return {k: ({"wall": statistics.median(w for w, _ in v),
                 "cpu": statistics.median(c for _, c in v)} if isinstance(v, list) else v)
            for k, v in out.items()}


def two_at_a_time(commands) -> float:
    """Wall time of running ``commands`` two at a time (as ``xargs -P 2`` does)."""
    def one(cmd):
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(one, commands))
    return time.perf_counter() - t0


def cosim_run_processes(cases: int) -> dict:
    """``xargs -P 2 cosim run``, literally."""
    cosim = Path(sys.executable).parent / "cosim"
    params = " ".join(f"--param {k}={v}" for k, v in ROAD.items())
    script = (f"xargs -P 2 -I SEED {cosim} run {SYSTEM} --stop {STOP} {params} "
              "--param road.seed=SEED > /dev/null")
    t0 = time.perf_counter()
    subprocess.run(["bash", "-c", script], input="\n".join(map(str, seeds(cases))) + "\n",
                   text=True, cwd=ROOT, check=True)
    return {"cases": cases, "wall": time.perf_counter() - t0}


def libcosim_processes(cases: int) -> dict:
    from benchmarks import external

    ssp = external.export(_system_with_road(), ROOT / "out" / "bench" / "studies")
    ssd = ssp.with_suffix("") / "SystemStructure.ssd"
    cmds = [python_cmd("benchmarks.worker", "libcosim", ssd, "--stop", STOP,
                       "--param", f"road.seed={s}") for s in seeds(cases)]
    return {"cases": cases, "wall": two_at_a_time(cmds)}


def _noop(x):
    return x


def task_overhead(tasks: int = 400) -> dict:
    """Per-task cost of Dask on 2 local workers: through the study's TaskPool (one task
    per worker at a time, placed by the client) and through ``client.map``."""
    from distributed import Client

    from cosim.studies.engine import TaskPool, local_cluster

    cluster = local_cluster(2, dashboard=None)
    try:
        with Client(cluster) as client:
            client.gather(client.map(_noop, range(20)))  # warm
            t0 = time.perf_counter()
            client.gather(client.map(_noop, range(tasks), pure=False))
            mapped = (time.perf_counter() - t0) / tasks
            pool = TaskPool(client, "bench-noop")
            t0 = time.perf_counter()
            for i in range(tasks):
                pool.submit(i, _noop, i)
            n = 0
            while len(pool):
                n += len(pool.collect())
            pooled = (time.perf_counter() - t0) / tasks
            pool.close()
    finally:
        cluster.close()
    return {"tasks": tasks, "pool_per_task": pooled, "map_per_task": mapped}


def model(res: dict, nodes: int = 100, cores: int = 2, cases: int = 10_000) -> dict:
    """A cluster of ``nodes`` machines like this one, from the measured per-case costs:
    each case holds a worker for its slot, the scheduler spends Dask's documented 1 ms
    per task (one scheduler), and the client its measured per-case cost."""
    slot = res["dask2"]["slot"]
    workers = nodes * cores
    compute = cases * slot / workers
    scheduler = cases * DASK_TASK_S
    client = cases * res["overhead"]["pool_per_task"] / cores  # measured with 2 in flight
    bound = max(compute, scheduler, client)
    return {"nodes": nodes, "workers": workers, "cases": cases, "compute_s": compute,
            "scheduler_s": scheduler, "client_s": client, "study_s": bound,
            "cases_per_s": cases / bound,
            "limit": "compute" if bound == compute else
                     ("scheduler" if bound == scheduler else "client"),
            "scheduler_bound_workers": slot / DASK_TASK_S}


def measure(cases: int = 200, out="out/bench") -> dict:
    out = Path(out) / "studies"
    out.mkdir(parents=True, exist_ok=True)
    res = {"cases": cases, "stop": STOP, "load_start": "%.1f %.1f %.1f" % os.getloadavg()}
    res["warm"] = warm()
    res["process"] = process_costs()
    res["dask2"] = run_study(cases, 2, out)
    res["dask1"] = run_study(cases, 1, out)
    res["cosim_run"] = cosim_run_processes(cases)
    try:
        res["libcosim"] = libcosim_processes(cases)
    except (ImportError, subprocess.CalledProcessError, RuntimeError) as exc:
        res["libcosim"] = {"error": str(exc).splitlines()[0]}
    res["overhead"] = task_overhead()
    res["model"] = model(res)
    res["load_end"] = "%.1f %.1f %.1f" % os.getloadavg()
    (out / "studies.json").write_text(json.dumps(res, indent=1))
    for p in out.glob("study_w*_traces"):
        shutil.rmtree(p, ignore_errors=True)
    return res


def section(res: dict) -> str:
    """The markdown of the measurement (results.md), with the targets' verdicts."""
    d2, d1 = res["dask2"], res["dask1"]
    w, pc = res["warm"], res["process"]
    lines = [f"## Design studies: {res['cases']} cases of the pneumatic quarter car, "
             f"{res['stop']:g} s each, class C road, random seeds", "",
             "| variant | wall s | per case s | vs cosim study, 2 workers |", "|---|---|---|---|"]

    def row(name, wall):
        lines.append(f"| {name} | {wall:.1f} | {wall / res['cases']:.3f} | "
                     f"{wall / d2['wall']:.2f}x |")

    row("cosim study, 2 workers (incl. cluster start-up)", d2["wall"])
    row("cosim study, 1 worker (incl. cluster start-up)", d1["wall"])
    row("cosim run processes, xargs -P 2", res["cosim_run"]["wall"])
    if "wall" in res["libcosim"]:
        row("libcosim processes, 2 at a time", res["libcosim"]["wall"])
    else:
        lines.append(f"| libcosim processes | – ({res['libcosim']['error']}) | | |")
    o, m = res["overhead"], res["model"]
    ww = w["warm"]
    lines += ["",
              "One case, CPU s (what it costs however loaded the machine is) and wall s:", "",
              "| one case | CPU s | wall s |", "|---|---|---|",
              f"| warm worker: reset, initialization, run, KPIs | {ww['cpu']:.3f} | {ww['wall']:.3f} |",
              f"| ... of which stepping | {ww['stepping_cpu']:.3f} | {ww['stepping']:.3f} |",
              f"| first case of a worker (loads, instantiates) | {w['first']['cpu']:.3f} | "
              f"{w['first']['wall']:.3f} |"]
    for name, key in (("a `cosim run` process", "cosim_run"), ("a libcosim process", "libcosim")):
        if key in pc:
            lines.append(f"| {name} | {pc[key]['cpu']:.3f} | {pc[key]['wall']:.3f} |")
    over = w["overhead_cpu"] / ww["stepping_cpu"]
    speedup = d1["running"] / d2["running"]
    lines += ["",
              f"In the study: the case in its worker (table wall_s, median) "
              f"{d2['case_median']:.3f} s; its slot on a worker {d2['slot']:.3f} s (2 workers), "
              f"{d1['slot']:.3f} s (1); cluster start-up {d2['startup']:.1f} s. Dask per task: "
              f"{o['pool_per_task'] * 1e3:.1f} ms through the study's TaskPool, "
              f"{o['map_per_task'] * 1e3:.2f} ms through client.map ({o['tasks']} no-op tasks, "
              "2 workers).",
              "",
              "| target | result |", "|---|---|",
              f"| per-run overhead on a warm worker <= 5 % of stepping | "
              f"{w['overhead_cpu']:.3f} s CPU = {100 * over:.1f} % of {ww['stepping_cpu']:.3f} s: "
              f"**{'met' if over <= 0.05 else 'not met'}** |",
              f"| 2 workers >= 1.8x one worker | {speedup:.2f}x (running phase): "
              f"**{'met' if speedup >= 1.8 else 'not met'}** |"]
    for name, key, goal in (("xargs -P 2 cosim run", "cosim_run", 2.5),
                            ("libcosim processes 2 at a time", "libcosim", 4.0)):
        if "wall" not in res[key]:
            continue
        r = res[key]["wall"] / d2["wall"]
        cpu = f"; per case CPU {pc[key]['cpu'] / ww['cpu']:.2f}x" if key in pc else ""
        lines.append(f"| >= {goal:g}x faster than {name} | {r:.2f}x whole study{cpu}: "
                     f"**{'met' if r >= goal else 'not met'}** |")
    lines += ["",
              f"Model of {m['nodes']} such nodes ({m['workers']} workers), {m['cases']:,} "
              f"cases: compute {m['compute_s']:.0f} s, scheduler {m['scheduler_s']:.0f} s "
              f"(Dask's documented ~1 ms per task), client {m['client_s']:.0f} s: "
              f"{m['study_s']:.0f} s, {m['cases_per_s']:.0f} cases/s, bound by the "
              f"{m['limit']}. One scheduler keeps up with about "
              f"{m['scheduler_bound_workers']:.0f} workers busy with cases of this length.",
              f"Load average {res['load_start']} at the start, {res['load_end']} at the end."]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.studies",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--probe", type=int, help=argparse.SUPPRESS)  # warm_probe's process
    args = ap.parse_args(argv)
    if args.probe:
        print(json.dumps({"runs": warm_probe(args.probe)}))
        return
    print(section(measure(args.cases, args.out)))


if __name__ == "__main__":
    main()

"""What nothing-lost-nothing-hung costs (docs/reliability.md), for ``make bench``.

- **isolation**: the pneumatic quarter car with no FMU, one (the actuator) and every FMU
  in a process of its own, against the run in process with the C loop and with the
  Python loop (which any isolated FMU puts the whole plan on): wall and master CPU per
  base step of the stepping phase.
- **memory**: 64 passive quarter cars written to a CSV for 1 s and for 60 s: peak RSS of
  the process (no copy of the samples in memory when writing a CSV).
- **set-up**: systems of 1,000, 3,000 and 10,000 kit Blocks (C FMUs: the master's own
  work, not the units' Python), wall and CPU time from the call to the first sample
  (resolved, ordered, instantiated and initialized).
- **signals**: SIGINT or SIGTERM at a random time in start-up or in a run of the
  pneumatic quarter car writing a CSV: time from the signal to the process's exit
  (every row, the sidecar and the clean-up included).

On a shared machine the wall times grow with the load (the report's head, and the
command line's last line, give the load average); the CPU times much less.

    python -m benchmarks.reliability [--out out/bench] [--only isolation,memory,...]
    python -m benchmarks.reliability worker isolation|memory|setup ...   (one run)
"""
from __future__ import annotations

import argparse
import json
import os
import random
import resource
import signal
import statistics
import sys
import time
from pathlib import Path

from benchmarks.timing import ROOT, python_cmd, run_process
from benchmarks.worker import StepClock

PNEUMATIC = ROOT / "examples" / "quarter_car_pneumatic.ssd"
PARTS = ("isolation", "memory", "setup", "signals")


# -- one run each, in a worker process -----------------------------------------------

def _isolation_run(stop, isolate):
    import cosim

    clock = StepClock()
    cosim.simulate(PNEUMATIC, stop=stop, isolate=isolate or None, observers=[clock])
    steps = clock.samples - 1
    return {"wall_us": 1e6 * (clock.last - clock.first) / steps,
            "master_cpu_us": 1e6 * (clock.cpu_last - clock.cpu_first) / steps,
            "steps": steps}


def _memory_run(ssd, stop, out):
    import cosim

    t0 = time.perf_counter()
    res = cosim.simulate(ssd, stop=stop, out=out)
    return {"wall": time.perf_counter() - t0, "samples": res.samples,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "csv_mb": Path(out).stat().st_size / 1e6}


def block_chains(n, fmu):
    """A system of ``n`` kit Blocks (``fmu``) in chains of ten: y = 0.5 u + 1 feeds
    the next one's u, u = 1 at the head of each chain; two steps of 1 ms."""
    import cosim

    s = cosim.System(f"blocks_{n}", stop_time=0.002, step=1e-3)
    for i in range(n):
        s.add_component(f"b{i}", str(fmu), parameters={"a": 0.5, "b": 1.0})
        if i % 10:
            s.connect(f"b{i - 1}.y", f"b{i}.u")
        else:
            s.components[f"b{i}"].parameters["u"] = 1.0
    return s


def _setup_run(n, fmu_dir):
    import warnings

    import cosim
    from tests import cfmu

    s = block_chains(n, cfmu.build("Block", fmu_dir))
    clock = StepClock()
    t0, cpu0 = time.perf_counter(), time.thread_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cosim.simulate(s, observers=[clock])
    return {"components": n, "connections": len(s.connections),
            "setup_s": clock.first - t0, "setup_cpu_s": clock.cpu_first - cpu0,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def worker(argv) -> int:
    kind, *args = argv
    if kind == "isolation":
        out = _isolation_run(float(args[0]), args[1] if len(args) > 1 else None)
    elif kind == "memory":
        out = _memory_run(args[0], float(args[1]), args[2])
    else:
        out = _setup_run(int(args[0]), args[1])
    print(json.dumps(out))
    return 0


# -- the measurements ---------------------------------------------------------------

def isolation(stop=2.0, repeats=2):
    """Per-step cost of isolation on the pneumatic quarter car (medians of ``repeats``
    interleaved rounds)."""
    cases = {"in process, C loop": ({}, ""), "in process, Python loop":
             ({"COSIM_FASTLOOP": "0"}, ""), "actuator isolated": ({}, "actuator"),
             "every FMU isolated": ({}, "all")}
    runs = {name: [] for name in cases}
    for _ in range(repeats):
        for name, (env, isolate) in cases.items():
            cmd = python_cmd("benchmarks.reliability", "worker", "isolation", stop,
                             *([isolate] if isolate else []))
            runs[name].append(run_process(cmd, env={**os.environ, **env,
                                                    "OPENBLAS_NUM_THREADS": "1"})[2])
    out = {}
    for name, rs in runs.items():
        out[name] = {k: statistics.median(r[k] for r in rs) for k in ("wall_us", "master_cpu_us")}
        out[name]["n"] = len(rs)
    return {"stop": stop, "cases": out}


def memory(out_dir, cars=64, stops=(1.0, 60.0)):
    """Peak RSS of ``cars`` passive quarter cars written to a CSV, for each stop time."""
    import shutil
    import tempfile

    from benchmarks.scaling import write_scaled

    work = Path(tempfile.mkdtemp(prefix="bench-memory-", dir=out_dir))
    try:
        ssd = write_scaled(ROOT / "examples" / "quarter_car_passive.ssd", cars, work)
        rows = {}
        for stop in stops:
            cmd = python_cmd("benchmarks.reliability", "worker", "memory", ssd, stop,
                             work / f"run_{stop:g}.csv")
            rows[f"{stop:g}"] = run_process(cmd, timeout=3600)[2]
            (work / f"run_{stop:g}.csv").unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    first, last = rows[f"{stops[0]:g}"], rows[f"{stops[-1]:g}"]
    return {"cars": cars, "runs": rows, "ratio": last["peak_rss_mb"] / first["peak_rss_mb"]}


def setup(out_dir, ns=(1000, 3000, 10000)):
    """Set-up time of systems of ``ns`` kit Blocks, one process each."""
    fmu_dir = Path(out_dir) / "bench-setup-fmus"
    fmu_dir.mkdir(parents=True, exist_ok=True)
    rows = [run_process(python_cmd("benchmarks.reliability", "worker", "setup", n, fmu_dir),
                        timeout=3600, env={**os.environ, "PYTHONPATH": str(ROOT),
                                           "OPENBLAS_NUM_THREADS": "1"})[2] for n in ns]
    return {"rows": rows, "per_component_us": [1e6 * r["setup_s"] / r["components"] for r in rows]}


def signals(out_dir, runs=10, seed=13):
    """Seconds from a SIGINT or SIGTERM to the exit of ``cosim run`` of the pneumatic
    quarter car writing a CSV, over ``runs`` runs: every other one signalled in start-up
    (0-0.5 s after cosim's handlers are in place), the others in the run (0-1 s after
    its sidecar says ``running``); how each ended."""
    import subprocess

    from tests.faulty import handles_sigterm, sidecar, wait_for

    rng = random.Random(seed)
    latency, cpu = {"start-up": [], "run": []}, {"start-up": [], "run": []}
    stopped = []  # in the run: from the signal to the sidecar's "interrupted"
    codes, ended = [], {"interrupted": 0, "in start-up": 0, "otherwise": 0}
    for i in range(runs):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        where = ("start-up", "run")[(i // 2) % 2]
        out = Path(out_dir) / f"bench-signal-{i}.csv"
        side = out.with_suffix(".json")
        proc = subprocess.Popen(python_cmd("cosim", "run", PNEUMATIC, "--stop", 60, "--out", out),
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
        if where == "start-up":
            wait_for(lambda: handles_sigterm(proc.pid) or proc.poll() is not None, every=0.005)
            time.sleep(rng.uniform(0.0, 0.5))
        else:
            wait_for(lambda: side.exists() or proc.poll() is not None, every=0.005)
            time.sleep(rng.uniform(0.0, 1.0))
        cpu0 = _cpu_of(proc.pid)
        t0 = time.perf_counter()
        proc.send_signal(sig)
        if where == "run":  # the run has stopped when its sidecar says so
            wait_for(lambda: _status(out) == "interrupted" or proc.poll() is not None,
                     every=0.002)
            stopped.append(time.perf_counter() - t0)
        _, status, usage = os.wait4(proc.pid, 0)
        latency[where].append(time.perf_counter() - t0)
        cpu[where].append(usage.ru_utime + usage.ru_stime - cpu0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        codes.append(proc.returncode)
        if proc.returncode != 128 + sig:
            ended["otherwise"] += 1
        elif not side.exists():  # before the run began: nothing written
            ended["in start-up"] += 1
        else:
            ended["interrupted" if sidecar(out)["status"] == "interrupted" else "otherwise"] += 1
        for p in (out, side):
            p.unlink(missing_ok=True)
    every = [x for xs in latency.values() for x in xs]
    return {"runs": runs, "median_s": statistics.median(every), "max_s": max(every),
            "where": {k: {"median_s": statistics.median(v), "max_s": max(v), "n": len(v),
                          "cpu_median_s": statistics.median(cpu[k]), "cpu_max_s": max(cpu[k])}
                      for k, v in latency.items() if v},
            "stopped_median_s": statistics.median(stopped) if stopped else None,
            "stopped_max_s": max(stopped) if stopped else None,
            "exit_codes": sorted(set(codes)), "ended": ended}


def _status(csv) -> str | None:
    """The status in ``csv``'s sidecar, None while there is none (or it is being replaced)."""
    try:
        return json.loads(Path(csv).with_suffix(".json").read_text()).get("status")
    except (OSError, ValueError):
        return None


def _cpu_of(pid) -> float:
    """CPU seconds (user + system) process ``pid`` has used so far (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(out_dir="out/bench", only=PARTS) -> dict:
    """The parts ``only`` of :data:`PARTS`, each with its ``elapsed_s``."""
    bad = [p for p in only if p not in PARTS]
    if bad:
        raise ValueError(f"part {bad[0]!r} is not one of {', '.join(PARTS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    how = {"isolation": isolation, "memory": lambda: memory(out_dir),
           "setup": lambda: setup(out_dir), "signals": lambda: signals(out_dir)}
    res = {}
    for part in only:
        t0 = time.perf_counter()
        res[part] = how[part]()
        res[part]["elapsed_s"] = time.perf_counter() - t0
    return res


# -- the report -----------------------------------------------------------------------

#: set-up of 10,000 components within this many seconds (issue 13, docs/reliability.md)
TARGET_SETUP_10K = 20.0
#: peak memory of a 60 s run within this many times a 1 s run's
TARGET_MEMORY_RATIO = 2.0
#: a signal stops the run (the process has exited) within this many seconds
TARGET_SIGNAL = 0.2


def _verdict(ok) -> str:
    return "**met**" if ok else "**not met**"


def section(res) -> str:
    """The report's section: the cost of isolation, streaming memory, set-up, signals."""
    from benchmarks.report import table

    parts = ["## Reliability: isolation, memory, set-up, signals (docs/reliability.md)"]
    if "isolation" in res:
        iso = res["isolation"]
        base = iso["cases"]["in process, C loop"]
        rows = [(name, c["n"], f"{c['wall_us']:.0f}", f"{c['master_cpu_us']:.0f}",
                 f"{c['wall_us'] - base['wall_us']:+.0f}")
                for name, c in iso["cases"].items()]
        parts.append(f"Isolation, the pneumatic quarter car over {iso['stop']:g} s, per base "
                     "step of the stepping phase: any isolated FMU puts the plan on the "
                     "Python loop, and each isolated component's step is one round trip "
                     "between two processes.\n\n"
                     + table(("run", "n", "wall µs / step", "master CPU µs / step",
                              "wall µs vs in process"), rows))
    if "memory" in res:
        mem = res["memory"]
        rows = [(f"{stop} s", r["samples"], f"{r['peak_rss_mb']:.0f}", f"{r['csv_mb']:.0f}",
                 f"{r['wall']:.1f}") for stop, r in mem["runs"].items()]
        first, last = list(mem["runs"])[0], list(mem["runs"])[-1]
        ok = mem["ratio"] <= TARGET_MEMORY_RATIO
        parts.append(f"Memory, {mem['cars']} passive quarter cars written to a CSV (no copy of "
                     "the samples in memory), peak RSS of the process:\n\n"
                     + table(("simulated", "samples", "peak RSS MB", "CSV MB", "wall s"), rows)
                     + f"\n\n{last} s against {first} s: {mem['ratio']:.2f}× (target ≤ "
                     f"{TARGET_MEMORY_RATIO:g}×: {_verdict(ok)}).")
    if "setup" in res:
        st = res["setup"]
        rows = [(r["components"], r["connections"], f"{r['setup_s']:.1f}",
                 f"{r['setup_cpu_s']:.1f}", f"{us:.0f}", f"{r['peak_rss_mb']:.0f}")
                for r, us in zip(st["rows"], st["per_component_us"])]
        big = [r for r in st["rows"] if r["components"] == 10000]
        verdict = ("" if not big else f"\n\n10,000 components in {big[0]['setup_s']:.1f} s "
                   f"of wall time, {big[0]['setup_cpu_s']:.1f} s of CPU (target < "
                   f"{TARGET_SETUP_10K:g} s: wall {_verdict(big[0]['setup_s'] < TARGET_SETUP_10K)}"
                   f", CPU {_verdict(big[0]['setup_cpu_s'] < TARGET_SETUP_10K)}).")
        parts.append("Set-up, systems of kit Blocks (C FMUs, chains of ten): from the call "
                     "to the first sample (resolved, ordered, instantiated, initialized); "
                     "CPU of the master's thread.\n\n"
                     + table(("components", "connections", "set-up wall s", "set-up CPU s",
                              "wall µs / component", "peak RSS MB"), rows) + verdict)
    if "signals" in res:
        sg = res["signals"]
        ended = ", ".join(f"{n} {how}" for how, n in sg["ended"].items() if n)
        where = "; ".join(f"in {k} (n = {w['n']}) median {w['median_s'] * 1e3:.0f} ms, max "
                          f"{w['max_s'] * 1e3:.0f} ms (CPU of the process meanwhile: median "
                          f"{w['cpu_median_s'] * 1e3:.0f} ms, max {w['cpu_max_s'] * 1e3:.0f} ms)"
                          for k, w in sg["where"].items())
        parts.append(f"Signals, {sg['runs']} runs of the pneumatic quarter car writing a CSV, "
                     "SIGINT and SIGTERM in turn, in start-up and in the run: from the signal "
                     f"to the process's exit, {where}; max of all "
                     f"{sg['max_s'] * 1e3:.0f} ms. In the run, from the signal to the "
                     "sidecar's `interrupted` (the rows written, the run stopped): median "
                     f"{sg['stopped_median_s'] * 1e3:.0f} ms, max "
                     f"{sg['stopped_max_s'] * 1e3:.0f} ms (target ≤ {TARGET_SIGNAL * 1e3:.0f} ms: "
                     f"{_verdict(sg['stopped_max_s'] <= TARGET_SIGNAL)}); ended {ended}; exit "
                     f"statuses {', '.join(map(str, sg['exit_codes']))}.")
    return "\n\n".join(parts)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "worker":
        return worker(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reliability")
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--only", default=",".join(PARTS),
                    help=f"comma-separated parts of {', '.join(PARTS)}")
    args = ap.parse_args(argv)
    only = tuple(p.strip() for p in args.only.split(",") if p.strip())
    try:
        res = measure(args.out, only)
    except ValueError as exc:
        print(f"benchmarks.reliability: {exc}", file=sys.stderr)
        return 2
    res["load_end"] = "%.1f %.1f %.1f" % os.getloadavg()
    (Path(args.out) / "reliability.json").write_text(json.dumps(res, indent=1))
    print(section(res) + f"\n\nLoad average at the end: {res['load_end']}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

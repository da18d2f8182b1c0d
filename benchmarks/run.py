"""``make bench``: every measurement in one run, side by side; writes results.md/.json.

    python -m benchmarks.run --out out/bench [--repeats 3] [--only examples,tools,...]

Each measurement has a time budget (seconds) so that the whole run stays under five
minutes on a 2-core machine; a measurement whose single run is long gets fewer repeats
(the report states ``n``). The FMUs must be built first (``make fmus``).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from benchmarks import measure, report
from benchmarks.timing import ROOT, python_cmd, run_process

SECTIONS = ("examples", "tools", "monolithic", "scaling", "profile", "view", "studies",
            "reliability")
#: seconds each measurement may take (sum ≈ 290 s at most; about 150 s on the reference machine)
BUDGETS = {"example": 18.0, "tools": 55.0, "monolithic": 20.0, "scaling": 45.0,
           "profile": 30.0}
#: past this many seconds, the remaining sections take one run each (5-minute limit)
LATE = 190.0


def machine():
    """CPU model and cores (as lscpu shows them), versions."""
    import fmpy
    import numpy

    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": numpy.__version__, "fmpy": fmpy.__version__,
            "load_start": "%.1f %.1f %.1f" % os.getloadavg()}


def _check_fmus():
    missing = [n for n in ("Road", "Tyre", "QuarterCar", "LqrQuarterCar", "PressureController",
                           "PneumaticActuator", "Reservoir", "HalfCarRoll", "LqrHalfCar",
                           "Manoeuvre") if not (ROOT / "build" / "fmus" / f"{n}.fmu").is_file()]
    if missing:
        raise SystemExit(f"benchmarks: build/fmus/{missing[0]}.fmu not found: run `make fmus` first")


def run(out, only=SECTIONS, repeats=3, stop=20.0, scaling_stop=2.0, ns=(1, 4, 16, 64),
        profile_stop=1.0, scale=1.0, tools_stop=10.0, study_cases=200):
    """Run the selected sections; return the results dict (also written to ``out``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    b = {k: v * scale for k, v in BUDGETS.items()}
    t0 = time.perf_counter()
    res = {"machine": machine(), "settings": {"repeats": repeats, "stop": stop,
                                              "tools_stop": tools_stop,
                                              "scaling_stop": scaling_stop, "ns": list(ns)}}

    def reps():
        return repeats if time.perf_counter() - t0 < LATE * scale else 1
    if "examples" in only:
        res["examples"] = measure.examples(stop, reps(), b["example"])
    if "tools" in only:
        res["tools"] = measure.tools(tools_stop, reps(), b["tools"], out)
    if "monolithic" in only:
        res["monolithic"] = measure.monolithic(stop, reps(), b["monolithic"])
    if "scaling" in only:
        res["scaling"] = measure.scaling(ns, scaling_stop, reps(), b["scaling"], out)
    if "profile" in only:
        try:
            _, _, prof = run_process(python_cmd(
                "benchmarks.profile", ROOT / "examples" / "quarter_car_pneumatic.ssd",
                "--stop", profile_stop), timeout=b["profile"] * 10)
            res["profile"] = {**prof, "stop": profile_stop}
        except RuntimeError as exc:
            res["profile"] = {"error": str(exc).splitlines()[0]}
    if "view" in only:  # no FMU: in this process (about 30 s)
        from benchmarks import view

        res["view"] = view.measure(out)
    if "studies" in only:  # whole studies of study_cases runs: minutes, not budgeted
        from benchmarks import studies

        res["studies"] = studies.measure(study_cases, out)
    if "reliability" in only:  # isolation, memory (64 cars x 60 s), set-up to 10k, signals
        from benchmarks import reliability

        res["reliability"] = reliability.measure(out)
    res["machine"]["load_end"] = "%.1f %.1f %.1f" % os.getloadavg()
    res["elapsed"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(res, indent=1))
    (out / "results.md").write_text(report.render(res))
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/bench", help="output directory (default out/bench)")
    ap.add_argument("--repeats", type=int, default=3, help="most runs per median (default 3)")
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time of sections 1 and 3, s")
    ap.add_argument("--tools-stop", type=float, default=10.0,
                    help="simulated time of section 2 (four tools, whole processes), s")
    ap.add_argument("--scaling-stop", type=float, default=2.0, help="simulated time of section 4, s")
    ap.add_argument("--ns", default="1,4,16,64", help="numbers of cars of section 4")
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated sections of {', '.join(SECTIONS)}")
    ap.add_argument("--study-cases", type=int, default=200,
                    help="cases of the studies section (the targets are for 200)")
    ap.add_argument("--budget-scale", type=float, default=1.0,
                    help="multiply every measurement's time budget (more repeats)")
    args = ap.parse_args(argv)
    only = tuple(s.strip() for s in args.only.split(",") if s.strip())
    bad = [s for s in only if s not in SECTIONS]
    if bad or args.repeats < 1:
        print(f"benchmarks: --only {bad[0]!r} is not one of {', '.join(SECTIONS)}" if bad
              else "benchmarks: --repeats must be >= 1", file=sys.stderr)
        return 2
    try:
        ns = tuple(int(n) for n in args.ns.split(","))
    except ValueError:
        print(f"benchmarks: --ns {args.ns!r}: expected integers like 1,4,16,64", file=sys.stderr)
        return 2
    _check_fmus()
    run(args.out, only, args.repeats, args.stop, args.scaling_stop, ns,
        scale=args.budget_scale, tools_stop=args.tools_stop, study_cases=args.study_cases)
    print((Path(args.out) / "results.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

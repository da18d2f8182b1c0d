"""The same run at other commits: is a change within the benchmark's noise?

    python -m benchmarks.compare REV [REV ...] [--system SSD] [--stop 10] [--rounds 5]

Each revision is checked out as a detached git worktree under ``out/compare/<sha>``,
its FMUs built by its own ``fmus.build`` with this venv's Python; ``.`` is this working
tree as it is, with the FMUs ``make fmus`` left in ``build/fmus``. The measuring is
this tree's :mod:`benchmarks.worker` (run by its path, so every revision is timed by
the same instrument), over each revision's ``cosim``, ``models`` and ``fmus`` (first on
``PYTHONPATH``) and its own copy of ``--system`` (a path relative to the tree). The rounds
interleave the revisions (A B C A B C ...), so a drift of the machine falls on all of
them alike; each row gives the stepping phase's CPU time of the master's thread per base
step, minimum and median over the rounds. On a shared machine read the minimum: it is the
run least disturbed by the others.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from benchmarks.timing import ROOT, run_process


def _git(*args, cwd=ROOT) -> str:
    proc = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ValueError(f"git {' '.join(args)}: {proc.stderr.strip().splitlines()[-1]}")
    return proc.stdout.strip()


def checkout(rev: str, base: Path) -> Path:
    """A worktree of ``rev`` with its FMUs built (reused if there already)."""
    sha = _git("rev-parse", "--short=10", f"{rev}^{{commit}}")
    tree = base / sha
    if not (tree / ".git").exists():
        base.mkdir(parents=True, exist_ok=True)
        _git("worktree", "add", "--detach", str(tree), sha)
    if not (tree / "build" / "fmus" / ".built").exists():
        proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", "build/fmus"],
                              cwd=tree, capture_output=True, text=True,
                              env={**os.environ, "PYTHONPATH": str(tree)})
        if proc.returncode != 0:
            raise RuntimeError(f"{rev}: fmus.build failed:\n{proc.stderr[-2000:]}")
        (tree / "build" / "fmus" / ".built").touch()
    return tree


def run(tree: Path, system: str, stop: float) -> dict:
    # run_path: the file's directory is not put first on sys.path (its profile.py would
    # hide the standard library's); the tree is, by PYTHONPATH
    worker = str(ROOT / "benchmarks" / "worker.py")
    cmd = [sys.executable, "-c", "import runpy, sys; sys.argv[0] = sys.argv[1]; "
           "del sys.argv[1]; runpy.run_path(sys.argv[0], run_name='__main__')", worker,
           "master", system, "--stop", str(stop)]
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    return run_process(cmd, cwd=tree, env=env, timeout=1800)[2]


def compare(revs, system="examples/quarter_car_pneumatic.ssd", stop=10.0, rounds=5,
            base=None) -> dict:
    """``{rev: {"min_us", "median_us", "runs_us", "columns"}}``: stepping CPU per step."""
    if Path(system).is_absolute():
        raise ValueError(f"--system {system}: give a path relative to the tree, so that "
                         "each revision runs its own copy")
    base = Path(base or ROOT / "out" / "compare")
    trees = {rev: (ROOT if rev == "." else checkout(rev, base)) for rev in revs}
    runs = {rev: [] for rev in revs}
    columns = {}
    for _ in range(rounds):
        for rev, tree in trees.items():
            r = run(tree, system, stop)
            runs[rev].append(1e6 * r["stepping_cpu"] / (r["samples"] - 1))
            columns[rev] = r["columns"]
    return {rev: {"min_us": min(v), "median_us": statistics.median(v), "runs_us": v,
                  "columns": columns[rev]} for rev, v in runs.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("revs", nargs="+", help="git revisions ('.': this working tree)")
    ap.add_argument("--system", default="examples/quarter_car_pneumatic.ssd")
    ap.add_argument("--stop", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", help="where the worktrees go (default out/compare)")
    args = ap.parse_args(argv)
    try:
        res = compare(args.revs, args.system, args.stop, args.rounds, args.out)
    except (ValueError, RuntimeError) as exc:  # a revision, a build, a run: one line
        print(f"benchmarks.compare: error: {' '.join(str(exc).split())[:500]}",
              file=sys.stderr)
        return 2
    print(f"{args.system}, {args.stop:g} s, stepping CPU per base step over "
          f"{args.rounds} interleaved rounds (load {os.getloadavg()[0]:.1f} at the end)")
    print("| revision | min µs | median µs | recorded columns |\n|---|---|---|---|")
    for rev, r in res.items():
        print(f"| {rev} | {r['min_us']:.1f} | {r['median_us']:.1f} | {r['columns']} |")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())

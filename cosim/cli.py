"""The ``cosim`` command line: run | info | check | export | view | study.

A master any FMU user can run: it knows no unit of this project. Building the project's
FMUs and its paper report are the workbench's own jobs (``pneusim``, examples/cli.py).

Every user error (a :class:`~cosim.errors.CosimError`) is one line on stderr,
``cosim: error: ...``, and exit status 2 (3 for an isolated FMU that crashed or hung,
:class:`~cosim.errors.SlaveLostError`), without a traceback; warnings go to stderr as
``cosim: warning: ...``. SIGINT and SIGTERM end a run with one line, ``cosim:
interrupted by SIGINT at t = ... s``, and 130 or 143.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import warnings
from pathlib import Path

from . import interrupts
from .algorithm import ALGORITHMS
from .errors import CosimError, SystemDescriptionError, check_writable


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # a value like -1e-3 is a (negative) number, not an option: argparse's own
        # pattern knows only -1 and -1.5, and would say "expected one argument"
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # argparse's own usage errors: also one line, status 2
        raise SystemExit(_fail(message))


_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.I)


def _fail(message: str) -> int:
    print(f"cosim: error: {message}", file=sys.stderr)
    return 2


def _positive(what: str):
    """The type of an option that takes a positive, finite number: ``what`` names it
    in the refusal (``step must be positive, not -0.001``)."""

    def positive(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not value > 0 or not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{what} must be positive, not {text}")
        return value

    positive.__name__ = what  # argparse names the type in some messages
    return positive


def _param(text: str) -> tuple[str, str]:
    name, eq, value = text.partition("=")
    comp, dot, var = name.partition(".")
    if not eq or not dot or not comp or not var or not value:
        raise argparse.ArgumentTypeError(f"{text!r}: expected COMPONENT.VARIABLE=VALUE")
    return name.strip(), value.strip()


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cosim", description="Co-simulation of FMI 2.0 FMUs described by SSP 1.0.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a system (.ssd or .ssp)")
    run.add_argument("system")
    _experiment(run)
    run.add_argument("--stop", type=_positive("stop time"), help="stop time (s)")
    run.add_argument("--out", help="CSV file (a JSON sidecar is written next to it)")
    run.add_argument("--record", action="append", metavar="COMPONENT.VAR")
    run.add_argument("--algorithm", choices=ALGORITHMS, default=ALGORITHMS[0])
    run.add_argument("--plot", help="PNG of the recorded variables (grouped by unit, at "
                     "most 8 panels a file: more go to NAME_2.png, ...)")
    run.add_argument("--plot-vars", action="append", metavar="PATTERN",
                     help="variables to plot (glob, e.g. 'actuator*.p'; default all recorded)")
    run.add_argument("--isolate", metavar="NAME[,NAME]|all",
                     help="run these components' FMUs each in a process of its own: a "
                          "crash or hang of one ends the run cleanly (exit 3)")
    run.add_argument("--step-timeout", type=_positive("step timeout"), metavar="SECONDS",
                     help="kill an isolated FMU that takes longer than this to answer "
                          "a call (a step), and end the run")
    run.add_argument("--allow-nonfinite", action="store_true",
                     help="go on when an output turns NaN or infinite (default: stop there)")
    info = sub.add_parser("info", help="describe an FMU or a system")
    info.add_argument("path")
    check = sub.add_parser("check", help="check a system against its FMUs")
    check.add_argument("system")
    _experiment(check)
    check.add_argument("--algorithm", choices=ALGORITHMS, default=ALGORITHMS[0])
    export = sub.add_parser("export", help="write a system as an .ssp with its FMUs")
    export.add_argument("system")
    export.add_argument("--out", required=True)
    view = sub.add_parser("view", help="an interactive HTML page of a result (.csv, .parquet, "
                          ".md, or a report directory)")
    view.add_argument("result")
    view.add_argument("--out", help="the page (default: beside the result, .html)")
    view.add_argument("--open", action="store_true", help="open the page in a browser")
    study = sub.add_parser("study", help="run a design study (a study file, .toml) on Dask")
    study.add_argument("study")
    study.add_argument("--out", help="results table (.parquet; default out/studies/NAME.parquet)")
    study.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="a running Dask scheduler (default: a local cluster)")
    study.add_argument("--workers", type=_count, help="local worker processes (default 2)")
    study.add_argument("--traces", action="store_true", help="keep each case's time series")
    study.add_argument("--fresh", action="store_true", help="start the table over")
    study.add_argument("--retry-failed", action="store_true", help="run failed cases again")
    study.add_argument("--plot", nargs="?", const="", metavar="PNG",
                       help="a figure of the results (default: beside the table)")
    return p


def _experiment(p) -> None:
    """What ``run`` and ``check`` both take: the step, parameter overrides, --strict."""
    p.add_argument("--step", type=_positive("step"), help="base communication step (s)")
    p.add_argument("--param", type=_param, action="append", default=[],
                   metavar="COMPONENT.VAR=VALUE")
    p.add_argument("--strict", action="store_true",
                   help="refuse a step larger than a component's FMU declares it holds "
                   "at, and a parameter an FMU did not take")


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def main(argv=None) -> int:
    """Entry point of the ``cosim`` console script; returns the exit status.

    An output path that cannot be written (``--out``, ``--plot``) is the user's error,
    an :class:`~cosim.errors.OutputError` raised by its writer: one line naming the
    path and the operating system's reason. Each command checks its outputs before it
    starts (:func:`~cosim.errors.check_writable`). Any other OSError is a bug and
    keeps its traceback.
    """
    with interrupts.handling(), warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _show_warning
        try:
            args = _parser().parse_args(argv)
            return _COMMANDS[args.command](args)
        except (CosimError, KeyboardInterrupt) as exc:
            exc = interrupts.attribute(exc)  # an FMU call a signal cut short: the signal's
            if isinstance(exc, KeyboardInterrupt):
                return _interrupted(exc)
            _fail(str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__)
            return exc.exit_status
        except BrokenPipeError:
            # the reader went away (`cosim info X | head`): not an error of ours; point
            # stdout at /dev/null so the interpreter's final flush does not complain
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0


def entry() -> None:
    """The ``cosim`` process: :func:`main`, then the end of the process without the
    C-level exit handlers of the FMU libraries it loaded.

    An FMU's library may crash in its destructor at ``exit()`` after a run that went
    well (PythonFMU 0.7.0 does, intermittently: "corrupted double-linked list", a
    use-after-free of its interpreter state), turning a completed run into SIGABRT.
    Everything the run made is written by then (the CSV block by block, the sidecar
    whole): so the output streams are flushed, the interpreter's own exit functions
    run (temporary directories, weakref finalizers, logging), non-daemon threads are
    joined, and the process ends with ``os._exit`` and :func:`main`'s status."""
    import atexit
    import threading

    status = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say there
            pass
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    os._exit(status if isinstance(status, int) else 1)


def _interrupted(exc) -> int:
    """A run stopped by a signal: one line, and 128 + the signal's number (130 for
    SIGINT, 143 for SIGTERM), as a shell reports a process the signal ended."""
    at = "" if exc.time is None else f" at t = {exc.time:.9g} s"
    print(f"cosim: interrupted by {exc.signal_name}{at}", file=sys.stderr)
    return exc.exit_status


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"cosim: warning: {message}", file=sys.stderr)


def _run(args) -> int:
    from .api import simulate
    from .guards import describe
    from .text import number

    for path in (args.out, args.plot):  # before the run (simulate checks the sidecar)
        if path is not None:
            check_writable(path)
    if args.out is not None and not args.out.lower().endswith(".csv"):
        raise SystemDescriptionError(f"--out {args.out}: expected a .csv file")
    if args.plot is not None and not args.plot.lower().endswith(".png"):
        raise SystemDescriptionError(f"--plot {args.plot}: expected a .png file")
    res = simulate(args.system, stop=args.stop, step=args.step, params=dict(args.param),
                   record=args.record, algorithm=args.algorithm, out=args.out,
                   progress=True, isolate=args.isolate, step_timeout=args.step_timeout,
                   strict=args.strict, allow_nonfinite=args.allow_nonfinite)
    outside = res.meta.get("warnings", [])
    ended = res.meta.get("terminated_by")
    print(f"{args.system}: {res.samples} samples to t = {res.last_time:.9g} s"
          + (f", ended by component {ended['component']!r} (fmi2Terminated after "
             f"t = {ended['time']:.9g} s)" if ended else "")
          + (f", written to {args.out}" if args.out else "")
          + (f"; outside where the models hold: "
             + ", ".join(f"{describe(w)} {number(w['duration'], 4)} s from t = "
                         f"{number(w['first_time'], 6)} s" for w in outside)
             if outside else ""))
    for name, r in res.meta.get("summary", {}).items():
        print(f"  {name} = {r['text']}" + (f"  ({r['description']})" if r["description"] else ""))
    if args.plot:
        from .plot import write as plot

        pngs, constant = plot(res, args.plot, args.plot_vars)
        print(f"plot written to {', '.join(map(str, pngs))}"
              + (f" ({len(constant)} constant signal(s) left out, listed in the caption)"
                 if constant else ""))
    if not args.out and not args.plot:
        _summary(res)
    return 0


def _summary(res) -> None:
    """Without --out or --plot: each recorded variable's last value, min and max."""
    for name in res.columns[1:]:
        col = res[name]
        if col.dtype == object:  # a String: its last text
            print(f"  {name:<28} last {col[-1]!r}")
            continue
        print(f"  {name:<28} last {col[-1]: .6g}  min {col.min(): .6g}  max {col.max(): .6g}"
              f"  {res.units.get(name, '')}")


def _info(args) -> int:
    from .text import info_text

    print(info_text(args.path))
    return 0


def _check(args) -> int:
    from .api import check
    from .text import check_text

    report = check(args.system, step=args.step, params=dict(args.param),
                   algorithm=args.algorithm, strict=args.strict)
    print(check_text(report))
    if not report.ok:
        print(f"cosim: error: {report.errors[0]}", file=sys.stderr)
        return 2
    return 0


def _export(args) -> int:
    from .resolve import export_ssp

    check_writable(args.out)  # before reading the system
    if not args.out.lower().endswith(".ssp"):
        raise SystemDescriptionError(f"--out {args.out}: expected a .ssp file")
    path, parameter_set = export_ssp(args.system, args.out)
    print(f"written {path}")
    if parameter_set is not None:
        print(f"every parameter binding is in the set {parameter_set!r}: ecos applies it "
              f"with --parameterSet {parameter_set}")
    return 0


def _view(args) -> int:
    from .view import view

    page = view(args.result, args.out)
    print(f"written {page}")
    if args.open:
        import webbrowser

        if not webbrowser.open(page.resolve().as_uri()):
            print(f"cosim: warning: no browser could be started (set BROWSER): open "
                  f"{page.resolve().as_uri()} yourself", file=sys.stderr)
    return 0


def _study(args) -> int:
    from .studies import default_out, read, run_study

    study = read(args.study)
    out = Path(args.out) if args.out else default_out(study)
    plot = None
    if args.plot is not None:
        plot = Path(args.plot) if args.plot else out.with_suffix(".png")
        if plot.suffix.lower() != ".png":
            raise SystemDescriptionError(f"--plot {plot}: expected a .png file")
    res = run_study(study, out, scheduler=args.scheduler, workers=args.workers,
                    traces=args.traces, fresh=args.fresh, retry_failed=args.retry_failed,
                    progress=True, plot=plot, log=lambda s: print(s, flush=True))
    failed = [r for r in res.table.to_pylist() if r["status"] == "failed"]
    print(f"{study.name}: {res.table.num_rows} cases in {out} ({res.done} done, {res.failed} "
          f"failed in {res.wall_s:.1f} s; {res.skipped} were there already)")
    if failed:
        print(f"  {len(failed)} failed, e.g. case {failed[0]['case']}: {failed[0]['error']}")
    if plot is not None:
        print(f"plot written to {plot}")
    return 0


_COMMANDS = {"run": _run, "info": _info, "check": _check, "export": _export,
             "view": _view, "study": _study}

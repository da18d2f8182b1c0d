"""The ``pneusim`` command: the workbench's own jobs, on top of everything.

    pneusim build [--out DIR] [--no-shim] [UNIT ...]   build the project's FMUs
    pneusim paper [--out DIR]                          the paper's scenarios and report

``cosim`` (run, info, check, export) is the master any FMU user can run; it knows
nothing of this project's units or report. These commands need the project's own
sources (``fmus/``, ``examples/``), so they live here, on the top floor, and may use
every layer below. Errors follow ``cosim``'s rules: one line on stderr,
``pneusim: error: ...``, exit status 2, a traceback only for a bug.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.errors import CosimError, check_writable, filling
from fmus.build import BuildError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, status 2
        raise SystemExit(_fail(message))


def _fail(message: str) -> int:
    print(f"pneusim: error: {message}", file=sys.stderr)
    return 2


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pneusim",
                description="The pneusim workbench: build its FMUs, write the paper's report.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    build = sub.add_parser("build", help="build the project's FMUs")
    build.add_argument("--out", default="build/fmus", help="output directory (build/fmus)")
    build.add_argument("--no-shim", action="store_true",
                       help="ship PythonFMU's binary alone (C/C++ hosts then need "
                            "LD_PRELOAD)")
    build.add_argument("units", nargs="*", help="units to build (default: all)")
    paper = sub.add_parser("paper", help="run the paper's scenarios and write the report")
    paper.add_argument("--out", default="out/paper", help="output directory (out/paper)")
    return p


def main(argv=None) -> int:
    """Entry point of the ``pneusim`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (CosimError, BuildError) as exc:
        return _fail(str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__)
    except KeyboardInterrupt:
        return _fail("interrupted")


def _build(args) -> int:
    from fmus.build import build_all

    check_writable(args.out, directory=True)
    with filling(args.out):  # the build's own writes do not name their files
        paths = build_all(Path(args.out), args.units or None, shim=not args.no_shim)
    for path in paths:
        print(path)
    return 0


def _paper(args) -> int:
    from examples.paper import main as paper_main

    check_writable(args.out, directory=True)
    with filling(args.out):  # the pipeline's own writes do not name their files
        paper_main(Path(args.out))
    return 0


_COMMANDS = {"build": _build, "paper": _paper}


if __name__ == "__main__":
    sys.exit(main())

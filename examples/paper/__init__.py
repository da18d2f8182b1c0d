"""The paper's report (``pneusim paper``): scenarios, co-simulation runs, figures, text.

``main(out_dir)`` co-simulates every scenario of :mod:`examples.paper.scenarios` through
the project's master and writes ``out_dir/report.md`` with its PNG figures.
"""
from .pipeline import main

__all__ = ["main"]

"""A run's work grows linearly with its system: counted, not timed.

The master's work before the first step (reading, resolving, ordering, instantiating,
initializing) and after the last (the results' columns and units, freeing) is counted
as the lines of ``cosim/`` that a run executes (``sys.settrace``), for systems of the
kit's Block in chains of ten (``benchmarks.reliability.block_chains``, the systems of
the set-up benchmark) at two sizes. Linear work scales with the size; one loop over
the components or columns inside another does not (the results' units were built once per column: 10,000
components took 16 s to set up and minutes more to end). The seconds are
``make bench``'s (docs/reliability.md).
"""
from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import pytest

import cosim
from benchmarks.reliability import block_chains
from tests import cfmu

COSIM = str(Path(cosim.__file__).parent) + os.sep


def _lines_of_cosim(system) -> tuple[int, object]:
    count = [0]

    def local(frame, event, arg):
        if event == "line":
            count[0] += 1
        return local

    def enter(frame, event, arg):
        return local if frame.f_code.co_filename.startswith(COSIM) else None

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unconnected inputs' warnings
        previous = sys.gettrace()  # a coverage tool's or a debugger's: put back after
        sys.settrace(enter)
        try:
            res = cosim.simulate(system)
        finally:
            sys.settrace(previous)
    return count[0], res


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    return cfmu.build("Block", tmp_path_factory.mktemp("scale"))


def test_the_masters_work_for_a_run_is_linear_in_the_components(block):
    small, big = 50, 400
    _lines_of_cosim(block_chains(10, block))  # the first run's imports are not the system's
    (a, res_a), (b, res_b) = (_lines_of_cosim(block_chains(n, block)) for n in (small, big))
    # the runs are real: the last block of a chain of ten holds the chain's value
    # (y = 0.5 u + 1 from u = 1 at its head: 1.5, 1.75, ... 1 + 0.5 + ... + 0.5**10)
    for res, n in ((res_a, small), (res_b, big)):
        assert len(res.columns) == 1 + 4 * n  # y, x, ramp, n_steps of each
        assert res[f"b{n - 1}.y"][-1] == pytest.approx(2.0 - 0.5 ** 10, rel=1e-12)
    assert b / a < 1.25 * big / small, (a, b, b / a)  # linear: 8 (measured 7.9)

"""A run's work grows linearly with its system: counted, not timed.

The master's work before the first step (reading, resolving, ordering, instantiating,
initializing) and after the last (the results' columns and units, freeing) is counted
as the lines of ``cosim/`` that a run executes (``sys.settrace``), for systems of the
kit's Block in chains of ten (``benchmarks/reliability.py``'s set-up systems) at two
sizes. Linear work scales with the size; one loop over the components or columns
inside another does not (the results' units were built once per column: 10,000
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
from tests import cfmu

COSIM = str(Path(cosim.__file__).parent) + os.sep


def _blocks(n, fmu):
    s = cosim.System(f"blocks_{n}", stop_time=0.002, step=1e-3)
    for i in range(n):  # chains of ten: y = a u + b feeds the next one's u
        s.add_component(f"b{i}", str(fmu), parameters={"a": 0.5, "b": 1.0})
        if i % 10:
            s.connect(f"b{i - 1}.y", f"b{i}.u")
        else:
            s.components[f"b{i}"].parameters["u"] = 1.0
    return s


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
    _lines_of_cosim(_blocks(10, block))  # the first run's imports are not the system's
    (a, res_a), (b, res_b) = (_lines_of_cosim(_blocks(n, block)) for n in (small, big))
    # the runs are real: the last block of a chain of ten holds the chain's value
    # (y = 0.5 u + 1 from u = 1 at its head: 1.5, 1.75, ... 1 + 0.5 + ... + 0.5**10)
    for res, n in ((res_a, small), (res_b, big)):
        assert len(res.columns) == 1 + 4 * n  # y, x, ramp, n_steps of each
        assert res[f"b{n - 1}.y"][-1] == pytest.approx(2.0 - 0.5 ** 10, rel=1e-12)
    assert b / a < 1.25 * big / small, (a, b, b / a)  # linear: 8 (measured 7.9)

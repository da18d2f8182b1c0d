"""A model may end the run (issue 12.2).

FMI 2.0 (§4.2.3): ``fmi2DoStep`` returning fmi2Discard with
``fmi2GetBooleanStatus(fmi2Terminated)`` true is the FMU saying "I am done". The kit's
Terminator (x = t) does that for the step that would pass ``t_end``: the run stops
there with every row up to the last completed step, exit 0, and says who ended it and
when. fmpy's ``simulate_fmu`` stops at the same step (and adds a sample at the FMU's
last successful time, which we leave out: the other components are not there). A
discard without fmi2Terminated stays an error, with the rows so far kept.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys

import fmpy
import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.system import System
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")

T_END = 0.35


@pytest.fixture(scope="module")
def system_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("terminate")
    s = System("ends", stop_time=1.0, step=0.1)
    s.add_component("term", str(cfmu.build("Terminator", d)), parameters={"t_end": T_END})
    s.add_component("sink", str(cfmu.build("Block", d)))
    s.connect("term.x", "sink.u")
    return cosim.save(s, d / "ends.ssd")


def cosim_main(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_a_model_that_ends_the_run_ends_it_with_every_row_so_far(system_file, tmp_path):
    code, out, err = cosim_main("run", system_file, "--out", tmp_path / "r.csv")
    assert (code, err) == (0, "")
    assert out.splitlines()[0] == (
        f"{system_file}: 4 samples to t = 0.3 s, ended by component 'term' (fmi2Terminated "
        f"after t = 0.3 s), written to {tmp_path / 'r.csv'}")
    data = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    ref = fmpy.simulate_fmu(str(system_file.parent / "Terminator.fmu"), stop_time=1.0,
                            step_size=0.1, output_interval=0.1, start_values={"t_end": T_END})
    assert ref["time"][-1] == pytest.approx(T_END)             # fmpy stopped there too
    np.testing.assert_allclose(data["time"], ref["time"][:-1], atol=1e-12)
    np.testing.assert_allclose(data["termx"], ref["x"][:-1], atol=1e-12)
    np.testing.assert_allclose(data["sinkx"], 0.1 * np.cumsum([0, 0, 0.1, 0.2]), atol=1e-12)
    sidecar = json.loads((tmp_path / "r.json").read_text())
    assert sidecar["status"] == "terminated"
    assert sidecar["terminated_by"] == {"component": "term", "time": pytest.approx(0.3),
                                        "last_successful_time": pytest.approx(T_END)}


def test_the_python_loop_ends_the_run_the_same(system_file, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", str(system_file), "--out",
                           str(tmp_path / "p.csv")], capture_output=True, text=True,
                          env={**os.environ, "COSIM_FASTLOOP": "0"})
    assert proc.returncode == 0, proc.stderr
    code, _, _ = cosim_main("run", system_file, "--out", tmp_path / "c.csv")
    assert (tmp_path / "p.csv").read_text() == (tmp_path / "c.csv").read_text()
    assert json.loads((tmp_path / "p.json").read_text())["status"] == "terminated"


def test_the_api_says_who_ended_the_run(system_file):
    res = cosim.simulate(system_file)
    assert res.meta["terminated_by"]["component"] == "term"
    np.testing.assert_allclose(res["time"], [0.0, 0.1, 0.2, 0.3], atol=1e-12)


def test_a_discard_without_terminated_is_an_error_with_the_rows_kept(system_file, tmp_path):
    code, out, err = cosim_main("run", system_file, "--param", "term.terminated=false",
                                "--out", tmp_path / "d.csv")
    assert code == 2
    (line,) = err.splitlines()   # the FMU's reason as logged (its printf arguments: issue 13)
    assert line.startswith("cosim: error: component 'term': fmi2DoStep(h = 0.1 s) returned "
                           "discard at t = 0.3 s: model ends at t = ")
    data = np.genfromtxt(tmp_path / "d.csv", delimiter=",", names=True)
    np.testing.assert_allclose(data["time"], [0.0, 0.1, 0.2, 0.3], atol=1e-12)
    sidecar = json.loads((tmp_path / "d.json").read_text())
    assert sidecar["status"] == "failed" and "terminated_by" not in sidecar


def pythonfmu_ending(fmu):
    """(Run fresh.) A PythonFMU block whose do_step returns False past end_at."""
    s = System("py", stop_time=0.01, step=0.001)
    s.add_component("src", fmu, parameters={"end_at": 0.0055})
    res = cosim.simulate(s, record=["src.ramp"])
    return res["time"].tolist(), res.meta["terminated_by"]


def test_a_pythonfmu_step_refused_ends_the_run(tmp_path):
    """PythonFMU answers a do_step that returns False with fmi2Discard and
    fmi2Terminated true: its model ends the run."""
    from tests.fresh import run_fresh
    from tests.testfmus import build

    fmu = str(build(tmp_path)["CosimTestBlock"])
    times, ended = run_fresh("tests.test_interop_terminate:pythonfmu_ending", fmu)
    np.testing.assert_allclose(times, np.arange(6) * 0.001, atol=1e-15)   # 0 .. 5 ms
    assert ended == {"component": "src", "time": pytest.approx(0.005),
                     "last_successful_time": pytest.approx(0.005)}

"""Numbers that are no numbers (issue 12.7).

A value given to an FMU must be one it can take: ``1e400`` reads as infinity and is
refused like NaN, wherever it comes from (an .ssv, ``--param``, ``params=``, a system
built in code), and so is an Integer outside a C int. Each refusal is one line naming
where the value came from.

An output that turns NaN or infinite during a run (the kit's NanAt: y = t until
``t_bad``, then NaN, +inf or -inf, as a model that divides by zero) stops the run
there by default: one line naming component, variable and time, the rows up to the
last finite step kept (fmpy's ``simulate_fmu`` and y = t give them), the sidecar
``failed``; the value is never handed on to another FMU. ``--allow-nonfinite``
(``allow_nonfinite=True``) goes on. The C loop checks each Real get in C, the Python
loop after each get: both stop at the same place.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys

import fmpy
import numpy as np
import pytest

import cosim
from cosim import resolve, ssp
from cosim.cli import main
from cosim.errors import NonFiniteOutput, SystemDescriptionError
from cosim.system import System
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    d = tmp_path_factory.mktemp("nonfinite")
    return {name: cfmu.build(name, d) for name in ("Block", "Clamp", "NanAt")}


def one(fmu, **parameters):
    s = System("one")
    s.add_component("b", str(fmu), parameters=parameters)
    return s


@pytest.mark.parametrize("text", ["1e400", "-1e400", "nan", "inf"])
def test_an_override_that_is_no_finite_number_is_refused(kit, text):
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.simulate(one(kit["Block"]), stop=0.1, step=0.1, params=[f"b.a={text}"])
    assert str(exc.value) == (f"parameter override b.a={text}: b.a = {float(text)!r} is not "
                              "a finite number")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 1e308 * 10])
def test_a_value_set_in_code_that_is_no_finite_number_is_refused(kit, value):
    report = resolve.resolve(one(kit["Block"], slope=value))
    assert report.errors == [f"parameter binding: b.slope = {value!r} is not a finite number"]


def test_an_ssv_value_that_overflows_is_refused_naming_the_file(kit, tmp_path):
    ssd = ssp.write(one(kit["Block"]), tmp_path / "one.ssd")
    (tmp_path / "big.ssv").write_text(
        f'<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="{ssp.SSV_NS}" version="1.0" '
        'name="big"><ssv:Parameters>\n'
        '<ssv:Parameter name="b.a"><ssv:Real value="1e400"/></ssv:Parameter>\n'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.load(ssd, parameter_sets=[tmp_path / "big.ssv"])
    assert str(exc.value) == (f"{tmp_path / 'big.ssv'}:3: Real value='1e400' is not a "
                              "finite number")


@pytest.mark.parametrize("value", [2**31, -2**31 - 1, 10**20])
def test_an_integer_outside_a_c_int_is_refused(kit, value):
    report = resolve.resolve(one(kit["Clamp"], count=value))
    assert report.errors == [f"parameter binding: b.count = {value} is out of the range of an "
                             "fmi2Integer (-2147483648..2147483647)"]
    assert resolve.resolve(one(kit["Clamp"], count=2**31 - 1)).ok


# -- an output that turns non-finite during a run ------------------------------------

T_BAD = 0.5


def cosim_main(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def nan_system(kit, tmp_path, kind=0):
    """NanAt's y feeds a Block (x = integral of y): the NaN would reach another FMU."""
    s = System("nan", stop_time=1.0, step=0.1)
    s.add_component("bad", str(kit["NanAt"]), parameters={"t_bad": T_BAD, "kind": kind})
    s.add_component("sink", str(kit["Block"]))
    s.connect("bad.y", "sink.u")
    return cosim.save(s, tmp_path / f"nan{kind}.ssd")


@pytest.mark.parametrize("kind, shown", [(0, "nan"), (1, "inf"), (2, "-inf")])
def test_an_output_that_turns_non_finite_stops_the_run_with_the_rows_so_far(
        kit, tmp_path, kind, shown):
    ssd = nan_system(kit, tmp_path, kind)
    code, out, err = cosim_main("run", ssd, "--out", tmp_path / "r.csv")
    assert code == 2
    assert err.splitlines() == [
        f"cosim: error: component 'bad': output y = {shown} at t = 0.5 s is not a finite "
        "number; the run stops there (--allow-nonfinite lets it go on)"]
    data = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    ref = fmpy.simulate_fmu(str(kit["NanAt"]), stop_time=1.0, step_size=0.1,
                            output_interval=0.1, start_values={"t_bad": T_BAD, "kind": kind})
    np.testing.assert_allclose(data["time"], ref["time"][:5], atol=1e-12)   # 0 .. 0.4 s
    np.testing.assert_allclose(data["bady"], ref["y"][:5], atol=1e-12)
    np.testing.assert_allclose(data["bady"], data["time"], atol=1e-12)     # y = t
    assert not np.isfinite(ref["y"][5])                                    # fmpy: at 0.5
    # x = integral of y held over each step: 0.1 (0 + 0.1 + 0.2 + 0.3) at 0.4 s
    assert data["sinkx"][-1] == pytest.approx(0.06, abs=1e-12)
    sidecar = json.loads((tmp_path / "r.json").read_text())
    assert sidecar["status"] == "failed" and "output y = " in sidecar["error"]


def test_allow_nonfinite_goes_on_as_fmpy_does(kit, tmp_path):
    ssd = nan_system(kit, tmp_path)
    code, out, err = cosim_main("run", ssd, "--allow-nonfinite", "--out", tmp_path / "a.csv")
    assert (code, err) == (0, "")
    data = np.genfromtxt(tmp_path / "a.csv", delimiter=",", names=True)
    ref = fmpy.simulate_fmu(str(kit["NanAt"]), stop_time=1.0, step_size=0.1,
                            output_interval=0.1, start_values={"t_bad": T_BAD})
    np.testing.assert_allclose(data["time"], ref["time"], atol=1e-12)       # all 11 rows
    np.testing.assert_array_equal(np.isnan(data["bady"]), np.isnan(ref["y"]))
    np.testing.assert_allclose(data["bady"][:5], ref["y"][:5], atol=1e-12)
    assert np.isnan(data["sinkx"][-1])                                      # handed on
    res = cosim.simulate(ssd, allow_nonfinite=True)
    assert len(res["time"]) == 11 and np.isnan(res["bad.y"][-1])


def test_a_recorded_output_nobody_reads_stops_it_too_and_the_api_raises(kit, tmp_path):
    s = System("alone", stop_time=1.0, step=0.1)
    s.add_component("bad", str(kit["NanAt"]), parameters={"t_bad": 0.55, "kind": 1})
    with pytest.raises(NonFiniteOutput) as exc:
        cosim.simulate(s)
    assert (exc.value.component, exc.value.variable) == ("bad", "y")
    assert (exc.value.time, exc.value.value) == (pytest.approx(0.6), math.inf)
    s.components["bad"].parameters["t_bad"] = 0.95  # the shortened last step, 0.9 .. 0.95
    with pytest.raises(NonFiniteOutput) as exc:
        cosim.simulate(s, stop=0.95)
    assert exc.value.time == pytest.approx(0.95)


def test_an_output_without_a_value_from_the_start_is_recorded_as_it_is(kit, tmp_path):
    """What is checked is an output that *turns* NaN: one that has none from the start
    and feeds nobody (a table's column it has no data for) is recorded as it is; fed
    to another FMU, it is refused after initialization, naming where it goes."""
    s = System("alone", stop_time=0.3, step=0.1)
    s.add_component("bad", str(kit["NanAt"]), parameters={"t_bad": 0.0})
    res = cosim.simulate(s)
    assert len(res["time"]) == 4 and np.isnan(res["bad.y"]).all()
    np.testing.assert_array_equal(res["bad.z"], 1.0)
    s.add_component("sink", str(kit["Block"]))
    s.connect("bad.y", "sink.u")
    with pytest.raises(cosim.CosimError) as exc:
        cosim.simulate(s)
    assert str(exc.value).startswith("after initialization, output bad.y = nan feeds sink.u")


def test_the_c_and_the_python_loop_stop_at_the_same_place(kit, tmp_path):
    from cosim import algorithm

    ssd = nan_system(kit, tmp_path)
    plan_kind = algorithm.executor_for  # the plan is all raw Real calls: the C loop runs it
    seen = []
    algorithm.executor_for = lambda plan, fast=True: seen.append(plan_kind(plan, fast)) \
        or seen[-1]
    try:
        code, _, err_c = cosim_main("run", ssd, "--out", tmp_path / "c.csv")
    finally:
        algorithm.executor_for = plan_kind
    assert [e.kind for e in seen] == ["C"]
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", str(ssd), "--out",
                           str(tmp_path / "p.csv")], capture_output=True, text=True,
                          env={**os.environ, "COSIM_FASTLOOP": "0"})
    assert (proc.returncode, proc.stderr) == (code, err_c)
    assert (tmp_path / "p.csv").read_text() == (tmp_path / "c.csv").read_text()

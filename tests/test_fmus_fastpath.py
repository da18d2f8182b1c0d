"""The shim's fast path: Real gets and sets served from the unit's value array.

``fmus/shim/shim.c`` answers ``fmi2GetReal`` and ``fmi2SetReal`` of inputs without
entering PythonFMU, calls the unit's ``_sync`` itself when the flags in the array say
outputs are stale, and steps through the unit's ``_fast_step`` (``fmus/base.py``). What
must hold, checked here against independent numbers: the calls really bypass PythonFMU
(counted on the unit's class), a feedthrough output follows the inputs set last (eqs
1-2 in closed form), a restored FMU state and a reset instance are what the fast path
reads, an output computation or a step that fails is reported with the model's message,
and whole runs are bit-identical to a build without the shim, where every call goes
through PythonFMU.
"""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys

import pytest
from fmpy import read_model_description

from tests import fmu_tasks
from tests.fresh import ROOT, run_fresh

SYSTEM_UNITS = ("Road", "Tyre", "QuarterCar", "LqrQuarterCar", "PressureController",
                "PneumaticActuator", "Reservoir", "HalfCarRoll", "LqrHalfCar", "Manoeuvre")


@pytest.fixture(scope="module")
def shim_dir(tmp_path_factory):
    return fmu_tasks.build_once(tmp_path_factory.getbasetemp())


@pytest.fixture(scope="module")
def plain_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("plain")
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(out),
                           "--no-shim", *SYSTEM_UNITS], cwd=str(ROOT),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def runs(shim_dir, plain_dir):
    return {kind: run_fresh("tests.fastpath_tasks:quarter_car", str(d / "QuarterCar.fmu"))
            for kind, d in (("shim", shim_dir), ("plain", plain_dir))}


def test_real_gets_input_sets_and_steps_bypass_pythonfmu_with_the_shim(runs):
    shim, plain = runs["shim"], runs["plain"]

    def calls(run, phase):
        return {"get_real": run[phase]["get_real"], "set_real": run[phase]["set_real"],
                "steps": run[phase]["_fast_step"]}
    # the parameter set goes to PythonFMU in both builds (it rebuilds the model) ...
    assert calls(shim, "after_param") == calls(plain, "after_param") == \
        {"get_real": 0, "set_real": 1, "steps": 0}
    # ... every later get and input set bypasses Python, a step calls _fast_step
    for phase in ("after_inputs", "after_steps", "after_state_gets", "after_feedthrough"):
        steps = 0 if phase == "after_inputs" else 20
        assert calls(shim, phase) == {"get_real": 0, "set_real": 1, "steps": steps}, phase
    assert shim["reset_calls"] == {"get_real": 0, "set_real": 0, "_fast_step": 0}
    # without it each of them is a Python call (the counting itself is real)
    assert plain["after_inputs"]["set_real"] == 2
    assert plain["after_state_gets"]["get_real"] == 2      # the parameters, the states
    assert calls(plain, "after_feedthrough") == {"get_real": 4, "set_real": 3, "steps": 0}


def test_the_last_successful_time_is_that_of_the_steps_made(runs):
    # 20 steps of 1 ms from 0: PythonFMU notes 0.02 s; the shim's steps bypass that note
    # and answer fmi2GetRealStatus(fmi2LastSuccessfulTime) themselves
    for kind in ("shim", "plain"):
        status, t = runs[kind]["last_successful_time"]
        assert status == 0 and t == pytest.approx(0.02, rel=1e-12), kind


def test_a_state_of_another_length_is_refused_not_written_over_the_array():
    from fmus.tyre import Tyre

    slave = Tyre(instance_name="t", resources=None)
    state = slave._get_fmu_state()
    state["_reals"] = state["_reals"][:-1]
    with pytest.raises(ValueError, match="an FMU state of"):
        slave._set_fmu_state(state)


@pytest.mark.parametrize("kind", ["shim", "plain"])
def test_feedthrough_outputs_follow_the_inputs_set_last(runs, kind):
    r = runs[kind]
    p = r["params"]
    zs, vs, zu, vu, defl, rate = r["states"]
    assert defl == pytest.approx(zs - zu, rel=1e-12, abs=1e-18)
    assert rate == pytest.approx(vs - vu, rel=1e-12, abs=1e-18)
    # eqs (1)-(2) at the state read, with the forces set after it
    F_tyre, F_act = -800.0, 250.0
    spring = p["ks"] * (zs - zu) + p["bs"] * (vs - vu)
    a_s = (-spring + F_act) / p["Ms"]
    a_u = (spring - F_act + F_tyre) / p["Mu"]
    assert r["accel"] == pytest.approx([a_s, a_u], rel=1e-12)
    # the states do not feed through: a set leaves them as they were
    assert r["states_again"] == r["states"][:4]


@pytest.mark.parametrize("kind", ["shim", "plain"])
def test_a_restored_state_and_a_reset_instance_are_what_a_get_reads(runs, kind, shim_dir):
    r = runs[kind]
    assert r["moved"] != r["restored"][:2]
    assert r["restored"] == r["states"][:4]
    md = read_model_description(str(shim_dir / "QuarterCar.fmu"))
    ms_default = float(next(v.start for v in md.modelVariables if v.name == "Ms"))
    assert ms_default != 400.0
    assert r["after_reset"] == [0.0, 0.0, ms_default]


def test_an_output_that_cannot_be_computed_is_reported_by_pythonfmu(shim_dir):
    out = run_fresh("tests.fastpath_tasks:failing_sync",
                    str(shim_dir / "PressureController.fmu"))
    assert out["ok"] == [pytest.approx(450e3 / 90e3, rel=1e-12)]  # eq (12) inverted, at rest
    assert out["status"] >= 3                  # fmi2Error or fmi2Fatal
    assert out["calls"]["get_real"] == 1       # the shim's _sync failed: PythonFMU's get ran
    assert any("chamber volume not positive" in m for _, m in out["messages"])


@pytest.mark.parametrize("kind", ["shim", "plain"])
def test_a_failing_step_is_an_error_with_the_model_message(kind, shim_dir, plain_dir):
    d = shim_dir if kind == "shim" else plain_dir
    out = run_fresh("tests.fastpath_tasks:failing_step", str(d / "PneumaticActuator.fmu"))
    # the model's one-line error: fmi2Error on the shim's path (this instance stops, no
    # other is harmed); PythonFMU alone reports every raise as fmi2Fatal
    assert out["status"] == (3 if kind == "shim" else 4)
    # the model's one-line error reached the host's logger, as an error, in both builds
    assert (3, "inst: PneumaticActuator: chamber volume not positive: defl = -0.25 m "
               "<= -h0 = -0.1 m") in out["messages"]


def test_the_shim_is_compiled_with_the_contract_of_fmus_base():
    """The fast path's names and numbers are written once, in fmus/base.py: the header
    the shim is compiled with comes from there, and shim.c spells none of them."""
    import re

    from fmus import base
    from fmus.shim import SOURCE, contract_header

    header = dict(re.findall(r"^#define (\w+) (\S+)", contract_header(), re.M))
    assert header["FAST_INTERFACE"] == f"{base.FAST_INTERFACE}L"
    for name in ("FLAG_SLOTS", "FAST_REAL", "FAST_INPUT", "FAST_FEEDTHROUGH"):
        assert int(header[name]) == getattr(base, name), name
    # the array is [n values][flags]: base's negative indices, the shim's offsets after n
    assert int(header["SLOT_DIRTY"]) - base.FLAG_SLOTS == base.DIRTY
    assert int(header["SLOT_STALE"]) - base.FLAG_SLOTS == base.STALE
    assert header["SYNC_METHOD"] == '"_sync"' and header["STEP_METHOD"] == '"_fast_step"'
    shim = SOURCE.read_text()
    assert '"_sync"' not in shim and '"_fast_step"' not in shim
    assert not re.search(r"#define (FAST_|SLOT_|FLAG_)", shim)
    for name in header:
        if not name.startswith("PNEUSIM_SHIM"):
            assert re.search(rf"\b{name}\b", shim), f"shim.c does not use {name}"


def test_a_unit_of_another_interface_gets_no_fast_path_and_the_host_a_warning(
        tmp_path, plain_dir):
    """A shim that speaks another FAST_INTERFACE than the unit (a unit and a shim from
    different sources) serves nothing itself: every call goes to PythonFMU, with the
    same numbers, and the host's logger says why, once per instance."""
    from fmus.shim import fast_path_contract, shim_fmu

    other = shim_fmu(plain_dir / "QuarterCar.fmu", tmp_path / "QuarterCar.fmu",
                     contract=dict(fast_path_contract(), interface=999))
    mismatched = run_fresh("tests.fastpath_tasks:few_steps", str(other))
    plain = run_fresh("tests.fastpath_tasks:few_steps", str(plain_dir / "QuarterCar.fmu"))
    warnings = [m for m in mismatched["messages"] if "fast-path interface" in m[1]]
    assert warnings == [(1, "pneusim shim: the unit speaks fast-path interface 1, this "
                            "shim 999: every call goes through PythonFMU (rebuild the "
                            "FMU)")]
    assert not plain["messages"]
    assert mismatched["calls"] == plain["calls"] == \
        {"get_real": 1, "set_real": 3, "_fast_step": 0}
    assert mismatched["values"] == plain["values"]


def _ssd(tmp_path, name, fmu_dir):
    text = (ROOT / "examples" / f"{name}.ssd").read_text()
    path = tmp_path / f"{name}_{fmu_dir.name}.ssd"
    path.write_text(text.replace("../build/fmus/", f"{fmu_dir.as_posix()}/"))
    return path


@pytest.mark.parametrize("name", ["quarter_car_pneumatic", "half_car_pneumatic"])
def test_runs_with_and_without_the_shim_are_bit_identical(tmp_path, shim_dir, plain_dir,
                                                          name):
    a = run_fresh("tests.fastpath_tasks:example_run", str(_ssd(tmp_path, name, shim_dir)),
                  2.0)
    b = run_fresh("tests.fastpath_tasks:example_run", str(_ssd(tmp_path, name, plain_dir)),
                  2.0)
    assert a.keys() == b.keys() and len(a["time"]) == 2001
    moving = [c for c in a if c != "time" and max(a[c]) != min(a[c])]
    assert len(moving) > 10
    assert a == b


def _units_with_inputs():
    """(unit, class) of every unit that has Real inputs (the others have nothing to set)."""
    from fmus.registry import UNITS
    out = []
    for unit, module in sorted(UNITS.items()):
        cls = getattr(importlib.import_module(f"fmus.{module}"), unit)
        if any(v.causality == "input" and v.type == "Real" for v in cls.VARIABLES):
            out.append(pytest.param(cls, id=unit))
    return out


@pytest.mark.parametrize("cls", _units_with_inputs())
def test_outputs_declared_without_inputs_do_not_change_when_inputs_are_set(cls):
    """The fast path serves such outputs after an input set without recomputing them,
    which is right only if ``depends`` is truthful: recomputing everything must give
    the same values, and the feedthrough ones (``compute_feedthrough``) must equal a
    full recomputation too."""
    from fmus.base import DIRTY

    slave = cls(instance_name="t", resources=None)
    slave.setup_experiment(0.0)
    slave.exit_initialization_mode()
    slave.do_step(0.0, 1e-3)
    inputs = [(vr, v) for vr, v in enumerate(cls.VARIABLES)
              if v.causality == "input" and v.type == "Real"]
    outputs = [(vr, v) for vr, v in enumerate(cls.VARIABLES)
               if v.causality == "output" and v.type == "Real"]
    out_vrs = [vr for vr, _ in outputs]
    before = slave.get_real(out_vrs)
    # every input moved away from its start (each by another amount), in its range
    slave.set_real([vr for vr, _ in inputs],
                   [1.1 * v.start + 0.01 * (i + 1) for i, (_, v) in enumerate(inputs)])
    served = {v.name: slave._reals[vr] for vr, v in outputs if not v.depends}
    synced = dict(zip([v.name for _, v in outputs], slave.get_real(out_vrs)))
    slave._reals[DIRTY] = 1.0          # force a full recomputation
    full = dict(zip([v.name for _, v in outputs], slave.get_real(out_vrs)))
    assert {n: synced[n] for n in served} == served
    assert synced == full
    if any(v.depends for _, v in outputs):   # the inputs set did reach the outputs
        assert list(synced.values()) != before


def _interrupted(tmp_path, fmu_dir, where, loop, exc="SIGINT"):
    """A ``cosim run`` of the passive quarter car interrupted at the car's 5th step."""
    ssd = _ssd(tmp_path, "quarter_car_passive", fmu_dir)
    out = tmp_path / f"{where}_{loop}_{exc}.csv"
    driver = ("import sys; from tests.fastpath_tasks import interrupted_cosim; "
              f"sys.exit(interrupted_cosim({where!r}, sys.argv[1:], exc={exc!r}))")
    env = dict(os.environ, PYTHONPATH=str(ROOT), COSIM_FASTLOOP="1" if loop == "C" else "0")
    proc = subprocess.run([sys.executable, "-c", driver, "run", str(ssd), "--stop", "0.05",
                           "--out", str(out)], cwd=str(ROOT), env=env,
                          capture_output=True, text=True, timeout=120)
    sidecar = out.with_suffix(".json")
    status = json.loads(sidecar.read_text()).get("status") if sidecar.exists() else None
    return proc, proc.stdout.strip().splitlines()[-1], status


@pytest.mark.parametrize("loop", ["C", "Python"])
@pytest.mark.parametrize("where, method", [("step", "_fast_step"), ("sync", "_sync")])
def test_a_sigint_inside_a_units_python_is_the_masters_interrupt(tmp_path, shim_dir,
                                                                 loop, where, method):
    """Ctrl-C arriving while a unit's Python runs under the shim (its fmi2DoStep, or its
    fmi2GetReal of a stale output: the units' Python is most of a step's time) must
    reach the master as an interrupt, as one arriving in the master's own code does,
    not as a model error ("fmi2DoStep returned fatal"): the shim hands the
    KeyboardInterrupt back to the host."""
    unit, passed, unit_status = _interrupted(tmp_path, shim_dir, where, loop)
    master, _, master_status = _interrupted(tmp_path, shim_dir, "master", loop)
    # cosim run's handler raises cosim.interrupts.Interrupted, a KeyboardInterrupt
    assert passed == f"passed through: ['{method}: Interrupted'] after 5 steps"
    assert "fatal" not in unit.stderr and "Traceback" not in unit.stderr, unit.stderr
    # the same ending either way (cosim.interrupts): one line naming the signal (and the
    # time the run had reached, which differs), exit 130, the sidecar interrupted
    ending = [p.stderr.splitlines()[-1].split(" at t = ")[0] for p in (unit, master)]
    assert ending == ["cosim: interrupted by SIGINT"] * 2, (unit.stderr, master.stderr)
    assert unit.returncode == master.returncode == 130
    assert unit_status == master_status == "interrupted"


def test_a_system_exit_inside_a_units_step_exits_the_host(tmp_path, shim_dir):
    """sys.exit(7) in a unit's step (a SIGTERM handler of the host that exits, say)
    ends the host with status 7, as it would outside the FMU."""
    proc, passed, _ = _interrupted(tmp_path, shim_dir, "step", "C", exc="exit")
    assert passed == "passed through: ['_fast_step: SystemExit'] after 5 steps"
    assert proc.returncode == 7, proc.stderr
    assert "fatal" not in proc.stderr

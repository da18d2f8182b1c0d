"""Life-cycle stress of our FMUs: no heap corruption, no reference drift, clean exits.

Every task runs in a child interpreter (``tests.fresh.run_fresh``) with CPython's debug
allocator and glibc's malloc checks, so that a double free or a write to freed memory
aborts the child (``FreshProcessError`` carries its exit status) instead of corrupting
the heap silently, as the intermittent "corrupted double-linked list" did. The checks
are independent of our code: the exit status of the process, the reference count of a
dict (must not fall as instances come and go), bit identity of a replay from a restored
state, and run-to-run equality of whole simulations.
"""
from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from tests.fresh import ROOT, run_fresh

#: CPython's debug hooks (guard bytes, freed memory filled with 0xDD) and glibc's
#: checked malloc with freed chunks overwritten, so a use-after-free shows at once.
MALLOC_ENV = {"PYTHONMALLOC": "debug", "MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"}
UNITS = ("Tyre", "QuarterCar", "PneumaticActuator", "Reservoir", "PressureController")


def _build(out, shim):
    cmd = [sys.executable, "-m", "fmus.build", "--out", str(out)] + \
        ([] if shim else ["--no-shim"]) + list(UNITS) + ["Road", "LqrQuarterCar"]
    proc = subprocess.run(cmd, cwd=str(ROOT), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module", params=["shim", "plain"])
def fmu_dir(request, tmp_path_factory):
    return _build(tmp_path_factory.mktemp(f"lifecycle_{request.param}"),
                  request.param == "shim")


def test_interleaved_cycles_keep_the_heap_and_the_entry_dict_intact(fmu_dir):
    fmus = [str(fmu_dir / f"{u}.fmu") for u in UNITS]
    out = run_fresh("tests.lifecycle_tasks:churn", fmus, rounds=6, per_unit=3,
                    env=MALLOC_ENV, timeout=120)
    assert out["cycles"] == 6 * 3 * len(UNITS)
    assert out["replay_equal"]
    for unit, refs in out["refs"].items():
        # PythonFMU releases one reference per instantiation that it never took; the
        # entry module takes one back each time. A falling count frees the dict.
        assert refs == [refs[0]] * len(refs), f"{unit}: entry dict refcount drifts {refs}"


def test_fatal_instance_is_left_alone_and_the_process_keeps_working(fmu_dir):
    out = run_fresh("tests.lifecycle_tasks:fatal_then_continue",
                    str(fmu_dir / "PressureController.fmu"), rounds=4,
                    env=MALLOC_ENV, timeout=120)
    assert len(out["fatal"]) == 4 and all("returned fatal" in m for m in out["fatal"])
    # v_reg of a healthy controller at rest (the FMU's start values: F_des = 0, p at
    # Patm + Pbias, no deflection) after one step: p = p_des and nothing moves, so eq (22)
    # asks no flow, AP = 0, and eq (12) inverted gives Vreg = (p − Patm)/(90 kPa/V) =
    # 450 kPa / 90 kPa/V = 5 V, the same in every round.
    assert len(set(out["after"])) == 1
    assert out["after"][0] == pytest.approx(450e3 / 90e3, rel=1e-12)


def _systems(tmp_path, fmu_dir):
    """The pneumatic quarter car as .ssd on ``fmu_dir`` and as the exported .ssp."""
    ssd = tmp_path / "qcp.ssd"
    text = (ROOT / "examples" / "quarter_car_pneumatic.ssd").read_text()
    ssd.write_text(text.replace("../build/fmus/", f"{fmu_dir.as_posix()}/"))
    ssp = tmp_path / "qcp.ssp"
    proc = subprocess.run([sys.executable, "-m", "cosim", "export", str(ssd), "--out",
                           str(ssp)], cwd=str(ROOT), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return ssd, ssp


def test_whole_runs_repeat_in_one_process(tmp_path, fmu_dir):
    ssd, ssp = _systems(tmp_path, fmu_dir)
    runs = run_fresh("tests.lifecycle_tasks:simulate_many", [str(ssd), str(ssp)],
                     repeats=2, stop=0.05, env=MALLOC_ENV | {"COSIM_CACHE": str(tmp_path)},
                     timeout=180)
    assert len(runs) == 4
    by_system = {}
    for system, rows, last in runs:
        by_system.setdefault(system, []).append((rows, last))
    for system, results in by_system.items():
        assert results[0] == results[1], f"{system}: a second run in the process differs"
    # the archive runs the same FMUs, so it must give the .ssd's numbers
    assert by_system[str(ssd)][0] == by_system[str(ssp)][0]


@pytest.mark.parametrize("fmu_dir", ["shim"], indirect=True)
def test_exported_ssp_runs_repeatedly_in_fresh_processes(tmp_path, fmu_dir):
    _, ssp = _systems(tmp_path, fmu_dir)
    results = [run_fresh("tests.lifecycle_tasks:simulate_many", [str(ssp)], repeats=1,
                         stop=0.05, env=MALLOC_ENV | {"COSIM_CACHE": str(tmp_path),
                                                      "MALLOC_PERTURB_": str(p)},
                         timeout=120)
               for p in (1, 85, 170)]
    assert results[0] == results[1] == results[2]
    shutil.rmtree(tmp_path / "ssp", ignore_errors=True)

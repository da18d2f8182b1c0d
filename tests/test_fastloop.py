"""The master's inner loop in C (``cosim/fastloop.c``) against its Python loop.

The C loop must make the same FMI calls in the same order with the same arithmetic as
the Python loop of ``cosim.algorithm`` (``COSIM_FASTLOOP=0`` runs that one): every
recorded value equal to the last bit, for single- and multi-rate systems, Gauss-Seidel
and Jacobi, Real, Integer and Boolean outputs, and the same error (component, call,
time) and the same rows written before it when a step or a get fails. Each run is a
child process; each child reports whether the C loop did run, so that a comparison of
the Python loop with itself cannot pass for one of the two loops.
"""
from __future__ import annotations

import pytest

import ctypes

from cosim import fastloop
from tests import fmu_tasks
from tests.fresh import ROOT, run_fresh
from tests.testfmus import build as build_test_fmus

PYTHON_LOOP = {"COSIM_FASTLOOP": "0"}


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    return str(build_test_fmus(tmp_path_factory.mktemp("blocks"))["CosimTestBlock"])


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return fmu_tasks.build_once(tmp_path_factory.getbasetemp())


def both(target, *args, **kwargs):
    c = run_fresh(target, *args, **kwargs)
    py = run_fresh(target, *args, env=PYTHON_LOOP, **kwargs)
    assert c["compiled"] is True, "the C loop did not run"
    assert py["compiled"] is False
    return c, py


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_multi_rate_blocks_give_the_python_loops_numbers_bit_for_bit(block, algorithm):
    c, py = both("tests.fastloop_tasks:blocks", block, algorithm)
    assert c["columns"]["integ.u"] == c["columns"]["gain.y"]  # held, not transformed
    cols = c["columns"]
    assert len(cols["time"]) == 14
    # the run did something at every rate: gain holds over 2 ms, fine sub-steps 0.5 ms
    assert cols["gain.n_steps"][-1] == 7 and cols["fine.n_steps"][-1] == 26  # 6 + [12, 13)
    assert cols["integ.last_h"][-1] == pytest.approx(1e-3, rel=1e-12)
    assert len(set(cols["gain.positive"])) == 2          # the Boolean changes on the way
    assert c["columns"] == py["columns"]


def test_a_linear_transformation_gives_the_python_loops_numbers_bit_for_bit(block):
    # u = 1.7 y - 0.3 in C as numpy computes it: a product and a sum, each rounded
    c, py = both("tests.fastloop_tasks:blocks", block, transform=(1.7, -0.3))
    y, u = c["columns"]["gain.y"], c["columns"]["integ.u"]
    assert u == [1.7 * v - 0.3 for v in y]   # the same two roundings in Python
    assert len(set(u)) > 5
    assert c["columns"] == py["columns"]


#: every example system, over a window where its inputs act (the bump at 0.5 s; the
#: half car's manoeuvre); the hand-written C units' through SSP unit conversions
EXAMPLES = {"quarter_car_passive": 1.0, "quarter_car_lqr": 1.0, "quarter_car_pneumatic": 1.5,
            "half_car_passive": 3.0, "half_car_lqr": 3.0, "half_car_pneumatic": 3.0,
            "quarter_car_lqr_thirdparty_tyre": 1.0, "quarter_car_lqr_thirdparty_vehicle": 1.0}


def test_example_systems_give_the_python_loops_numbers_bit_for_bit(tmp_path, fmu_dir):
    from examples.thirdparty import build as thirdparty

    theirs = tmp_path / "thirdparty"
    thirdparty.build_all(theirs)
    runs = []
    for name, stop in EXAMPLES.items():
        text = (ROOT / "examples" / f"{name}.ssd").read_text()
        ssd = tmp_path / f"{name}.ssd"
        ssd.write_text(text.replace("../build/fmus/", f"{fmu_dir.as_posix()}/")
                       .replace("../build/thirdparty/", f"{theirs.as_posix()}/"))
        runs.append((str(ssd), stop))
    c, py = both("tests.fastloop_tasks:examples", runs)
    assert sorted(c["columns"]) == sorted(EXAMPLES)
    for name, columns in c["columns"].items():
        moving = [n for n, v in columns.items() if max(v) != min(v)]
        assert len(moving) > 5, name
        assert columns == py["columns"][name], name


def test_a_failing_step_gives_the_same_error_and_rows(block, tmp_path):
    c, py = both("tests.fastloop_tasks:blocks", block, fail_at=0.0075,
                 csv=str(tmp_path / "run.csv"))
    assert c["error"] == py["error"]
    assert "'integ'" in c["error"] and "fmi2DoStep" in c["error"] and "t = 0.007 s" in c["error"]
    assert c["csv"] == py["csv"] and len(c["csv"].splitlines()) == 1 + 8   # 0 .. 7 ms


def test_a_failing_get_gives_the_same_error_and_rows(block, tmp_path):
    c, py = both("tests.fastloop_tasks:blocks", block, fail_get_at=0.006,
                 csv=str(tmp_path / "run.csv"))
    assert c["error"] == py["error"]
    assert "'gain'" in c["error"] and "fmi2GetReal" in c["error"]
    assert "y asked at t = 0.006 s" in c["error"]
    assert c["csv"] == py["csv"] and len(c["csv"].splitlines()) == 1 + 6   # 0 .. 5 ms


def test_every_observer_sees_every_sample_in_order(block):
    # 600 steps: the C loop's blocks of 256 samples, then the Python loop's last step
    c, py = both("tests.fastloop_tasks:observers_see_every_sample", block)
    for r in (c, py):
        assert r["error"] is None
        assert len(r["time"]) == 601 and r["time"][-1] == pytest.approx(0.6, abs=1e-12)
        assert r["duck"] == r["sub"] == r["time"]           # each sample once, in order
        assert r["sub_x"] == r["ramp"]
        assert r["ramp"] == pytest.approx([2.0 * t for t in r["time"]], abs=1e-12)
    assert c["time"] == py["time"] and c["ramp"] == py["ramp"]


def test_without_a_compiler_the_python_loop_runs_and_gives_the_same_numbers(block, tmp_path):
    # a fresh cache (nothing compiled yet) and no C compiler: the run falls back, silently
    no_cc = {"CC": str(tmp_path / "no-such-cc"), "COSIM_CACHE": str(tmp_path / "cache")}
    fallback = run_fresh("tests.fastloop_tasks:blocks", block, env=no_cc)
    c = run_fresh("tests.fastloop_tasks:blocks", block)
    assert fallback["compiled"] is False and c["compiled"] is True
    assert not list((tmp_path / "cache").glob("fastloop-*.so"))
    assert fallback["columns"] == c["columns"]


def test_a_cache_others_can_write_to_is_not_loaded_from(tmp_path):
    import os

    cache = tmp_path / "cache"
    cache.mkdir()
    first = run_fresh("tests.fastloop_tasks:loaded_library", env={"COSIM_CACHE": str(cache)})
    assert first.startswith(str(cache))                  # compiled there, then kept
    assert run_fresh("tests.fastloop_tasks:loaded_library",
                     env={"COSIM_CACHE": str(cache)}) == first
    os.chmod(cache, 0o777)                               # now anyone could have replaced it
    elsewhere = run_fresh("tests.fastloop_tasks:loaded_library",
                          env={"COSIM_CACHE": str(cache)})
    assert elsewhere is not None and not elsewhere.startswith(str(cache))


def test_the_c_structs_match_their_ctypes_mirrors_and_a_difference_is_named():
    lib = fastloop.library()
    assert lib is not None
    assert fastloop.layout_mismatch(lib) is None

    class Old(ctypes.Structure):  # the stepper before it had the slave's time
        _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("period", ctypes.c_longlong)]

    class Swapped(ctypes.Structure):  # the same fields, two of them in another order
        _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("time", ctypes.c_void_p),
                    ("period", ctypes.c_longlong)]

    assert fastloop.layout_mismatch(lib, {**fastloop.MIRRORS, "Stepper": Old}) == (
        "fastloop.c has Stepper.time, its ctypes mirror in cosim/fastloop.py has not")
    assert fastloop.layout_mismatch(lib, {**fastloop.MIRRORS, "Stepper": Swapped}) == (
        "the offset of Stepper.period is 16 in fastloop.c but 24 in its ctypes mirror "
        "in cosim/fastloop.py")


def test_a_layout_mismatch_refuses_the_c_loop_with_a_warning(monkeypatch):
    class Old(ctypes.Structure):
        _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("period", ctypes.c_longlong)]

    monkeypatch.setattr(fastloop, "MIRRORS", {**fastloop.MIRRORS, "Stepper": Old})
    monkeypatch.setattr(fastloop, "_tried", False)
    monkeypatch.setattr(fastloop, "_lib", None)
    with pytest.warns(RuntimeWarning, match=r"has Stepper.time, .* the C loop is not used"):
        assert fastloop.library() is None

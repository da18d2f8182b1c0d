"""The libpython shim: a PythonFMU FMU runs in a C host with no Python and no environment.

Independent reference: the probe FMU integrates a constant input, y = u·t exactly, and
reports scipy's gamma(5) = 4! = 24.
"""
from __future__ import annotations

import os
import shutil
import zipfile

import pytest
from fmpy import read_model_description

from fmus.shim import REAL_LIBRARY, ShimError, find_python_library, find_site_packages, \
    shim_fmu
from tests import interop_tasks as tasks
from tests.fresh import run_fresh

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc to build the shim")]

H, N, U = 0.01, 100, 2.5


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The plain PythonFMU probe FMU, its modelDescription and a compiled C host."""
    d = tmp_path_factory.mktemp("probe")
    fmu = tasks.build_probe_fmu(d)
    host = tasks.compile_c([tasks.NATIVE / "host.c"], d / "host", shared=False)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, md.guid, vr, host


def clean_env(**extra) -> dict:
    """Only PATH, as for a host started outside any Python set-up."""
    return {"PATH": "/usr/bin:/bin", **extra}


def run_host(probe, fmu_dir, env):
    fmu, guid, vr, host = probe
    out = tasks.run_c_host(host, fmu_dir, "Probe", guid, H, N, vr["u"], U,
                           [vr["y"], vr["g"], vr["probe"], vr["numpy_in_expected"]],
                           env=env)
    return {name: out[str(vr[name])] for name in ("y", "g", "probe", "numpy_in_expected")} \
        | {"python_before": out["python_before"]}


def test_without_shim_the_c_host_fails(probe, tmp_path):
    """The problem the shim solves: PythonFMU's library alone needs libpython preloaded."""
    d = tasks.extract(probe[0], tmp_path / "plain")
    with pytest.raises(RuntimeError, match="_Py_NoneStruct"):
        run_host(probe, d, clean_env())


def test_c_host_runs_shimmed_fmu_with_clean_environment(probe, tmp_path):
    shimmed = shim_fmu(probe[0], tmp_path / "Probe.fmu")
    with zipfile.ZipFile(shimmed) as z:
        names = set(z.namelist())
    assert {"binaries/linux64/Probe.so", f"binaries/linux64/{REAL_LIBRARY}"} <= names
    out = run_host(probe, tasks.extract(shimmed, tmp_path / "x"), clean_env())
    assert out["python_before"] == 0.0
    assert out["y"] == pytest.approx(U * H * N, rel=1e-12)
    assert out["g"] == 24.0


def test_shim_uses_given_site_packages_before_the_base_ones(probe, tmp_path):
    """An extra site dir is importable, and numpy comes from the venv, not pyenv's base."""
    extra = tmp_path / "extra_site"
    extra.mkdir()
    venv_site = find_site_packages()[0]
    (extra / "pneusim_probe.py").write_text(
        f"VALUE = 42.0\nNUMPY_SITE = {str(venv_site)!r}\n")
    shimmed = shim_fmu(probe[0], tmp_path / "Probe.fmu",
                       site_packages=[venv_site, extra])
    out = run_host(probe, tasks.extract(shimmed, tmp_path / "x"), clean_env())
    assert out["probe"] == 42.0
    assert out["numpy_in_expected"] == 1.0


def test_environment_overrides_the_build_time_paths(probe, tmp_path):
    shimmed = shim_fmu(probe[0], tmp_path / "Probe.fmu")
    d = tasks.extract(shimmed, tmp_path / "x")
    with pytest.raises(RuntimeError, match="cannot load libpython.*PNEUSIM_PYTHON_LIB"):
        run_host(probe, d, clean_env(PNEUSIM_PYTHON_LIB=str(tmp_path / "nope.so")))
    extra = tmp_path / "extra_site"
    extra.mkdir()
    (extra / "pneusim_probe.py").write_text("VALUE = 7.0\nNUMPY_SITE = ''\n")
    site = os.pathsep.join(map(str, [*find_site_packages(), extra]))
    assert run_host(probe, d, clean_env(PNEUSIM_SITE_PACKAGES=site))["probe"] == 7.0


def test_fmpy_in_process_does_not_load_a_second_libpython(probe, tmp_path):
    """Built against a *copy* of libpython: were the shim to load it, maps would show two."""
    copy = tmp_path / "lib" / find_python_library().name
    copy.parent.mkdir()
    shutil.copy(find_python_library(), copy)
    shimmed = shim_fmu(probe[0], tmp_path / "Probe.fmu", python_lib=copy)
    out = run_fresh("tests.interop_tasks:fmpy_probe_in_process", str(shimmed), H, H * N, U)
    assert out["y"] == pytest.approx(U * H * N, rel=1e-12)
    assert out["g"] == 24.0
    assert len(out["libpythons"]) == 1 and str(copy) not in out["libpythons"]


def test_shim_refuses_to_wrap_twice(probe, tmp_path):
    shimmed = shim_fmu(probe[0], tmp_path / "Probe.fmu")
    with pytest.raises(ShimError, match="already has the shim"):
        shim_fmu(shimmed, tmp_path / "again.fmu")

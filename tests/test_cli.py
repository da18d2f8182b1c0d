"""The ``cosim`` command line: every error path exits 2 with one line and no traceback.

Each command runs in its own interpreter (``python -m cosim``), so the FMUs never load
in the test process.
"""
import csv
import hashlib
import importlib.metadata
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import __version__ as cosim_version
from tests.fresh import ROOT, run_fresh
from tests.testfmus import build

MISSING_FMU_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    version="1.0" name="missing">
  <ssd:System name="missing">
    <ssd:Elements>
      <ssd:Component name="road" type="application/x-fmu-sharedlibrary" source="../build/fmus/Nope.fmu"/>
    </ssd:Elements>
  </ssd:System>
</ssd:SystemStructureDescription>
"""


def cosim(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=cwd or ROOT, timeout=120)


def assert_user_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if not line.startswith("cosim: warning:")]
    assert len(errors) == 1 and errors[0].startswith("cosim: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in errors[0], errors[0]


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    fmu = str(build(d / "fmus")["CosimTestBlock"])
    out = {"fmu": fmu, "dir": d}
    for kind in ("chain", "out_to_out"):
        out[kind] = run_fresh("tests.cosim_tasks:write_system", fmu, str(d / f"{kind}.ssd"), kind)
    out["failing"] = run_fresh("tests.cosim_tasks:write_system", fmu, str(d / "failing.ssd"),
                               "chain", fail_at=0.0045)
    out["bound_output"] = run_fresh("tests.cosim_tasks:write_system", fmu,
                                    str(d / "bound_output.ssd"), "chain", bind={"y": 1.0})
    out["misspelt_binding"] = run_fresh("tests.cosim_tasks:write_system", fmu,
                                        str(d / "misspelt_binding.ssd"), "chain",
                                        bind={"slop": 1.0})
    (d / "sub").mkdir()
    (d / "sub" / "missing.ssd").write_text(MISSING_FMU_SSD)
    out["missing"] = str(d / "sub" / "missing.ssd")
    chain = Path(out["chain"]).read_text()
    (d / "misspelt_fmu.ssd").write_text(chain.replace("CosimTestBlock.fmu", "CosimTestBlok.fmu", 1))
    out["misspelt_fmu"] = str(d / "misspelt_fmu.ssd")
    (d / "a_file").write_text("not a directory\n")
    out["file"] = str(d / "a_file")
    return out


def test_run_writes_csv_sidecar_and_plot(systems, tmp_path):
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    proc = cosim("run", systems["chain"], "--out", out, "--plot", png, "--param", "gain.a=3",
                 "--record", "gain.y", "--record", "src.ramp", "--stop", "0.005")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["time", "gain.y", "src.ramp"]
    assert len(rows) == 1 + 6
    for t, y, ramp in rows[1:]:  # Gauss-Seidel: y = 3 * ramp(t) at the same t
        assert float(y) == pytest.approx(3 * float(t), abs=1e-15)
        assert float(ramp) == pytest.approx(float(t), abs=1e-15)
    assert out.with_suffix(".json").exists()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "cosim: warning: input src.u is not connected" in proc.stderr


def test_refused_binding_stops_the_run_before_it_starts(systems, tmp_path):
    out = tmp_path / "r.csv"
    assert_user_error(cosim("run", systems["bound_output"], "--out", out), "gain.y is an output")
    assert not out.exists() and not out.with_suffix(".json").exists()
    check = cosim("check", systems["bound_output"])
    assert "error: parameter binding in" in check.stdout and check.stdout.endswith("1 error(s)\n")


def test_run_sidecar_records_provenance(systems, tmp_path):
    out = tmp_path / "r.csv"
    proc = cosim("run", systems["chain"], "--out", out, "--param", "gain.a=3", "--stop", "0.002")
    assert proc.returncode == 0, proc.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    ssd = systems["chain"]
    assert meta["system"] == {"name": "chain", "file": str(Path(ssd).resolve()),
                              "sha256": hashlib.sha256(Path(ssd).read_bytes()).hexdigest(),
                              "sha256_of": "file"}
    # in effect: the SSD binds gain.a = 2, the override wins, typed as the FMU's Real
    assert meta["parameters"] == {"src": {}, "gain": {"a": 3.0}}
    assert meta["overrides"] == {"gain.a": 3.0}
    versions = meta["versions"]
    assert set(versions) == {"python", "fmpy", "numpy", "scipy", "lxml", "pythonfmu", "cosim"}
    for dist in ("fmpy", "numpy", "scipy", "lxml", "pythonfmu"):  # installed, not imported here
        assert versions[dist] == importlib.metadata.version(dist)
    assert versions["cosim"] == cosim_version


def test_info_check_and_export_then_run_the_archive(systems, tmp_path):
    info = cosim("info", systems["fmu"])
    assert info.returncode == 0 and "ramp" in info.stdout and "output" in info.stdout
    check = cosim("check", systems["chain"])
    assert check.returncode == 0 and "src.ramp -> gain.u" in check.stdout
    ssp = tmp_path / "chain.ssp"
    exported = cosim("export", systems["chain"], "--out", ssp)
    assert exported.returncode == 0, exported.stderr
    run = cosim("run", ssp, "--stop", "0.002")
    assert run.returncode == 0, run.stderr
    assert "3 samples to t = 0.002 s" in run.stdout


@pytest.mark.parametrize("args, fragments", [
    (["run", "{dir}/nope.ssd"], ["nope.ssd", "not found"]),
    (["run", "{chain}", "--param", "gain.a"], ["COMPONENT.VARIABLE=VALUE"]),
    (["run", "{chain}", "--param", "a=1"], ["COMPONENT.VARIABLE=VALUE"]),
    (["run", "{chain}", "--param", "nobody.a=1"], ["'nobody'"]),
    (["run", "{chain}", "--param", "gain.nothing=1"], ["'gain'", "'nothing'"]),
    (["run", "{chain}", "--param", "gain.a=abc"], ["gain.a", "Real"]),
    (["run", "{chain}", "--stop", "0"], ["--stop", "positive"]),
    (["run", "{chain}", "--stop", "-1"], ["--stop", "positive"]),
    (["run", "{chain}", "--step", "-0.001"], ["--step", "positive"]),
    (["run", "{chain}", "--step", "fast"], ["--step", "not a number"]),
    (["run", "{chain}", "--algorithm", "newton"], ["--algorithm"]),
    (["run", "{chain}", "--record", "gain.nothing"], ["'gain'", "'nothing'"]),
    (["run", "{chain}", "--record", "gainy"], ["COMPONENT.VARIABLE"]),
    (["run", "{chain}", "--out", "{dir}/x.txt"], ["--out", ".csv"]),
    (["run", "{missing}"], ["'road'", "run `pneusim build` first"]),
    (["run", "{out_to_out}"], ["gain.y", "output"]),
    (["check", "{out_to_out}"], ["gain.y", "output"]),
    (["run", "{failing}"], ["'gain'", "t = 0.004 s", "fmi2DoStep"]),
    (["run", "{chain}", "--param", "gain.fail_get_at=0.005"],
     ["'gain'", "fmi2GetReal", "y asked at t = 0.005 s"]),
    (["run", "{chain}", "--param", "gain.a=nan"],
     ["parameter override gain.a=nan: gain.a = nan is not a finite number"]),
    (["run", "{chain}", "--param", "gain.a=1e400"],
     ["parameter override gain.a=1e400: gain.a = inf is not a finite number"]),
    (["run", "{chain}", "--param", "gain.y=1"],
     ["parameter override gain.y=1: gain.y is an output", 'causality="output"',
      "only parameters and inputs can be given values; those of gain: a, b, end_at, "
      "fail_at, fail_get_at, ramp0, slope, u"]),
    (["run", "{chain}", "--param", "gain.fail_att=1"],
     ["'gain'", "no variable 'fail_att'", "closest: 'fail_at'", "its parameters and inputs: a,"]),
    (["run", "{chain}", "--record", "gain.rampp"],
     ["no variable 'rampp'", "closest: 'ramp'", "its outputs: last_h, n_steps, positive, ramp"]),
    (["run", "{bound_output}"], ["parameter binding in", "bound_output.ssd:", ": gain.y is an output",
                                 "those of gain: a, b, end_at, fail_at, fail_get_at, ramp0, slope, u"]),
    (["check", "{bound_output}"], ["parameter binding in", "bound_output.ssd:", ": gain.y is an output",
                                   "those of gain: a, b, end_at, fail_at, fail_get_at, ramp0, slope, u"]),
    (["run", "{misspelt_binding}"], ["parameter binding in", "misspelt_binding.ssd:", ": gain.slop",
                                     "has no variable 'slop'", "closest: 'slope'"]),
    (["check", "{misspelt_binding}"], ["gain.slop", "closest: 'slope'"]),
    (["run", "{misspelt_fmu}"], ["'src'", "CosimTestBlok.fmu not found",
                                 "closest in fmus: 'CosimTestBlock.fmu'"]),
    (["run", "{fmu}"], ["CosimTestBlock.fmu: an FMU, not a system", ".ssd or .ssp",
                        "`cosim info {fmu}` describes an FMU"]),
    (["check", "{fmu}"], ["an FMU, not a system", "`cosim info {fmu}`"]),
    (["run", "{dir}/notes.txt"], ["notes.txt: a .txt file, not a system", ".ssd or .ssp",
                                  "`cosim info FILE.fmu` describes an FMU"]),
    (["info", "{dir}/nope.fmu"], ["nope.fmu"]),
    (["export", "{chain}", "--out", "{dir}/x.zip"], [".ssp"]),
    (["frobnicate"], ["frobnicate"]),
])
def test_user_errors_are_one_line_with_exit_status_2(systems, args, fragments):
    proc = cosim(*[a.format(**systems) for a in args])
    assert_user_error(proc, *[f.format(**systems) for f in fragments])


def test_misspelt_fmu_source_is_one_error_not_one_per_connection(systems):
    check = cosim("check", systems["misspelt_fmu"])
    assert check.returncode == 2
    errors = [line for line in check.stdout.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "closest in fmus: 'CosimTestBlock.fmu'" in errors[0], check.stdout
    assert "pneusim build" not in check.stdout and check.stdout.endswith("1 error(s)\n")
    assert "warning: input gain.u" not in check.stdout  # its source is the missing FMU


# -- output paths that cannot be written: one line naming the path and the reason ---

@pytest.mark.parametrize("args, fragments", [
    (["run", "{chain}", "--out", "{file}/x.csv"], ["cannot write {file}/x.csv: {file}: Not a directory"]),
    (["run", "{chain}", "--plot", "{file}/x.png"], ["cannot write {file}/x.png: {file}: Not a directory"]),
    (["run", "{chain}", "--out", "{file}/deeper/x.csv"], ["{file}/deeper/x.csv: {file}: Not a directory"]),
    (["run", "{chain}", "--out", "{dir}"], ["cannot write {dir}: Is a directory"]),
    (["export", "{chain}", "--out", "{file}/q.ssp"], ["cannot write {file}/q.ssp: {file}: Not a directory"]),
])
def test_unwritable_output_path_is_one_line(systems, args, fragments):
    proc = cosim(*[a.format(**systems) for a in args])
    assert_user_error(proc, *[f.format(**systems) for f in fragments])
    assert Path(systems["file"]).read_text() == "not a directory\n"


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_output_the_os_refuses_at_write_time_is_one_line(systems):
    # /proc looks writable to root (os.access), so only the open itself fails
    proc = cosim("run", systems["chain"], "--out", "/proc/x.csv", "--stop", "0.002")
    assert_user_error(proc, "cannot write /proc/x.csv: ")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_export_the_os_refuses_at_write_time_is_one_line(systems):
    # the archive's temporary file next to the target is where the write fails
    proc = cosim("export", systems["chain"], "--out", "/proc/x.ssp")
    assert_user_error(proc, "cannot write /proc/x.ssp: ")
    assert "/proc/." not in proc.stderr


def test_a_sidecar_that_cannot_be_written_is_one_line_before_the_run(systems, tmp_path):
    (tmp_path / "s.json").mkdir()
    proc = cosim("run", systems["chain"], "--stop", "0.002", "--out", "s.csv", cwd=tmp_path)
    assert_user_error(proc, "cannot write s.json: Is a directory")
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_is_one_line_naming_the_file(systems, tmp_path):
    (tmp_path / "s.csv").symlink_to("/dev/full")  # every write: ENOSPC, no file name
    proc = cosim("run", systems["chain"], "--stop", "0.002", "--out", "s.csv", cwd=tmp_path)
    assert_user_error(proc, "cannot write s.csv: No space left on device")


def test_an_oserror_elsewhere_is_not_taken_for_an_output_error(monkeypatch, tmp_path):
    from cosim import cli

    elsewhere = FileNotFoundError(2, "No such file or directory", str(tmp_path / "model.fmu"))

    def raising(*args, **kwargs):
        raise elsewhere
    monkeypatch.setitem(cli._COMMANDS, "export", raising)
    with pytest.raises(FileNotFoundError):  # a bug keeps its traceback
        cli.main(["export", "x.ssd", "--out", str(tmp_path / "x.ssp")])


@pytest.mark.parametrize("command", ["build", "paper"])
def test_the_workbench_commands_are_not_the_masters(command, tmp_path):
    """``cosim`` serves any FMU user: building our FMUs and our report is ``pneusim``'s."""
    proc = cosim(command, "--out", tmp_path / "x")
    assert_user_error(proc, f"invalid choice: '{command}'")
    assert not (tmp_path / "x").exists()


def test_output_error_pickles_for_worker_processes():
    import pickle

    from cosim.errors import OutputError

    back = pickle.loads(pickle.dumps(OutputError("x.csv", "No space left on device")))
    assert str(back) == "cannot write x.csv: No space left on device"
    assert (back.path, back.reason) == ("x.csv", "No space left on device")


needs_fmus = pytest.mark.skipif(not (ROOT / "build" / "fmus" / "QuarterCar.fmu").exists(),
                                reason="run `pneusim build` first (build/fmus)")


@needs_fmus
def test_fmu_reason_reaches_the_user_without_pythonfmu_wrapping():
    # the FMU validates Ms (fmus/: UnitError); PythonFMU logs it as
    # "Fatal py exception encountered: [...]\nUnitError('car: ...')": only the reason stays
    proc = cosim("run", "examples/quarter_car_passive.ssd", "--param", "car.Ms=-1",
                 "--stop", "0.01")
    assert_user_error(proc, "'car'", "Ms must be > 0")
    for wrapping in ("UnitError(", "Fatal py exception", "PyObject_CallMethod", "car: car:"):
        assert wrapping not in proc.stderr, proc.stderr


@needs_fmus
@pytest.mark.parametrize("system, fragments", [
    # the tyre takes a NaN road velocity without complaint: found after initialization
    ("quarter_car_lqr", ["after initialization, output road.y[2] = nan feeds tyre.v_r"]),
    # the actuator refuses a NaN deflection: the NaN is named first, then what it caused
    ("replay", ["in initialization, output table.y[2] = nan feeds",
                "then component", "defl = nan"])])
def test_a_nan_fed_into_a_unit_in_initialization_is_named_at_its_source(tmp_path, system,
                                                                          fragments):
    one = tmp_path / "one.csv"
    one.write_text("time,a\n0,0\n2,1\n")     # one data column: y[2] and beyond are NaN
    if system == "replay":
        args = ["examples/paper/replay_quarter_car.ssd", "--param", "table.min_columns=0"]
        args += ["--param", f"table.file={one}"]
    else:   # the road as a Table (z_r, v_r), given a file without the v_r column
        import cosim as api
        from examples.paper import pipeline

        s = pipeline.table_road_system("lqr", one)
        s.components["road"].parameters["min_columns"] = 0
        api.save(s, tmp_path / "s.ssd")
        args = [tmp_path / "s.ssd"]
    assert_user_error(cosim("run", *args, "--stop", "0.01"), *fragments)

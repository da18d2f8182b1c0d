"""The ``pneusim`` command (examples/cli.py): the workbench's build and report, with the
error rules of ``cosim``: one line on stderr, exit status 2, no traceback.

Each command runs in its own interpreter (``python -m examples.cli``), as the console
script would run it.
"""
import importlib.metadata
import os
import subprocess
import sys
import zipfile

import pytest

from tests.fresh import ROOT


def pneusim(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "examples.cli", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=cwd or ROOT,
                          timeout=300)


def assert_user_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pneusim: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_the_console_script_is_declared():
    scripts = {e.name: e.value for e in importlib.metadata.entry_points(group="console_scripts")
               if e.name in ("cosim", "pneusim")}
    assert scripts == {"cosim": "cosim.cli:entry", "pneusim": "examples.cli:main"}


@pytest.mark.parametrize("command", ["build", "paper"])
def test_an_output_that_is_a_file_is_one_line(command, tmp_path):
    file = tmp_path / "file"
    file.write_text("not a directory\n")
    assert_user_error(pneusim(command, "--out", file), f"cannot write {file}: Not a directory")
    assert file.read_text() == "not a directory\n"


def test_an_unknown_unit_is_one_line_naming_the_known_ones(tmp_path):
    proc = pneusim("build", "--out", tmp_path, "Damper2000")
    assert_user_error(proc, "unknown unit(s) ['Damper2000']", "QuarterCar")
    assert list(tmp_path.iterdir()) == []


def test_build_writes_the_units_asked_for(tmp_path):
    proc = pneusim("build", "--no-shim", "--out", tmp_path, "Tyre")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(tmp_path / "Tyre.fmu")]
    with zipfile.ZipFile(tmp_path / "Tyre.fmu") as z:   # --no-shim: PythonFMU's binary alone
        assert "binaries/linux64/pythonfmu-export.so" not in z.namelist()
        assert "binaries/linux64/Tyre.so" in z.namelist()


def test_an_oserror_inside_the_build_directory_is_the_users(monkeypatch, tmp_path, capsys):
    from examples import cli
    from fmus import build as fmu_build

    out = tmp_path / "out"
    elsewhere = FileNotFoundError(2, "No such file or directory", str(tmp_path / "model.fmu"))
    inside = PermissionError(13, "Permission denied", str(out.resolve() / "Road.fmu"))

    def raising(exc):
        def command(*args, **kwargs):
            raise exc
        return command
    # the FMU build does not name its files: an OSError in its directory is the user's,
    # one elsewhere is a bug and keeps its traceback
    monkeypatch.setattr(fmu_build, "build_all", raising(elsewhere))
    with pytest.raises(FileNotFoundError):
        cli.main(["build", "--out", str(out)])
    monkeypatch.setattr(fmu_build, "build_all", raising(inside))
    assert cli.main(["build", "--out", str(out)]) == 2
    assert capsys.readouterr().err == \
        f"pneusim: error: cannot write {out}: {out / 'Road.fmu'}: Permission denied\n"

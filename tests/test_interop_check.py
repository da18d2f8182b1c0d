"""``cosim check`` finds what ``cosim run`` would fail on (issue 12.6), with FMUs as
other tools ship them: a Windows-only binary, FMI 1.0 and 3.0, model exchange only, an
ecos ``proxyfmu://`` source. For each, check and run give the same one line, exit 2,
and fmpy (an independent master) cannot run the FMU here either; a ``file:`` URI runs.
"""
from __future__ import annotations

import contextlib
import io
import subprocess

import fmpy
import pytest

from cosim import ssp
from cosim.cli import main
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")

FMI1 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old"
    guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" numberOfContinuousStates="0"
    numberOfEventIndicators="0">
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <Implementation><CoSimulation_StandAlone><Capabilities canHandleVariableCommunicationStepSize="true"/>
  </CoSimulation_StandAlone></Implementation>
</fmiModelDescription>
'''
FMI3 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="New"
    instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f001}">
  <CoSimulation modelIdentifier="New" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
'''


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("check")
    block = cfmu.FMUS["Block"][1]
    return {
        "ok": cfmu.build("Block", d),
        "windows": cfmu.build("Block", d / "win", platforms=("win64", "darwin64")),
        "fmi1": cfmu.build_c_fmu("Old", None, FMI1, d),
        "fmi3": cfmu.build_c_fmu("New", None, FMI3, d),
        "me": cfmu.build_c_fmu("Block", cfmu.HERE / "block.c", cfmu.model_description(
            "Block", interface="ModelExchange", **block), d / "me"),
    }


def system(tmp_path, source):
    path = tmp_path / "one.ssd"
    path.write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{ssp.SSD_NS}" version="1.0" name="one">
  <ssd:System name="one"><ssd:Elements>
    <ssd:Component name="unit" source="{source}"/></ssd:Elements></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.1"/>
</ssd:SystemStructureDescription>
''')
    return path


def cosim(*args):
    """The command line in this process (the C FMUs need no fresh interpreter)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def same_refusal(path):
    """``cosim check`` and ``cosim run`` refuse ``path`` with the same one line."""
    check, run = cosim("check", path), cosim("run", path, "--step", "0.01")
    assert (check.returncode, run.returncode) == (2, 2), (check.stderr, run.stderr)
    (line,) = run.stderr.splitlines()
    assert check.stderr.splitlines() == [line]
    assert f"error: {line.removeprefix('cosim: error: ')}" in check.stdout
    return line


def fmpy_refuses(fmu):
    with pytest.raises(Exception):
        fmpy.simulate_fmu(str(fmu), stop_time=0.1, step_size=0.01, fmi_type="CoSimulation")


def test_a_binary_for_other_platforms_only_is_named(fmus, tmp_path):
    line = same_refusal(system(tmp_path, fmus["windows"]))
    assert line == ("cosim: error: component 'unit': FMU Block.fmu has no binary for this "
                    "platform (binaries/linux64/Block.so): it has binaries for darwin64, "
                    "win64 only; it ships C sources (sources/), which `fmpy compile` may "
                    "build")
    fmpy_refuses(fmus["windows"])


@pytest.mark.parametrize("which, version", [("fmi1", "1.0"), ("fmi3", "3.0")])
def test_fmi_1_and_3_are_named_with_the_version_we_run(fmus, tmp_path, which, version):
    assert fmpy.read_model_description(str(fmus[which])).fmiVersion == version  # readable
    line = same_refusal(system(tmp_path, fmus[which]))
    assert line.endswith(f".fmu: an FMI {version} FMU; this master runs FMI 2.0 "
                         "co-simulation FMUs only: export it as FMI 2.0 co-simulation")
    assert line.startswith("cosim: error: component 'unit': ")


def test_a_model_exchange_only_fmu_is_named(fmus, tmp_path):
    line = same_refusal(system(tmp_path, fmus["me"]))
    assert line.endswith("Block.fmu: a model-exchange FMU (FMI 2.0, no <CoSimulation>); this "
                         "master runs co-simulation FMUs only: export it for co-simulation")
    fmpy_refuses(fmus["me"])


def test_a_proxyfmu_source_is_a_scheme_we_do_not_open_not_a_missing_file(fmus, tmp_path):
    line = same_refusal(system(tmp_path, "proxyfmu://localhost?file=resources/Block.fmu"))
    assert line == ("cosim: error: component 'unit': source 'proxyfmu://localhost?file="
                    "resources/Block.fmu' is a proxyfmu:// URL, a scheme this master does not "
                    "open: it runs FMU files, given by a path relative to the SSD or a file: "
                    "URI; proxyfmu is the out-of-process FMU host of ecos and libcosim: point "
                    "the source at the FMU itself, resources/Block.fmu")
    assert "not found" not in line


def test_a_file_uri_source_runs(fmus, tmp_path):
    path = system(tmp_path, fmus["ok"].as_uri())
    assert cosim("check", path).returncode == 0
    run = cosim("run", path, "--step", "0.01", "--record", "unit.ramp")
    assert run.returncode == 0, run.stderr
    assert "unit.ramp" in run.stdout and "last  0.1" in run.stdout   # ramp = t

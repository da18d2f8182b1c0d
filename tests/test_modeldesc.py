"""cosim.modeldesc reads the ``pneusim`` vendor annotations of any FMU (docs/interfaces.md):
the largest step, the variables' ranges and a run's results; other tools' annotations
and FMUs without any are left alone. Description-only FMUs, written here by hand."""
import os
import subprocess
import sys
import zipfile

import pytest

from cosim import modeldesc
from cosim.errors import FmuLoadError
from tests.fresh import ROOT

_HEAD = ('<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" '
         'modelName="M" guid="{0}"><CoSimulation modelIdentifier="M"/>')


def _fmu(path, vendor="", var=""):
    xml = (_HEAD + vendor + '<ModelVariables><ScalarVariable name="T" valueReference="1" '
           f'causality="output" variability="continuous"><Real/>{var}</ScalarVariable>'
           '<ScalarVariable name="n" valueReference="2" causality="output" '
           'variability="discrete"><Integer/></ScalarVariable></ModelVariables>'
           '<ModelStructure><Outputs><Unknown index="1"/><Unknown index="2"/></Outputs>'
           '</ModelStructure></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)
    return path


def test_annotations_of_the_tool_are_read(tmp_path):
    vendor = ('<VendorAnnotations><Tool name="other"><MaxStep value="9"/></Tool>'
              '<Tool name="pneusim"><MaxStep value="0.002" reason="a sampled law"/></Tool>'
              '</VendorAnnotations>')
    var = ('<Annotations><Tool name="pneusim"><Check min="200" max="400.5" reason="law"/>'
           '<Summary/></Tool></Annotations>')
    md = modeldesc.read(_fmu(tmp_path / "a.fmu", vendor, var))
    assert md.max_step == modeldesc.MaxStep(0.002, "a sampled law")
    assert md.checks == {"T": modeldesc.Check(200.0, 400.5, "law")}
    assert str(md.checks["T"]) == "[200, 400.5]" and md.summary == ("T",)


def test_labels_allowed_values_and_display_units_are_read(tmp_path):
    var = ('<Annotations><Tool name="pneusim"><Summary><Label value="-1" text="never"/>'
           '</Summary><Allowed ignoreCase="true"><Item value="A"/><Item value="b"/>'
           '</Allowed></Tool></Annotations>')
    md = modeldesc.read(_fmu(tmp_path / "e.fmu", var=var))
    assert md.labels == {"T": {-1.0: "never"}}
    allowed = md.allowed["T"]
    assert allowed.values == ("A", "b") and allowed.admits("a") and allowed.admits("B")
    assert not allowed.admits("c")
    assert not modeldesc.Allowed(("A",)).admits("a")           # case counts by default


def test_our_fmus_declare_display_units_and_allowed_values():
    """The reservoir's mass flows also in g/s and in L/min of free air (1.013 bar,
    20 °C: 60e3 * 287 * 293.15 / 101300 L/min per kg/s); the road's kinds."""
    fmus = ROOT / "build" / "fmus"
    md = modeldesc.read(fmus / "Reservoir.fmu")
    assert dict((n, f) for n, f, _ in md.display_units["kg/s"]) == {
        "g/s": 1000.0, "L/min": pytest.approx(60e3 * 287.0 * 293.15 / 101300.0, rel=1e-12)}
    assert md.labels == {"t_supply_low": {-1.0: "never"}}
    road = modeldesc.read(fmus / "Road.fmu")
    assert road.allowed["kind"].values == ("none", "impulse", "step", "pulse", "bump",
                                           "sweep", "iso8608")
    assert road.allowed["iso_class"].ignore_case and road.allowed["iso_class"].admits("c")


def test_an_fmu_without_them_has_none(tmp_path):
    md = modeldesc.read(_fmu(tmp_path / "b.fmu"))
    assert md.max_step is None and md.checks == {} and md.summary == ()
    assert md.labels == {} and md.allowed == {} and md.display_units == {}
    one_sided = ('<Annotations><Tool name="pneusim"><Check max="0"/></Tool></Annotations>')
    md = modeldesc.read(_fmu(tmp_path / "c.fmu", var=one_sided))
    assert md.checks["T"] == modeldesc.Check(None, 0.0, "")


@pytest.mark.parametrize("vendor", [
    '<VendorAnnotations><Tool name="pneusim"><MaxStep value="fast"/></Tool></VendorAnnotations>',
    '<VendorAnnotations><Tool name="pneusim"><MaxStep value="-1e-3"/></Tool></VendorAnnotations>',
    '<VendorAnnotations><Tool name="pneusim"><MaxStep/></Tool></VendorAnnotations>'])
def test_a_malformed_annotation_is_one_line_naming_the_fmu(tmp_path, vendor):
    with pytest.raises(FmuLoadError, match=r"d\.fmu: .*(annotation|MaxStep)") as info:
        modeldesc.read(_fmu(tmp_path / "d.fmu", vendor))
    assert "\n" not in str(info.value)


def test_cosim_info_shows_the_largest_step_and_the_ranges():
    proc = subprocess.run([sys.executable, "-m", "cosim", "info",
                           str(ROOT / "build" / "fmus" / "PneumaticActuator.fmu")],
                          capture_output=True, text=True, cwd=ROOT, timeout=60,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    assert "  largest step 0.01 s: adaptive sub-steps" in proc.stdout
    assert "    T in [200, 400]: outside, the isentropic" in proc.stdout

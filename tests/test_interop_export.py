"""``cosim export`` keeps every binding applicable in ecos and libcosim (issue 12.5).

Measured (docs/interop.md): libcosim applies every component's inline bindings and
ignores system-level ones; ecos applies a component's inline set only if its name is
the one given with ``--parameterSet``, and ignores system-level sets as well. The
system here binds parameters on two components from sets of two names, one of them
from the system level: the export keeps both names and adds, on every component, a set
named after the system with all its values, which ``cosim export`` names. Both tools
must then reproduce our Jacobi run (the kit's C FMUs: no Python in the FMUs).

    src.ramp (slope 2, set "source") -> gain.u;  gain.y = 3 u + 0.5 (set "gain",
    bound from the system level) -> sink.u;  sink.x = integral of sink.u
"""
from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest
from lxml import etree

from cosim import ssp
from tests import cfmu
from tests import interop_tasks as tasks
from tests.fresh import run_fresh

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")]

STEP, STOP = 1 / 32, 1.0   # whole binary steps: every tool counts 32 of them
COLUMNS = ["src.ramp", "gain.u", "sink.u", "sink.x"]   # states and inputs (see ecos's test)
#: libcosim's last-value observer sees an input before the step's exchange: outputs only
STATES = ["src.ramp", "gain.x", "sink.x"]


def system_file(tmp_path, fmu) -> "Path":
    (tmp_path / "gain.ssv").write_text(
        f'<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="{ssp.SSV_NS}" version="1.0" '
        'name="gain"><ssv:Parameters>\n'
        '<ssv:Parameter name="gain.a"><ssv:Real value="3"/></ssv:Parameter>\n'
        '<ssv:Parameter name="gain.b"><ssv:Real value="0.5"/></ssv:Parameter>\n'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    path = tmp_path / "bound.ssd"
    path.write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{ssp.SSD_NS}" xmlns:ssc="{ssp.SSC_NS}"
    xmlns:ssv="{ssp.SSV_NS}" version="1.0" name="bound">
  <ssd:System name="bound">
    <ssd:ParameterBindings><ssd:ParameterBinding source="gain.ssv"/></ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="src" source="{fmu}"><ssd:ParameterBindings><ssd:ParameterBinding>
        <ssd:ParameterValues><ssv:ParameterSet version="1.0" name="source"><ssv:Parameters>
          <ssv:Parameter name="slope"><ssv:Real value="2"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>
      </ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>
      <ssd:Component name="gain" source="{fmu}"/>
      <ssd:Component name="sink" source="{fmu}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="src" startConnector="ramp" endElement="gain" endConnector="u"/>
      <ssd:Connection startElement="gain" startConnector="y" endElement="sink" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{STOP}"><ssd:Annotations>
    <ssc:Annotation type="{ssp.PC_TYPE}"><pc:Experiment xmlns:pc="{ssp.PC_NS}"
      stepSize="{STEP}"/></ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
''')
    return path


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    ssd = system_file(d, cfmu.build("Block", d))
    out = d / "out" / "bound.ssp"
    proc = subprocess.run([sys.executable, "-m", "cosim", "export", str(ssd), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return ssd, out, proc.stdout


def inline_sets(ssp_file):
    with zipfile.ZipFile(ssp_file) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    out = {}
    for comp in root.iterfind(f".//{{{ssp.SSD_NS}}}Component"):
        out[comp.get("name")] = [
            (s.get("name"), {p.get("name"): float(p[0].get("value"))
                             for p in s.iterfind(f".//{{{ssp.SSV_NS}}}Parameter")})
            for s in comp.iterfind(f".//{{{ssp.SSV_NS}}}ParameterSet")]
    return out


def test_export_keeps_the_set_names_and_adds_one_set_for_all(exported):
    _, out, stdout = exported
    assert "ecos applies it with --parameterSet bound" in stdout
    assert inline_sets(out) == {
        "src": [("source", {"slope": 2.0}), ("bound", {"slope": 2.0})],
        "gain": [("gain", {"a": 3.0, "b": 0.5}), ("bound", {"a": 3.0, "b": 0.5})],
        "sink": []}
    again = ssp.read(out)   # and our own reader takes it back as it was
    assert again.components["gain"].parameters == {"a": 3.0, "b": 0.5}
    assert again.components["src"].parameter_sources["slope"].set_name == "bound"


@pytest.fixture(scope="module")
def ours(exported):
    ssd, _, _ = exported
    return tasks.simulate(str(ssd), COLUMNS + ["gain.x"], "jacobi", STOP)


def test_the_bindings_matter(ours):
    """Control: with the defaults (slope 1, a 1, b 0) sink.u would end at 0.99."""
    assert ours["sink.u"][-1] == pytest.approx(3 * 2 * (STOP - STEP) + 0.5)
    assert ours["src.ramp"][-1] == pytest.approx(2 * STOP)


def test_ecos_applies_every_binding_and_matches_our_jacobi_run(exported, ours):
    why = tasks.ecos_runs()
    if why:
        pytest.skip(why)
    _, out, _ = exported
    theirs = tasks.read_ecos_csv(tasks.run_ecos(out, STEP, STOP, "bound"))
    np.testing.assert_allclose(theirs["time"], ours["time"], atol=1e-9)
    for c in COLUMNS:   # ecos writes 6 decimals
        np.testing.assert_allclose(theirs[c], ours[c], atol=1e-6, rtol=0, err_msg=c)


def test_libcosim_applies_every_binding_and_matches_our_jacobi_run(exported, ours):
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed")
    _, out, _ = exported
    theirs = run_fresh("tests.interop_tasks:libcosim_run_ssp", str(out), STEP, STOP, STATES)
    assert theirs["ok"]
    for c in STATES:   # both Jacobi over the same C FMUs: equal to rounding
        assert theirs["values"][c] == pytest.approx(ours[c][-1], rel=1e-12, abs=1e-15), c

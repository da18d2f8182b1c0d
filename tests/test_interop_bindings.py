"""SSP parameter sources in full (issue 12.4), as other tools write them.

Tools that write SSP (OMSimulator, FMI Composer, SSP exporters of System Structure
tools) put parameter values in .ssv files at the system or the component, address a
component's set from the system with ``prefix="comp."``, rename and scale through an
.ssm ParameterMapping, ship an .ssv inside the FMU (``sourceBase="component"``), bind
enumerations by item name and add annotations of their own. Each system below runs
the kit's C FMUs; the reference is the closed form of what the bindings mean:
``Block``: ramp = slope t, y = a u + b; ``Labeller``: y = u_int + 10 u_mode.
"""
from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim import resolve, ssp
from cosim.errors import SystemDescriptionError
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")

HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
        f'xmlns:ssd="{ssp.SSD_NS}" xmlns:ssc="{ssp.SSC_NS}" xmlns:ssv="{ssp.SSV_NS}" '
        f'xmlns:ssm="{ssp.SSM_NS}" xmlns:ex="http://example.com/tool" version="1.0" '
        'name="bound">\n')


def ssv(name, *params):
    return (f'<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="{ssp.SSV_NS}" '
            f'version="1.0" name="{name}"><ssv:Parameters>\n' + "\n".join(params)
            + "\n</ssv:Parameters></ssv:ParameterSet>\n")


def real(name, value, unit=None):
    u = f' unit="{unit}"' if unit else ""
    return f'<ssv:Parameter name="{name}"><ssv:Real value="{value}"{u}/></ssv:Parameter>'


def ssm(*entries):
    return (f'<?xml version="1.0"?>\n<ssm:ParameterMapping xmlns:ssm="{ssp.SSM_NS}" '
            f'xmlns:ssc="{ssp.SSC_NS}" version="1.0">\n' + "\n".join(entries)
            + "\n</ssm:ParameterMapping>\n")


def entry(source, target, factor=None, offset=None):
    if factor is None:
        return f'<ssm:MappingEntry source="{source}" target="{target}"/>'
    return (f'<ssm:MappingEntry source="{source}" target="{target}"><ssc:LinearTransformation '
            f'factor="{factor}" offset="{offset}"/></ssm:MappingEntry>')


ANNOTATION = ('<ssd:Annotations><ssc:Annotation type="com.example.tool"><ex:Layout x="1" '
              'y="2"><ex:Colour>red</ex:Colour></ex:Layout></ssc:Annotation></ssd:Annotations>')


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    d = tmp_path_factory.mktemp("bindings")
    defaults = ssv("defaults", real("slope", 0.25))
    return {"Block": cfmu.build("Block", d), "Labeller": cfmu.build("Labeller", d),
            "BlockWithSet": cfmu.build_c_fmu(
                "Block", cfmu.HERE / "block.c",
                cfmu.model_description("Block", **cfmu.FMUS["Block"][1]), d / "with_set",
                files={"resources/defaults.ssv": defaults}),
            "dir": d}


def write(tmp_path, body, files=()):
    for name, text in dict(files).items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "bound.ssd"
    path.write_text(HEAD + body + "</ssd:SystemStructureDescription>\n")
    return path


def two_blocks(fmu, src_bindings="", gain_bindings="", system_bindings=""):
    """src.ramp -> gain.u; the bindings as given, annotations everywhere."""
    return f'''<ssd:System name="bound">
  {system_bindings}
  <ssd:Elements>
    <ssd:Component name="src" source="{fmu}">
      <ssd:Connectors><ssd:Connector name="ramp" kind="output"><ssc:Real/>{ANNOTATION}
        </ssd:Connector></ssd:Connectors>
      {src_bindings}
      {ANNOTATION}
    </ssd:Component>
    <ssd:Component name="gain" source="{fmu}">{gain_bindings}</ssd:Component>
  </ssd:Elements>
  <ssd:Connections>
    <ssd:Connection startElement="src" startConnector="ramp" endElement="gain"
        endConnector="u">{ANNOTATION}</ssd:Connection>
  </ssd:Connections>
  {ANNOTATION}
</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="0.5">{ANNOTATION}</ssd:DefaultExperiment>
'''


def run(path, **kw):
    res = cosim.simulate(path, step=0.1, record=["src.ramp", "gain.y"], **kw)
    return res["time"], res["src.ramp"], res["gain.y"]


def test_ssv_at_both_levels_with_prefix_and_a_mapping_with_transformation(kit, tmp_path):
    """.ssv on the component (src.slope), a component's set addressed from the system
    with prefix (gain.a), and an .ssm that renames and scales (b = 2 b_half - 0.5)."""
    body = two_blocks(
        kit["Block"],
        src_bindings='<ssd:ParameterBindings><ssd:ParameterBinding source="src.ssv"/>'
                     '</ssd:ParameterBindings>',
        system_bindings='''<ssd:ParameterBindings>
    <ssd:ParameterBinding source="gain.ssv" prefix="gain."/>
    <ssd:ParameterBinding source="offsets.ssv">
      <ssd:ParameterMapping source="offsets.ssm"/></ssd:ParameterBinding>
  </ssd:ParameterBindings>''')
    path = write(tmp_path, body, {
        "src.ssv": ssv("source", real("slope", 2.0)),
        "gain.ssv": ssv("gain", real("a", 3.0)),
        "offsets.ssv": ssv("offsets", real("b_half", 1.25)),
        "offsets.ssm": ssm(entry("b_half", "gain.b", factor=2.0, offset=-0.5))})
    t, ramp, y = run(path)
    np.testing.assert_allclose(ramp, 2.0 * t, atol=1e-12)
    np.testing.assert_allclose(y, 3.0 * 2.0 * t + (2.0 * 1.25 - 0.5), atol=1e-12)
    c = ssp.read(path).components["gain"]
    assert c.parameters == {"a": 3.0, "b": 1.25}   # the transformation waits for the check
    assert c.parameter_sources["b"].where.endswith("offsets.ssv:3 via "
                                                   f"{tmp_path / 'offsets.ssm'}:3")


def test_inline_mapping_on_a_component_and_the_prefix_before_it(kit, tmp_path):
    """A mapping inline on the component's binding; its entries name the set's names."""
    body = two_blocks(kit["Block"], gain_bindings=f'''<ssd:ParameterBindings>
      <ssd:ParameterBinding source="tool.ssv">
        <ssd:ParameterMapping>{ssm(entry("Gain_k", "a"), entry("Gain_c", "b", 1, 4))
                               .split("?>", 1)[1]}</ssd:ParameterMapping>
      </ssd:ParameterBinding></ssd:ParameterBindings>''')
    path = write(tmp_path, body, {"tool.ssv": ssv("tool", real("Gain_k", -1.5),
                                                 real("Gain_c", 0.5))})
    t, ramp, y = run(path)
    np.testing.assert_allclose(y, -1.5 * t + 4.5, atol=1e-12)


def test_an_ssv_inside_the_fmu_with_source_base_component(kit, tmp_path):
    body = two_blocks(kit["BlockWithSet"], src_bindings=(
        '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/defaults.ssv" '
        'sourceBase="component"/></ssd:ParameterBindings>'))
    t, ramp, y = run(write(tmp_path, body))
    np.testing.assert_allclose(ramp, 0.25 * t, atol=1e-12)
    np.testing.assert_allclose(y, 0.25 * t, atol=1e-12)   # gain: a = 1, b = 0


def test_a_binding_naming_no_variable_names_its_file_and_the_closest(kit, tmp_path):
    body = two_blocks(kit["Block"], system_bindings=(
        '<ssd:ParameterBindings><ssd:ParameterBinding source="gain.ssv" prefix="gain."/>'
        '</ssd:ParameterBindings>'))
    path = write(tmp_path, body, {"gain.ssv": ssv("gain", real("a", 3.0), real("slop", 1))})
    report = resolve.resolve(ssp.read(path))
    assert report.errors == [
        f"parameter binding in {tmp_path / 'gain.ssv'}:4: gain.slop: FMU Block.fmu has no "
        "variable 'slop'; closest: 'slope'; its parameters and inputs: a, b, slope, u"]
    with pytest.raises(SystemDescriptionError, match=r"gain.ssv:4: gain.slop: .*closest: 'slope'"):
        run(path)


def test_a_mapping_entry_for_no_parameter_names_the_ssm(kit, tmp_path):
    body = two_blocks(kit["Block"], system_bindings='''<ssd:ParameterBindings>
    <ssd:ParameterBinding source="o.ssv"><ssd:ParameterMapping source="o.ssm"/>
    </ssd:ParameterBinding></ssd:ParameterBindings>''')
    path = write(tmp_path, body, {"o.ssv": ssv("o", real("offset_b", 1.0)),
                                  "o.ssm": ssm(entry("ofset_b", "gain.b"))})
    with pytest.raises(SystemDescriptionError) as exc:
        ssp.read(path)
    assert str(exc.value) == (f"{tmp_path / 'o.ssm'}:3: mapping entry source 'ofset_b' is no "
                              f"parameter of {tmp_path / 'o.ssv'}; closest: 'offset_b'")


def test_units_first_then_the_mapping_transformation(tmp_path):
    """SSP 1.0: the value is converted into the target's unit, then transformed
    (250 mm -> 0.25 m -> 2 x 0.25 + 1); suppressUnitConversion leaves the transformation."""
    from tests.test_check import make_fmu

    make_fmu(tmp_path / "D.fmu", "D", [("k", "parameter", "Real", "m", "1")])
    results = {}
    for suppress in ("false", "true"):
        mapping = (f'<ssm:MappingEntry source="k_mm" target="d.k" suppressUnitConversion='
                   f'"{suppress}"><ssc:LinearTransformation factor="2" offset="1"/>'
                   '</ssm:MappingEntry>')
        path = write(tmp_path, f'''<ssd:System name="s">
  <ssd:ParameterBindings><ssd:ParameterBinding source="k.ssv">
    <ssd:ParameterMapping source="k.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>
  <ssd:Elements><ssd:Component name="d" source="D.fmu"/></ssd:Elements>
</ssd:System>
<ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssd:Units>
''', {"k.ssv": ssv("k", real("k_mm", 250.0, "mm")), "k.ssm": ssm(mapping)})
        system = ssp.read(path)
        report = resolve.resolve(system)
        assert report.ok, report.errors
        results[suppress] = system.components["d"].parameters["k"]
        resolve.resolve(system)   # a second check applies nothing again
        assert system.components["d"].parameters["k"] == results[suppress]
    assert results == {"false": pytest.approx(1.5), "true": 501.0}


def enumeration(tmp_path, fmu, item, mapped=None):
    table = "" if mapped is None else (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0"><ssm:MappingEntry '
        'source="u_mode" target="u_mode"><ssc:EnumerationMappingTransformation>'
        f'<ssc:MapEntry source="{mapped[0]}" target="{mapped[1]}"/>'
        '</ssc:EnumerationMappingTransformation></ssm:MappingEntry></ssm:ParameterMapping>'
        '</ssd:ParameterMapping>')
    return write(tmp_path, f'''<ssd:System name="s"><ssd:Elements>
  <ssd:Component name="lab" source="{fmu}"><ssd:ParameterBindings><ssd:ParameterBinding>
    <ssd:ParameterValues><ssv:ParameterSet version="1.0" name="modes"><ssv:Parameters>
      <ssv:Parameter name="u_mode"><ssv:Enumeration value="{item}"/></ssv:Parameter>
      <ssv:Parameter name="u_int"><ssv:Integer value="4"/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>{table}
  </ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component></ssd:Elements></ssd:System>
''')


def test_an_enumeration_bound_by_item_name(kit, tmp_path):
    """ssv:Enumeration names the item: 'high' is 3 in Labeller's type Mode."""
    for item, mapped, mode in (("high", None, 3), ("off", None, 1), ("lo", ("lo", "low"), 2)):
        res = cosim.simulate(enumeration(tmp_path, kit["Labeller"], item, mapped),
                             stop=0.2, step=0.1, record=["lab.y"])
        np.testing.assert_array_equal(res["lab.y"], 4 + 10 * mode)
    report = resolve.resolve(ssp.read(enumeration(tmp_path, kit["Labeller"], "hgih")))
    (error,) = report.errors
    assert error.endswith(": lab.u_mode: 'hgih' is no item of its enumeration "
                          "(off=1, low=2, high=3); closest: 'high'")

"""SSP reading and writing (cosim/ssp.py, cosim/sspwrite.py) and the example systems."""
import os
import stat
import zipfile
from fractions import Fraction
from pathlib import Path

import pytest
from lxml import etree

from cosim import resolve, ssp, sspxml
from cosim.errors import SystemDescriptionError
from cosim.system import System, Unit

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
        f'xmlns:ssd="{ssp.SSD_NS}" xmlns:ssc="{ssp.SSC_NS}" xmlns:ssv="{ssp.SSV_NS}" '
        'version="1.0" name="t">\n')


def sample(tmp_path) -> System:
    for name in ("A", "B"):
        (tmp_path / f"{name}.fmu").write_bytes(b"not inspected here")
    s = System("t", start_time=0.5, stop_time=2.0, step=0.001, description="sample")
    s.units["mm"] = Unit("mm", (0, 1, 0, 0, 0, 0, 0, 0), 1e-3)
    s.units["degC"] = Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    s.add_component("a", str(tmp_path / "A.fmu"), rate=Fraction(1, 4),
                    parameters={"x": 0.1, "n": 3, "on": True, "kind": "bump"})
    s.components["a"].parameter_units["x"] = "mm"
    s.add_component("b", str(tmp_path / "B.fmu"), rate=2)
    s.connect("a.y", "b.u", factor=2.5, offset=-1e-3)
    s.connect("a.z", "b.w", suppress_unit_conversion=True)
    return s


def same(a: System, b: System):
    assert (a.name, a.start_time, a.stop_time, a.step, a.description) == \
        (b.name, b.start_time, b.stop_time, b.step, b.description)
    assert a.units == b.units
    assert a.connections == b.connections
    assert a.components.keys() == b.components.keys()
    for name, ca in a.components.items():
        cb = b.components[name]
        assert (ca.path.resolve().name, ca.parameters, ca.parameter_units, ca.rate) == \
            (cb.path.resolve().name, cb.parameters, cb.parameter_units, cb.rate)
        assert all(type(ca.parameters[k]) is type(v) for k, v in cb.parameters.items())


def test_round_trip_ssd(tmp_path):
    s = sample(tmp_path)
    back = ssp.read(ssp.write(s, tmp_path / "sys" / "t.ssd"))
    same(s, back)
    assert back.components["a"].source == "../A.fmu"
    assert back.components["a"].path == (tmp_path / "A.fmu").resolve()


def test_round_trip_ssp_archive_holds_the_fmus(tmp_path):
    s = sample(tmp_path)
    out = ssp.write(s, tmp_path / "t.ssp")
    with zipfile.ZipFile(out) as zf:
        assert set(zf.namelist()) == {"SystemStructure.ssd", "resources/A.fmu", "resources/B.fmu"}
    back = ssp.read(out)
    same(s, back)
    assert back.components["b"].path.read_bytes() == b"not inspected here"
    assert back.components["b"].source == "resources/B.fmu"


def test_an_ssp_is_extracted_once_into_a_cache_of_this_users_alone(tmp_path, monkeypatch):
    import os

    cache = tmp_path / "cache"
    monkeypatch.setenv("COSIM_CACHE", str(cache))
    out = ssp.write(sample(tmp_path), tmp_path / "t.ssp")
    first = ssp.read(out).components["b"].path
    assert cache in first.parents and ssp.read(out).components["b"].path == first
    # a cached extraction someone else could have written to is not used ...
    first.write_bytes(b"planted")
    os.chmod(first.parent.parent, 0o777)
    again = ssp.read(out).components["b"].path
    assert again != first and again.read_bytes() == b"not inspected here"
    # ... nor a cache directory anyone can write to
    os.chmod(cache, 0o777)
    fresh = ssp.read(out).components["b"].path
    assert cache not in fresh.parents and fresh.read_bytes() == b"not inspected here"


def test_written_file_is_read_by_fmpy_independently(tmp_path):
    from fmpy.ssp.ssd import read_ssd

    theirs = read_ssd(str(ssp.write(sample(tmp_path), tmp_path / "t.ssp")), validate=True)
    assert [e.name for e in theirs.system.elements] == ["a", "b"]
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in theirs.system.connections] == [("a", "y", "b", "u"), ("a", "z", "b", "w")]


def write_ssd(tmp_path, body, name="t.ssd"):
    path = tmp_path / name
    path.write_text(HEAD + body + "</ssd:SystemStructureDescription>\n")
    return path


def test_xsd_rejection_is_one_line_naming_file_and_line(tmp_path):
    path = write_ssd(tmp_path, '<ssd:System name="s"><ssd:Connections>\n'
                     '<ssd:Connection startElement="a" startConnector="y" endElement="b"/>\n'
                     '</ssd:Connections></ssd:System>\n')
    with pytest.raises(SystemDescriptionError) as info:
        ssp.read(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}:4: ") and "endConnector" in msg and "\n" not in msg
    assert "SystemStructureDescription.xsd" in msg


def test_unknown_element_and_bad_xml_refused(tmp_path):
    bad = write_ssd(tmp_path, '<ssd:System name="s"><ssd:Wires/></ssd:System>\n')
    with pytest.raises(SystemDescriptionError, match=r":3: .*ssd:Wires"):
        ssp.read(bad)
    broken = tmp_path / "broken.ssd"
    broken.write_text(HEAD + "<ssd:System name='s'>\n")
    with pytest.raises(SystemDescriptionError, match="not well-formed XML"):
        ssp.read(broken)


SSV = (f'<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="{ssp.SSV_NS}" version="1.0" name="p">'
       '<ssv:Parameters>{}</ssv:Parameters></ssv:ParameterSet>\n')


def param(name, type_, value, unit=None):
    u = f' unit="{unit}"' if unit else ""
    return f'<ssv:Parameter name="{name}"><ssv:{type_} value="{value}"{u}/></ssv:Parameter>'


def test_ssv_bindings_inline_file_prefix_and_precedence(tmp_path):
    (tmp_path / "comp.ssv").write_text(SSV.format(
        param("k", "Real", "1.5", "mm") + param("n", "Integer", "4") + param("m", "Real", "7")))
    (tmp_path / "sys.ssv").write_text(SSV.format(param("k", "Real", "9")))
    inline = SSV.split("\n", 1)[1].format(param("m", "Real", "2") + param("on", "Boolean", "true"))
    path = write_ssd(tmp_path, f'''<ssd:System name="s"><ssd:ParameterBindings>
  <ssd:ParameterBinding source="sys.ssv" prefix="c."/></ssd:ParameterBindings>
  <ssd:Elements><ssd:Component name="c" source="C.fmu"><ssd:ParameterBindings>
    <ssd:ParameterBinding source="comp.ssv"/>
    <ssd:ParameterBinding><ssd:ParameterValues>{inline}</ssd:ParameterValues></ssd:ParameterBinding>
  </ssd:ParameterBindings></ssd:Component></ssd:Elements></ssd:System>
''')
    c = ssp.read(path).components["c"]
    # the system level wins over the component (k), the later binding over the earlier (m)
    assert c.parameters == {"k": 9.0, "n": 4, "m": 2.0, "on": True}
    assert c.parameter_units == {}  # the winning k has no unit
    (tmp_path / "extra.ssv").write_text(SSV.format(param("c.n", "Integer", "5") + param("c.x", "Real", "3", "mm")))
    c = ssp.read(path, parameter_sets=[tmp_path / "extra.ssv"]).components["c"]
    assert c.parameters["n"] == 5 and c.parameter_units == {"x": "mm"}


def test_ssv_naming_no_component_refused(tmp_path):
    (tmp_path / "bad.ssv").write_text(SSV.format(param("car.k", "Real", "1")))
    path = write_ssd(tmp_path, '<ssd:System name="s"><ssd:Elements><ssd:Component name="c" '
                     'source="C.fmu"/></ssd:Elements></ssd:System>\n')
    with pytest.raises(SystemDescriptionError, match=r"bad.ssv:2: parameter 'car.k' names no component"):
        ssp.read(path, parameter_sets=[tmp_path / "bad.ssv"])


def test_osp_step_annotations_read_when_ours_absent(tmp_path):
    path = write_ssd(tmp_path, f'''<ssd:System name="s"><ssd:Elements>
<ssd:Component name="c" source="C.fmu"><ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
<osp:StepSizeHint xmlns:osp="{ssp.OSP_NS}" value="0.004"/></ssc:Annotation></ssd:Annotations></ssd:Component>
</ssd:Elements></ssd:System>
<ssd:DefaultExperiment stopTime="1"><ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
<osp:Algorithm xmlns:osp="{ssp.OSP_NS}"><osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm>
</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>
''')
    s = ssp.read(path)
    assert s.step == 0.001 and s.stop_time == 1.0 and s.components["c"].rate == 4


# -- the example systems ------------------------------------------------------------

QUARTER = {"road": "Road", "tyre": "Tyre", "car": "QuarterCar", "lqr": "LqrQuarterCar",
           "controller": "PressureController", "actuator": "PneumaticActuator",
           "reservoir": "Reservoir"}
HALF = {"manoeuvre": "Manoeuvre", "car": "HalfCarRoll", "lqr": "LqrHalfCar",
        "controller_r": "PressureController", "controller_l": "PressureController",
        "actuator_r": "PneumaticActuator", "actuator_l": "PneumaticActuator",
        "reservoir": "Reservoir"}
CONTROLLED = {"controller", "actuator", "controller_r", "controller_l", "actuator_r", "actuator_l",
              "reservoir"}
EXAMPLE_NAMES = [f"{car}_{kind}" for car in ("quarter_car", "half_car")
                 for kind in ("passive", "lqr", "pneumatic")]


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_example_valid_and_named_per_interfaces(name):
    path = EXAMPLES / f"{name}.ssd"
    schema = etree.XMLSchema(etree.parse(str(sspxml.SCHEMA_DIR / "SystemStructureDescription.xsd")))
    assert schema.validate(etree.parse(str(path))), schema.error_log
    s = ssp.read(path)
    table = QUARTER if name.startswith("quarter") else HALF
    expected = set(table)
    if name.endswith("passive"):
        expected -= CONTROLLED | {"lqr"}
    elif name.endswith("lqr"):
        expected -= CONTROLLED
    assert set(s.components) == expected
    for comp in s.components.values():
        assert comp.source == f"../build/fmus/{table[comp.name]}.fmu"
    # every unit, controller and actuator too, at the 1 ms base step (docs/physics.md §5)
    assert s.step == 0.001 and all(c.rate == 1 for c in s.components.values())
    if name.startswith("half_car"):
        assert s.components["manoeuvre"].parameters["kind"] == "dlc"  # models/manoeuvre.py KINDS
    if name == "quarter_car_pneumatic":
        assert s.components["reservoir"].parameters == {"m_dot_2": 0.0}
    ends = [c.end for c in s.connections]
    assert len(ends) == len(set(ends))  # one source per input


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_example_resolves_against_built_fmus(name):
    s = ssp.read(EXAMPLES / f"{name}.ssd")
    if not all(c.path.is_file() for c in s.components.values()):
        pytest.skip("FMUs not built (run `pneusim build`)")
    report = resolve.resolve(s)
    assert report.errors == []
    assert not [w for w in report.warnings if w.startswith("input")]


def test_save_is_the_public_writer(tmp_path):
    import cosim

    s = sample(tmp_path)
    assert "save" in cosim.__all__
    same(s, cosim.load(cosim.save(s, tmp_path / "sys" / "t.ssd")))
    same(s, cosim.load(cosim.save(s, tmp_path / "t.ssp")))


def test_system_built_in_code_is_identified_by_the_sha256_of_its_canonical_ssd(tmp_path):
    import hashlib

    from cosim import api, sspwrite

    s = sample(tmp_path)
    ident = api._identity(s, s)
    ssd = sspwrite.to_bytes(s, {c.name: c.source for c in s.components.values()})
    assert ident == {"file": None, "loaded_from": None, "sha256": hashlib.sha256(ssd).hexdigest(),
                     "sha256_of": "ssd"}
    assert api._identity(sample(tmp_path), sample(tmp_path))["sha256"] == ident["sha256"]
    s.components["a"].parameters["x"] = 0.2
    assert api._identity(s, s)["sha256"] != ident["sha256"]
    s.components["a"].parameters["x"] = object()  # not writable: no hash, and why
    ident = api._identity(s, s)
    assert ident["sha256"] is None and ident["sha256_of"].startswith("none: not writable as SSD")
    # a file: the file's own bytes (an .ssp: the archive)
    for name in ("t.ssd", "t.ssp"):
        path = ssp.write(sample(tmp_path), tmp_path / name)
        ident = api._identity(str(path), ssp.read(path))
        assert ident == {"file": str(path.resolve()), "sha256_of": "file",
                         "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


@pytest.mark.parametrize("name", ["t.ssd", "t.ssp"])
def test_a_system_loaded_and_edited_in_code_is_identified_by_its_ssd_not_its_file(tmp_path, name):
    import hashlib

    from cosim import api, sspwrite

    path = ssp.write(sample(tmp_path), tmp_path / name)
    s = ssp.read(path)
    del s.components["b"]  # as examples/paper/pipeline.py swaps the road for a Table
    s.connections.clear()
    ident = api._identity(s, s)
    ssd = sspwrite.to_bytes(s, {c.name: c.source for c in s.components.values()})
    assert ident == {"file": None, "loaded_from": str(path.resolve()),  # an .ssp: the archive
                     "sha256": hashlib.sha256(ssd).hexdigest(), "sha256_of": "ssd"}
    assert ident["sha256"] != hashlib.sha256(path.read_bytes()).hexdigest()
    unedited = ssp.read(path)
    assert api._identity(unedited, unedited)["sha256_of"] == "ssd"  # a System: never "file"


def test_save_to_a_path_the_os_refuses_at_write_time_is_one_line(tmp_path):
    import cosim
    from cosim.errors import OutputError

    if not Path("/proc/self").is_dir():
        pytest.skip("needs Linux /proc")
    for name in ("x.ssd", "x.ssp"):  # /proc looks writable to root: only mkstemp fails
        with pytest.raises(OutputError) as info:
            cosim.save(sample(tmp_path), f"/proc/{name}")
        assert str(info.value).startswith(f"cannot write /proc/{name}: ")
        assert "/proc/." not in str(info.value)  # not the temporary file next to it


def test_a_system_read_from_an_ssp_is_saved_as_ssp_not_as_ssd(tmp_path):
    import cosim

    archive = cosim.save(sample(tmp_path), tmp_path / "q.ssp")
    with pytest.raises(SystemDescriptionError) as info:
        cosim.save(archive, tmp_path / "q2.ssd")
    assert str(info.value) == (
        f"{tmp_path / 'q2.ssd'}: component 'a' is resources/A.fmu inside the archive "
        f"{archive.resolve()}; an .ssd would point into the temporary cache it is extracted "
        "to: save the system as .ssp")
    assert not (tmp_path / "q2.ssd").exists()
    same(ssp.read(archive), cosim.load(cosim.save(archive, tmp_path / "q3.ssp")))
    edited = cosim.load(archive)  # FMUs outside the archive: an .ssd is fine
    for comp in edited.components.values():
        comp.path = tmp_path / comp.path.name
    assert cosim.load(cosim.save(edited, tmp_path / "q4.ssd")).components["a"].source == "A.fmu"


def test_save_takes_the_path_of_a_system_and_refuses_other_things(tmp_path):
    import cosim

    ssd = ssp.write(sample(tmp_path), tmp_path / "sys" / "t.ssd")
    for given in (str(ssd), ssd):
        same(ssp.read(ssd), cosim.load(cosim.save(given, tmp_path / "copy" / "t.ssd")))
    same(ssp.read(ssd), cosim.load(cosim.save(ssd, tmp_path / "t.ssp")))  # packs the FMUs
    with pytest.raises(cosim.CosimError) as info:
        cosim.save(42, tmp_path / "x.ssd")
    assert isinstance(info.value, TypeError)
    assert str(info.value) == "save: expected a cosim.System or the path of an .ssd/.ssp, not int"


@pytest.mark.parametrize("name", ["t.ssd", "t.ssp"])
@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_written_files_get_the_umask_mode(tmp_path, name, umask):
    old = os.umask(umask)
    try:
        path = ssp.write(sample(tmp_path), tmp_path / name)
        path = ssp.write(sample(tmp_path), tmp_path / name)  # also when it replaces one
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no leftovers


def test_save_to_a_path_that_cannot_be_written_is_one_line(tmp_path):
    import cosim
    from cosim.errors import OutputError

    (tmp_path / "file").write_text("")
    for name in ("x.ssd", "x.ssp"):
        with pytest.raises(OutputError) as info:
            cosim.save(sample(tmp_path), tmp_path / "file" / name)
        assert str(info.value) == \
            f"cannot write {tmp_path / 'file' / name}: {tmp_path / 'file'}: Not a directory"


def test_error_inside_an_ssp_names_the_archive(tmp_path):
    archive = tmp_path / "bad.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", HEAD + '<ssd:System name="s"><ssd:Wires/></ssd:System>\n'
                    "</ssd:SystemStructureDescription>\n")
    with pytest.raises(SystemDescriptionError) as info:
        ssp.read(archive)
    assert str(info.value).startswith(f"{archive}/SystemStructure.ssd:3: ")
    assert "cosim-" not in str(info.value)  # not the cache it is extracted to


@pytest.mark.parametrize("name, what, info", [
    ("Tyre.fmu", "an FMU", "Tyre.fmu"), ("notes.txt", "a .txt file", "FILE.fmu"),
    ("system", "a suffix-less file", "FILE.fmu")])
def test_only_ssd_and_ssp_are_systems(tmp_path, name, what, info):
    path = tmp_path / name
    path.write_bytes(b"PK\x03\x04")
    with pytest.raises(SystemDescriptionError) as exc:
        ssp.read(path)
    shown = str(path) if info != "FILE.fmu" else info
    assert str(exc.value) == (f"{path}: {what}, not a system: run, check and export need an "
                              f".ssd or .ssp system; `cosim info {shown}` describes an FMU")


def test_parameter_sets_keep_their_names_and_enumeration_items(tmp_path):
    """What was read from sets "road" and "car" is written back in sets of those names;
    values set in code go to a set named after the system; an ssv:Enumeration stays one."""
    from cosim.sspwrite import common_parameter_set
    from cosim.system import EnumerationItem

    inline = SSV.split("\n", 1)[1]
    road = inline.replace('name="p"', 'name="road"').format(
        param("kind", "String", "bump") + param("mode", "Enumeration", "high"))
    car = inline.replace('name="p"', 'name="car"').format(param("Ms", "Real", "2305"))
    path = write_ssd(tmp_path, f'''<ssd:System name="s"><ssd:Elements>
  <ssd:Component name="road" source="R.fmu"><ssd:ParameterBindings><ssd:ParameterBinding>
    <ssd:ParameterValues>{road}</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
  </ssd:Component>
  <ssd:Component name="car" source="C.fmu"><ssd:ParameterBindings><ssd:ParameterBinding>
    <ssd:ParameterValues>{car}</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
  </ssd:Component></ssd:Elements></ssd:System>
''')
    system = ssp.read(path)
    assert system.components["road"].parameters == {"kind": "bump", "mode": "high"}
    assert type(system.components["road"].parameters["mode"]) is EnumerationItem
    system.components["car"].parameters["Mu"] = 325.0     # set in code: no set
    back = ssp.read(ssp.write(system, tmp_path / "back.ssd"))
    names = {c: {s.set_name for s in comp.parameter_sources.values()}
             for c, comp in back.components.items()}
    assert names == {"road": {"road"}, "car": {"car", "t"}}   # "t": the system's name
    assert type(back.components["road"].parameters["mode"]) is EnumerationItem
    assert common_parameter_set(back) == "t"      # more than one name: the system's
    del back.components["car"].parameters["Mu"], back.components["car"].parameters["Ms"]
    assert common_parameter_set(back) == "road"   # one name: that one

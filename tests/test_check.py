"""The system check (cosim/resolve.py, bindings.py, text.py): resolution, refusals, reports.

``resolve`` reads only model descriptions, so these tests use FMU archives that hold
just a hand-written ``modelDescription.xml`` (fmpy reads them like any FMU).
"""
import re
import warnings
import zipfile
from fractions import Fraction
from pathlib import Path

import pytest

import cosim
from cosim import api, resolve, ssp
from cosim.text import check_text, info_text
from cosim.errors import FmuLoadError, IncompatibleConnectionError, SystemDescriptionError
from cosim.system import System, Unit

UNITS = ('<Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>'
         '<Unit name="m"><BaseUnit m="1"/></Unit>'
         '<Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>'
         '<Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>'
         '<Unit name="K"><BaseUnit K="1"/></Unit>')


def make_fmu(path, name, variables, units=UNITS, can_state=False, can_vary=True):
    """An FMU of a description (and an empty binary); ``variables`` are (name, causality, type, unit, start) and
    optionally a variability (default: by causality and type)."""
    sv, outputs = [], []
    for i, (n, causality, type_, unit, start, *variability) in enumerate(variables, 1):
        attrs = (f' unit="{unit}"' if unit else "") + (f' start="{start}"' if start is not None else "")
        variability = variability[0] if variability else {
            "parameter": "tunable", "calculatedParameter": "fixed"}.get(
            causality, "continuous" if type_ == "Real" else "discrete")
        initial = {"parameter": ' initial="exact"', "calculatedParameter": ' initial="calculated"'
                   }.get(causality, "")
        sv.append(f'<ScalarVariable name="{n}" valueReference="{i}" causality="{causality}" '
                  f'variability="{variability}"{initial}><{type_}{attrs}/></ScalarVariable>')
        if causality == "output":
            outputs.append(f'<Unknown index="{i}"/>')
    xml = (f'<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" '
           f'modelName="{name}" guid="{{0}}"><CoSimulation modelIdentifier="{name}" '
           f'canHandleVariableCommunicationStepSize="{"true" if can_vary else "false"}" '
           f'canGetAndSetFMUstate="{"true" if can_state else "false"}"/>'
           + (f"<UnitDefinitions>{units}</UnitDefinitions>" if units else "")
           + f'<ModelVariables>{"".join(sv)}</ModelVariables><ModelStructure><Outputs>'
           f'{"".join(outputs)}</Outputs></ModelStructure></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.writestr(f"binaries/linux64/{name}.so", b"")  # present; never loaded by a check
    return path


@pytest.fixture
def fmus(tmp_path):
    """Source S (outputs in several units) and sink D (inputs in SI)."""
    make_fmu(tmp_path / "S.fmu", "S", [
        ("y_mm", "output", "Real", "mm", None), ("y_degC", "output", "Real", "degC", None),
        ("y_N", "output", "Real", "N", None), ("y_bare", "output", "Real", None, None),
        ("flag", "output", "Boolean", None, None), ("u_s", "input", "Real", "m", "0")])
    make_fmu(tmp_path / "D.fmu", "D", [
        ("u_m", "input", "Real", "m", "0"), ("u_K", "input", "Real", "K", "0"),
        ("u_bare", "input", "Real", None, "0"), ("u_int", "input", "Integer", None, "0"),
        ("k", "parameter", "Real", "m", "1"), ("y", "output", "Real", "m", None)], can_state=True)
    return tmp_path


def system(tmp_path, *connections, **kw):
    s = System("t")
    s.add_component("s", str(tmp_path / "S.fmu"))
    s.add_component("d", str(tmp_path / "D.fmu"))
    for a, b in connections:
        s.connect(a, b, **kw)
    return s


def test_unit_conversion_then_linear_transformation(fmus):
    # 50 mm -> 0.05 m (units first, SSP order), then 2 * 0.05 + 1 = 1.1
    r = resolve.resolve(system(fmus, ("s.y_mm", "d.u_m"), factor=2.0, offset=1.0))
    r.raise_if_errors()
    (c,) = r.connections
    assert c.factor * 50.0 + c.offset == pytest.approx(1.1, rel=1e-14)
    assert (c.factor, c.offset) == pytest.approx((0.002, 1.0), rel=1e-14)
    assert "mm -> m" in c.note and "LinearTransformation" in c.note


def test_offset_unit_composed_with_transformation(fmus):
    # 20 degC -> 293.15 K, then 0.5 * 293.15 - 3 = 143.575
    r = resolve.resolve(system(fmus, ("s.y_degC", "d.u_K"), factor=0.5, offset=-3.0))
    (c,) = r.connections
    assert c.factor * 20.0 + c.offset == pytest.approx(143.575, rel=1e-14)


def test_suppress_unit_conversion_leaves_only_the_transformation(fmus):
    r = resolve.resolve(system(fmus, ("s.y_mm", "d.u_m"), factor=3.0, offset=0.5,
                               suppress_unit_conversion=True))
    (c,) = r.connections
    assert (c.factor, c.offset) == (3.0, 0.5)


def test_ssd_unit_definition_and_connector_unit_used_when_fmu_has_none(fmus):
    s = system(fmus, ("s.y_bare", "d.u_m"))
    s.units["cm"] = Unit("cm", (0, 1, 0, 0, 0, 0, 0, 0), 0.01)
    from cosim.system import Connector
    s.components["s"].connectors["y_bare"] = Connector("y_bare", "output", "Real", "cm")
    (c,) = resolve.resolve(s).connections
    assert c.factor == pytest.approx(0.01, rel=1e-15)


@pytest.mark.parametrize("start, end, exc, pattern", [
    ("x.y_mm", "d.u_m", SystemDescriptionError, "unknown component 'x'"),
    ("s.nope", "d.u_m", SystemDescriptionError, "has no variable 'nope'"),
    ("s.y_mm", "d.y", IncompatibleConnectionError, "d.y is an output; connect an output"),
    ("s.u_s", "d.u_m", IncompatibleConnectionError, "s.u_s is an input to d.u_m is an input"),
    ("s.flag", "d.u_bare", IncompatibleConnectionError, "type mismatch, Boolean to Real"),
    ("s.y_N", "d.u_m", IncompatibleConnectionError, "incompatible units 'N'"),
])
def test_refusals_name_the_connection(fmus, start, end, exc, pattern):
    r = resolve.resolve(system(fmus, (start, end)))
    assert len(r.errors) == 1 and pattern in r.errors[0]
    assert f"{start} -> {end}" in r.errors[0] and "\n" not in r.errors[0]
    with pytest.raises(exc):
        r.raise_if_errors()


def test_two_sources_into_one_input_refused(fmus):
    r = resolve.resolve(system(fmus, ("s.y_mm", "d.u_m"), ("s.y_bare", "d.u_m")))
    assert len(r.errors) == 1 and "d.u_m has two sources" in r.errors[0]
    with pytest.raises(IncompatibleConnectionError):
        r.raise_if_errors()


@pytest.mark.parametrize("made", [False, True])
def test_missing_fmu_under_build_fmus_says_run_cosim_build(tmp_path, made):
    # no build directory, or one without any FMU: the FMUs are not built yet
    if made:
        (tmp_path / "build" / "fmus").mkdir(parents=True)
    s = System("t", source_file=tmp_path / "examples" / "x.ssd")
    s.add_component("road", "../build/fmus/Road.fmu")
    r = resolve.resolve(s)
    assert len(r.errors) == 1 and r.errors[0].endswith("run `pneusim build` first")
    assert "component 'road'" in r.errors[0]
    with pytest.raises(FmuLoadError):
        r.raise_if_errors()


def test_misspelt_fmu_source_gets_the_closest_fmus_and_one_error(tmp_path):
    # a typo in a built directory: the closest names there, not "run `pneusim build`",
    # and one error for the FMU, none for each of its connections
    build = tmp_path / "build" / "fmus"
    build.mkdir(parents=True)
    make_fmu(build / "Road.fmu", "Road", [("z_r", "output", "Real", "m", None)])
    make_fmu(build / "Tyre.fmu", "Tyre", [("z_r", "input", "Real", "m", "0"),
                                          ("F", "output", "Real", "N", None)])
    make_fmu(build / "Table.fmu", "Table", [("y", "output", "Real", None, None)])
    s = System("t", source_file=tmp_path / "examples" / "x.ssd")
    s.add_component("road", "../build/fmus/Road.fmu")
    s.add_component("tyre", "../build/fmus/Tyer.fmu")
    s.add_component("tyre2", "../build/fmus/Zzz.fmu")
    s.connect("road.z_r", "tyre.z_r")
    s.connect("tyre.F", "tyre2.z_r")
    s.connect("road.z_r", "tyre2.z_r")
    r = resolve.resolve(s)
    assert r.errors == [
        f"component 'tyre' in {tmp_path / 'examples' / 'x.ssd'}: FMU ../build/fmus/Tyer.fmu "
        "not found; closest in ../build/fmus: 'Tyre.fmu'",
        f"component 'tyre2' in {tmp_path / 'examples' / 'x.ssd'}: FMU ../build/fmus/Zzz.fmu "
        "not found; ../build/fmus has: Road.fmu, Table.fmu, Tyre.fmu"]
    assert not [w for w in r.warnings if "tyre" in w]  # nor unconnected-input warnings


def test_fmu_missing_from_an_ssp_names_the_archive_and_the_member(fmus, tmp_path):
    archive = ssp.write(system(fmus, ("s.y_mm", "d.u_m")), tmp_path / "t.ssp")
    gutted = tmp_path / "gutted.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(gutted, "w") as dst:
        for item in src.infolist():
            if item.filename != "resources/D.fmu":
                dst.writestr(item, src.read(item))
    r = resolve.resolve(ssp.read(gutted))
    assert r.errors == [f"component 'd' in {gutted}: FMU resources/D.fmu is not in the archive; "
                        "it holds: resources/S.fmu"]
    with pytest.raises(FmuLoadError, match="gutted.ssp: FMU resources/D.fmu"):
        cosim.simulate(gutted, stop=0.01, step=0.001)


def test_binding_error_in_an_ssp_names_the_archive_not_its_extraction(fmus, tmp_path):
    s = system(fmus)
    s.components["d"].parameters["kk"] = 1.0
    archive = ssp.write(s, tmp_path / "t.ssp")
    (error,) = resolve.resolve(ssp.read(archive)).errors
    assert re.match(rf"parameter binding in {re.escape(str(archive))}/SystemStructure.ssd:\d+: d.kk: ",
                    error), error


def test_unconnected_input_warns_unless_bound(fmus):
    s = system(fmus, ("s.y_mm", "d.u_m"))
    warned = {w.split()[1] for w in resolve.resolve(s).warnings}
    assert warned == {"s.u_s", "d.u_K", "d.u_bare", "d.u_int"}
    s.components["d"].parameters.update(u_K=300.0, u_bare=0.0, u_int=0)
    warned = {w.split()[1] for w in resolve.resolve(s).warnings}
    assert warned == {"s.u_s"}


def test_parameter_with_unit_converted_into_fmu_unit(fmus):
    s = system(fmus)
    s.components["d"].parameters["k"] = 250.0
    s.components["d"].parameter_units["k"] = "mm"
    assert resolve.resolve(s).ok
    assert s.components["d"].parameters["k"] == pytest.approx(0.25, rel=1e-15)


def test_check_text_lists_conversion_and_capabilities(fmus):
    r = resolve.resolve(system(fmus, ("s.y_mm", "d.u_m")))
    text = check_text(r)
    assert "s.y_mm -> d.u_m  output -> input  Real  mm -> m" in text
    assert "x 0.001" in text
    assert "canHandleVariableCommunicationStepSize yes" in text
    assert "no step is redone, so canGetAndSetFMUstate is not needed" in text
    assert "(needed" not in text        # no stop time: no shortened last step to need it


def _variable_step_warnings(system):
    """The variable-step warnings of ``cosim.simulate(system)``, which stops before any
    FMU is instantiated (fixture ``no_instantiation``)."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(AssertionError, match="to be instantiated"):
            cosim.simulate(system)
    return [str(w.message) for w in seen
            if "canHandleVariableCommunicationStepSize" in str(w.message)]


@pytest.mark.parametrize("stop, rate, short", [(1.0, 1, False), (1.0005, 1, True),
                                               (1.0, 4, False), (1.002, 4, True),
                                               (1.00025, Fraction(1, 4), False),
                                               (1.0001, Fraction(1, 4), True)])
def test_a_shortened_last_step_needs_variable_steps(tmp_path, stop, rate, short, no_instantiation):
    """Only a last step shortened to the stop time varies the step (1 ms base step,
    the component at rate n or 1/n: its step n ms or 1/n ms)."""
    make_fmu(tmp_path / "F.fmu", "F", [("y", "output", "Real", None, None)], can_vary=False)
    s = System("v", start_time=0.0, stop_time=stop, step=1e-3)
    s.add_component("f", str(tmp_path / "F.fmu"), rate=rate)
    text = check_text(resolve.resolve(s))
    assert ("(needed: its last step is shortened to the stop time)" in text) == short
    needs = _variable_step_warnings(s)
    assert len(needs) == short
    if short:
        assert needs[0].startswith("component 'f': FMU F.fmu does not declare")
        assert f"({float(rate) * 1e-3:.9g} s)" in needs[0]


def test_info_text_of_fmu_lists_variables(fmus):
    text = info_text(fmus / "S.fmu")
    (row,) = [line.split() for line in text.splitlines() if line.split()[:1] == ["y_mm"]]
    assert row[1:4] == ["output", "Real", "mm"]
    assert "canGetAndSetFMUstate: no" in text


def test_export_ssp_is_read_by_fmpy_with_fmus_inside(fmus, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    ssd = ssp.write(system(fmus, ("s.y_mm", "d.u_m"), factor=2.0), tmp_path / "sys" / "t.ssd")
    out, _ = resolve.export_ssp(ssd, tmp_path / "t.ssp")
    with zipfile.ZipFile(out) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/D.fmu", "resources/S.fmu"]
    theirs = read_ssd(str(out), validate=True)  # fmpy's own reader and validation
    assert {c.source for c in theirs.system.elements} == {"resources/S.fmu", "resources/D.fmu"}
    (conn,) = theirs.system.connections
    assert (conn.startElement, conn.startConnector, conn.endElement, conn.endConnector) == \
        ("s", "y_mm", "d", "u_m")
    again = ssp.read(out)
    assert again.components["s"].connectors["y_mm"].unit == "mm" and "mm" in again.units
    assert resolve.resolve(again).connections[0].factor == pytest.approx(0.002)


# -- what can be given a value: bindings, overrides; misspelt names -----------------

ROOT = Path(__file__).resolve().parent.parent
needs_fmus = pytest.mark.skipif(not (ROOT / "build" / "fmus" / "QuarterCar.fmu").exists(),
                                reason="run `pneusim build` first (build/fmus)")


@pytest.fixture
def no_instantiation(monkeypatch):
    """Fail the test if :func:`cosim.simulate` gets as far as creating the slaves."""
    class Refuse:
        def __init__(self, *args):
            raise AssertionError("an FMU was to be instantiated")
    monkeypatch.setattr(api, "_Slaves", Refuse)


@pytest.fixture
def settable(tmp_path):
    """One FMU with a variable of every causality, and a constant."""
    make_fmu(tmp_path / "P.fmu", "P", [
        ("k", "parameter", "Real", "m", "1"), ("u", "input", "Real", None, "0"),
        ("y", "output", "Real", None, None), ("c", "calculatedParameter", "Real", None, None),
        ("l", "local", "Real", None, "0"), ("pi", "output", "Real", None, "3.14", "constant"),
        ("time", "independent", "Real", "s", None)])
    s = System("t")
    s.add_component("p", str(tmp_path / "P.fmu"))
    return s


NOT_SETTABLE = [("y", "an output", 'causality="output" variability="continuous"'),
                ("c", "a calculatedParameter", 'causality="calculatedParameter" '
                 'variability="fixed" initial="calculated"'),
                ("l", "a local variable", 'causality="local"'),
                ("pi", "a constant", 'causality="output" variability="constant"'),
                ("time", "the independent variable", 'causality="independent"')]


@pytest.mark.parametrize("name, what, attrs", NOT_SETTABLE)
def test_binding_of_a_variable_that_cannot_be_set_is_refused(settable, name, what, attrs):
    settable.components["p"].parameters[name] = 1.0
    r = resolve.resolve(settable)
    assert len(r.errors) == 1 and "\n" not in r.errors[0]
    assert r.errors[0].startswith(f"parameter binding: p.{name} is {what}")
    assert attrs in r.errors[0]
    assert r.errors[0].endswith("only parameters and inputs can be given values; those of p: k, u")
    with pytest.raises(SystemDescriptionError):
        r.raise_if_errors()
    assert f"error: parameter binding: p.{name}" in check_text(r)


@pytest.mark.parametrize("name, what, attrs", NOT_SETTABLE)
def test_override_that_cannot_be_set_is_refused_before_instantiation(
        settable, no_instantiation, name, what, attrs):
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.simulate(settable, stop=0.01, step=0.001, params={f"p.{name}": "2"})
    msg = str(exc.value)
    assert msg.startswith(f"parameter override p.{name}=2: p.{name} is {what}")
    assert attrs in msg and msg.endswith("those of p: k, u")
    assert name not in settable.components["p"].parameters  # the caller's system untouched


def test_binding_of_an_output_in_an_ssd_is_refused_naming_the_file(
        settable, no_instantiation, tmp_path):
    settable.components["p"].parameters["y"] = 1.0
    ssd = ssp.write(settable, tmp_path / "bound.ssd")
    line = next(n for n, text in enumerate(ssd.read_text().splitlines(), 1) if 'name="y"' in text)
    r = resolve.resolve(ssp.read(ssd))
    assert r.errors == [f"parameter binding in {ssd.resolve()}:{line}: p.y is an output "
                        '(causality="output" variability="continuous" initial="calculated"): '
                        "only parameters and inputs can be given values; those of p: k, u"]
    with pytest.raises(SystemDescriptionError, match=r"parameter binding in .*bound.ssd:\d+: p.y"):
        cosim.simulate(ssd, stop=0.01, step=0.001)


@needs_fmus
@pytest.mark.parametrize("ssd, name, fragments", [
    ("quarter_car_passive.ssd", "car.a_s",
     ["car.a_s is an output", 'initial="calculated"',
      "those of car: bs, F_act, F_tyre, ks, Ms, Mu"]),
    ("quarter_car_lqr.ssd", "lqr.K1",
     ["lqr.K1 is a calculatedParameter, computed by the FMU", 'causality="calculatedParameter"',
      "those of lqr: bs, defl,"]),
])
def test_override_of_our_fmus_output_or_calculated_parameter_refused(
        no_instantiation, ssd, name, fragments):
    # only model descriptions are read: the FMUs never load in this process
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.simulate(ROOT / "examples" / ssd, stop=0.01, params={name: 1.0})
    assert str(exc.value).startswith(f"parameter override {name}=1.0: ")
    for fragment in fragments:
        assert fragment in str(exc.value)


@pytest.mark.parametrize("start, end, fragments", [
    ("s.y_mmm", "d.u_m", ["has no variable 'y_mmm'", "closest: 'y_mm'",
                          "its outputs: flag, y_bare, y_degC, y_mm, y_N"]),
    ("s.y_mm", "d.u_mm", ["has no variable 'u_mm'", "closest: 'u_m'",
                          "its inputs: u_bare, u_int, u_K, u_m"]),
])
def test_misspelt_connection_end_gets_the_closest_names(fmus, start, end, fragments):
    r = resolve.resolve(system(fmus, (start, end)))
    assert len(r.errors) == 1 and "\n" not in r.errors[0]
    for fragment in fragments:
        assert fragment in r.errors[0]


def test_misspelt_binding_is_refused_with_the_closest_names(fmus, no_instantiation, tmp_path):
    # an error, as a binding of an output is: the run would otherwise use the default
    s = system(fmus)
    s.components["d"].parameters["kk"] = 1.0
    r = resolve.resolve(s)
    assert r.errors == ["parameter binding: d.kk: FMU D.fmu has no variable 'kk'; closest: 'k'; "
                        "its parameters and inputs: k, u_bare, u_int, u_K, u_m"]
    assert not [w for w in r.warnings if w.startswith("parameter")]
    ssd = ssp.write(s, tmp_path / "kk.ssd")
    with pytest.raises(SystemDescriptionError,
                       match=r"parameter binding in .*kk.ssd:\d+: d.kk: .*closest: 'k'"):
        cosim.simulate(ssd, stop=0.01, step=0.001)


@pytest.fixture
def typed(tmp_path):
    """One FMU with a parameter of each type."""
    make_fmu(tmp_path / "T.fmu", "T", [
        ("r", "parameter", "Real", None, "0"), ("i", "parameter", "Integer", None, "0"),
        ("b", "parameter", "Boolean", None, "false"), ("kind", "parameter", "String", None, "x")],
        units=None)
    s = System("t")
    s.add_component("t", str(tmp_path / "T.fmu"))
    return s


@pytest.mark.parametrize("name, value, ssv, fmi", [
    ("kind", 1.0, "ssv:Real value 1.0", "String"),
    ("kind", 1, "ssv:Integer value 1", "String"),
    ("r", True, "ssv:Boolean value true", "Real"),
    ("r", "1.5", "ssv:String value '1.5'", "Real"),
    ("i", 2.0, "ssv:Real value 2.0", "Integer"),    # would have to round: refused
    ("i", False, "ssv:Boolean value false", "Integer"),
    ("b", 1, "ssv:Integer value 1", "Boolean"),
    ("b", "true", "ssv:String value 'true'", "Boolean"),
])
def test_binding_of_the_wrong_type_is_refused_in_the_check(typed, tmp_path, name, value, ssv, fmi):
    typed.components["t"].parameters[name] = value
    ssd = ssp.write(typed, tmp_path / "typed.ssd")
    r = resolve.resolve(ssp.read(ssd))
    line = next(n for n, text in enumerate(ssd.read_text().splitlines(), 1)
                if f'name="{name}"' in text)
    assert r.errors == [f"parameter binding in {ssd.resolve()}:{line}: t.{name} is bound to {ssv}, but "
                        f"the FMU variable (T.fmu) is of type {fmi}; bind it as ssv:{fmi}"]


def test_integer_binding_of_a_real_is_the_same_number(typed):
    typed.components["t"].parameters.update(r=3, i=4, b=True, kind="bump")
    r = resolve.resolve(typed)
    assert r.ok, r.errors
    assert typed.components["t"].parameters == {"r": 3.0, "i": 4, "b": True, "kind": "bump"}
    assert type(typed.components["t"].parameters["r"]) is float


@pytest.mark.filterwarnings("ignore::cosim.CosimWarning")  # the unconnected inputs
@pytest.mark.parametrize("kw", [{"record": "d.y"}, {"record": ["d.y"]},
                                {"params": ["d.k=2", "d.u_int=3"]}, {"params": "d.k=2"},
                                {"params": {"d.k": 2}}])
def test_api_takes_one_record_name_and_cli_style_params(fmus, no_instantiation, kw):
    with pytest.raises(AssertionError, match="to be instantiated"):  # got that far
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001, **kw)


@pytest.mark.filterwarnings("ignore::cosim.CosimWarning")
@pytest.mark.parametrize("params, exc, message", [
    ({"d.k": True}, SystemDescriptionError, "parameter 'd.k': True is a bool, not a valid Real"),
    ({"d.u_int": False}, SystemDescriptionError,
     "parameter 'd.u_int': False is a bool, not a valid Integer"),
    (["d.k"], SystemDescriptionError, "params 'd.k': expected COMPONENT.VARIABLE=VALUE"),
    ([42], cosim.CosimError, "params 42: expected 'COMPONENT.VARIABLE=VALUE' or a (name, value) pair"),
    (7, TypeError, "params: expected a dict or a list of 'COMPONENT.VARIABLE=VALUE', not int"),
])
def test_api_refuses_bool_numbers_and_malformed_params(fmus, no_instantiation, params, exc, message):
    with pytest.raises(exc) as info:
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001, params=params)
    assert str(info.value) == message and isinstance(info.value, cosim.CosimError)


def test_api_out_that_cannot_be_written_fails_before_the_run(fmus, no_instantiation, tmp_path):
    from cosim.errors import OutputError

    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError) as info:
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001,
                       out=tmp_path / "file" / "x.csv")
    assert str(info.value) == f"cannot write {tmp_path / 'file' / 'x.csv'}: {tmp_path / 'file'}: Not a directory"


@pytest.mark.filterwarnings("ignore::cosim.CosimWarning")  # the unconnected inputs
@pytest.mark.parametrize("kw, fragments", [
    ({"params": {"d.kk": 1}}, ["component 'd' (D.fmu) has no variable 'kk'", "closest: 'k'",
                               "its parameters and inputs: k, u_bare"]),
    ({"record": ["d.yy"]}, ["component 'd' (D.fmu) has no variable 'yy'", "closest: 'y'",
                            "its outputs: y"]),
])
def test_misspelt_override_or_record_gets_the_closest_names(fmus, no_instantiation, kw, fragments):
    with pytest.raises(FmuLoadError) as exc:
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001, **kw)
    for fragment in fragments:
        assert fragment in str(exc.value)


@pytest.mark.parametrize("stop, short", [(1.0, True), (1.0005, False)])
def test_a_shortened_last_step_is_counted_from_the_start_time(tmp_path, stop, short,
                                                              no_instantiation):
    """Start 0.5 ms, steps of 1 ms: stop 1 s is a multiple of the step but shortens the
    last one; 1.0005 s is start + 1000 steps and does not."""
    make_fmu(tmp_path / "F.fmu", "F", [("y", "output", "Real", None, None)], can_vary=False)
    s = System("v", start_time=0.0005, stop_time=stop, step=1e-3)
    s.add_component("f", str(tmp_path / "F.fmu"))
    needs = _variable_step_warnings(s)
    assert len(needs) == short
    if short:
        assert needs[0].endswith("choose a stop time that is start + a whole number of its "
                                 "steps (0.001 s)")


def test_api_sidecar_that_cannot_be_written_fails_before_the_run(fmus, no_instantiation,
                                                                  tmp_path):
    from cosim.errors import OutputError

    (tmp_path / "x.json").mkdir()
    with pytest.raises(OutputError) as info:
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001,
                       out=tmp_path / "x.csv")
    assert str(info.value) == f"cannot write {tmp_path / 'x.json'}: Is a directory"
    with pytest.raises(OutputError) as info:  # the CSV would be its own sidecar
        cosim.simulate(system(fmus, ("s.y_mm", "d.u_m")), stop=0.01, step=0.001,
                       out=tmp_path / "y.json")
    assert str(info.value).startswith(f"cannot write {tmp_path / 'y.json'}: the CSV file")

"""Property-based tests (hypothesis) of the co-simulation master's pure parts.

No FMU is run here: the SSD reader, the unit conversion, the connection resolution, the
fixed-step time grid (driven with recording stand-in slaves) and the name rules are
exercised in this process. Each property is checked against a source of its own: the
SSP 1.0 XSDs shipped with fmpy and fmpy's own SSD reader, the SSP/FMI ``BaseUnit``
definition evaluated in exact rational arithmetic (:class:`fractions.Fraction`), the
communication points ``start + k·step`` in exact arithmetic, and the name rule of
docs/interfaces.md (a ``component.variable`` splits at its first dot).

Every test has its own settings (:func:`props`): a fixed derandomized example sequence,
so CI reruns the same examples, no example database, no deadline.
"""
from __future__ import annotations

import functools
import math
import os
import re
import tempfile
import zipfile
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
from lxml import etree

from cosim import resolve, ssp, sspwrite, units
from cosim.algorithm import FixedStepAlgorithm, shortened_last_step
from cosim.cli import _param
from cosim.errors import CosimError, IncompatibleConnectionError, SystemDescriptionError
from cosim.modeldesc import ModelDescription, Variable
from cosim.plan import periods
from cosim.slave import Batch, Slave
from cosim.system import Connection, System, Unit, split_name

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "quarter_car_lqr.ssd"
XSD = Path(__import__("fmpy").__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
N = {"ssd": ssp.SSD_NS, "ssc": ssp.SSC_NS, "ssv": ssp.SSV_NS, "pc": ssp.PC_NS, "osp": ssp.OSP_NS}
EPS = 2.0 ** -52


def props(n: int, **more):
    """Settings of one test: ``n`` examples, reproducible in CI."""
    return settings(max_examples=n, derandomize=True, database=None, deadline=None,
                    print_blob=False, **more)


# -- 1. the SSD reader on mutated files ----------------------------------------------

def _fragment(xml: str):
    decl = " ".join(f'xmlns:{k}="{v}"' for k, v in N.items())
    return etree.fromstring(f"<w {decl}>{xml}</w>")[0]


def _enriched():
    """The example with one of each optional part the reader interprets: Integer and
    Boolean parameters, a rate and an OSP step hint annotation, a connector unit,
    ssd:Units, a LinearTransformation."""
    root = etree.parse(str(EXAMPLE)).getroot()
    root.find(".//ssd:Component[@name='lqr']", N).append(_fragment(
        '<ssd:Annotations><ssc:Annotation type="org.pneusim.cosim">'
        '<pc:Component rate="1/4"/></ssc:Annotation></ssd:Annotations>'))
    root.find(".//ssd:Component[@name='tyre']", N).append(_fragment(
        '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
        '<osp:StepSizeHint value="0.002"/></ssc:Annotation></ssd:Annotations>'))
    root.find(".//ssv:Parameters", N).extend(_fragment(
        '<ssv:Parameters><ssv:Parameter name="n"><ssv:Integer value=" 3"/></ssv:Parameter>'
        '<ssv:Parameter name="on"><ssv:Boolean value="1"/></ssv:Parameter></ssv:Parameters>'))
    root.find(".//ssd:Connector[@name='z_r']", N).append(_fragment('<ssc:Real unit="mm"/>'))
    root.find(".//ssd:Connection", N).append(
        _fragment('<ssc:LinearTransformation factor="2.5" offset="-0.001"/>'))
    root.find("ssd:DefaultExperiment", N).addprevious(_fragment(
        '<ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001" offset="0"/>'
        '</ssc:Unit></ssd:Units>'))
    return root


BASES = (etree.tostring(etree.parse(str(EXAMPLE)).getroot()), etree.tostring(_enriched()))
TAGS = ("Component", "Connector", "Connectors", "Connection", "Connections", "Elements",
        "System", "ParameterBinding", "ParameterBindings", "ParameterValues", "Parameter",
        "Real", "String", "Integer", "Boolean", "DefaultExperiment", "Annotations",
        "Annotation", "Units", "Unit", "BaseUnit", "LinearTransformation",
        "BooleanMappingTransformation", "SignalDictionary")
ATTRS = ("name", "kind", "source", "type", "startElement", "startConnector", "endElement",
         "endConnector", "startTime", "stopTime", "rate", "value", "unit", "factor",
         "offset", "prefix", "version", "sourceBase", "suppressUnitConversion", "m", "s")
INTERPRETED = ("Component", "Connector", "Connection", "Unit", "BaseUnit", "Real",
               "LinearTransformation", "DefaultExperiment", "ParameterBinding")
#: the step annotations, which no XSD validates: (namespace, element) -> attribute
STEP_ANNOTATIONS = {(ssp.PC_NS, "Experiment"): "stepSize",
                    (ssp.OSP_NS, "FixedStepAlgorithm"): "baseStepSize",
                    (ssp.OSP_NS, "StepSizeHint"): "value"}
JUNK = st.one_of(
    st.sampled_from(["", "abc", "1e400", "-1e400", "-0", "NaN", "INF", "-INF", "1/0", "0",
                     "-1", "1/3", "2/3", "3", "0x10", "1,5", " 1 ", "1e", "--1", "a.b",
                     "true", "1e-320", "road", "car.v_u", "input", "output", "parameter"]),
    st.floats().map(repr),
    st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=6))
#: what a number may be garbled to: no number, none we can use, or another number
GARBLED_NUMBER = st.one_of(
    st.sampled_from(["INF", "-INF", "NaN", "1e400", "-1e400", "1e", "2.5E-", "1e-320", "-0",
                     "0", "-1", "1/3", "2/3", "3", " 1 ", "1,5", "0x10", "abc", ""]),
    st.floats().map(repr), JUNK)
#: an exponent without digits ("1e", "2.5E-"): an xs:double to libxml2, no number to float()
DANGLING_EXPONENT = st.from_regex(r"[-+]?[0-9]{1,3}(\.[0-9]{0,2})?[eE][-+]?", fullmatch=True)


def _step_annotation(el) -> bool:
    q = etree.QName(el)
    return (q.namespace, q.localname) in STEP_ANNOTATIONS


@st.composite
def mutated_ssd(draw) -> str:
    """The example (plain or enriched) after 1-3 mutations of its tree, maybe truncated."""
    root = etree.fromstring(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        nodes = [e for e in root.iter() if isinstance(e.tag, str)]
        if draw(st.booleans()):  # half the time an element of a kind the reader interprets
            kind = draw(st.sampled_from(INTERPRETED))
            nodes = [e for e in nodes if etree.QName(e).localname == kind] or nodes
        el = nodes[draw(st.integers(0, len(nodes) - 1))]
        parent = el.getparent()
        op = draw(st.sampled_from(["delete", "duplicate", "rename", "drop-attribute",
                                   "rename-attribute", "set-attribute", "garble-number",
                                   "garble-number"]))
        if op in ("delete", "duplicate") and parent is not None:
            if op == "delete":
                parent.remove(el)
            else:
                parent.insert(parent.index(el), etree.fromstring(etree.tostring(el)))
        elif op == "rename":
            el.tag = "{%s}%s" % (draw(st.sampled_from([ssp.SSD_NS, ssp.SSC_NS])),
                                 draw(st.sampled_from(TAGS)))
        elif op == "set-attribute":
            el.set(draw(st.sampled_from(ATTRS)), draw(JUNK))
        elif op == "garble-number":
            numeric = [(e, k) for e in nodes
                       for k, v in e.attrib.items() if re.fullmatch(r"[-+0-9.eE/]+", v)]
            if numeric:
                e, k = numeric[draw(st.integers(0, len(numeric) - 1))]
                e.set(k, draw(GARBLED_NUMBER))
        elif el.attrib:
            key = draw(st.sampled_from(sorted(el.attrib)))
            value = el.attrib.pop(key)
            if op == "rename-attribute":
                el.set(draw(st.sampled_from(ATTRS)), value)
    text = etree.tostring(root, encoding="unicode")
    if draw(st.integers(0, 5)) == 0:  # cut short anywhere
        text = text[:draw(st.integers(0, len(text) - 1))]
    return text


@functools.lru_cache(maxsize=None)
def _xsd():
    return etree.XMLSchema(etree.parse(str(XSD)))


def _xsd_valid(text: str) -> bool:
    """The independent verdict: well-formed and valid against fmpy's SSP 1.0 XSD."""
    try:
        tree = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError:
        return False
    return _xsd().validate(tree)


def _typed_as_ssv(type_: str, text: str):
    return {"Real": float, "Integer": int, "String": str,
            "Boolean": lambda v: v.strip() in ("true", "1")}[type_](text)


def _fmpy_view(text: str):
    """What fmpy's own SSD reader sees in ``text`` (packed as the .ssp it reads):
    components with their source, connector kinds and inline parameter values,
    connections, units; None where fmpy cannot read it."""
    from fmpy.ssp.ssd import read_ssd

    with tempfile.TemporaryDirectory(prefix="prop_fmpy_") as tmp:
        archive = Path(tmp) / "m.ssp"
        with zipfile.ZipFile(archive, "w") as zf:
            zf.writestr("SystemStructure.ssd", text)
        try:
            theirs = read_ssd(str(archive), validate=False)
        except Exception:  # noqa: BLE001 - only an oracle where it reads the file
            return None
    if theirs.system.parameterBindings:
        return None  # system-level bindings: not compared
    comps = {}
    for e in theirs.system.elements:
        params = {}
        for b in e.parameterBindings:
            for ps in b.parameterValues:
                for p in ps.parameters:
                    params[(b.prefix or "") + p.name] = _typed_as_ssv(p.type, p.value)
        comps[e.name] = (e.source, {c.name: c.kind for c in e.connectors}, params)
    conns = [((c.startElement or "", c.startConnector), (c.endElement or "", c.endConnector))
             for c in theirs.system.connections]
    unit_table = {u.name: Unit(u.name, tuple(getattr(u, b) for b in units.BASE_UNITS),
                               u.factor, u.offset) for u in theirs.units}
    return comps, conns, unit_table


def _numbers(obj):
    """Every float in ``obj`` (nested dicts, lists, tuples, units)."""
    if isinstance(obj, float):
        yield obj
    elif isinstance(obj, Unit):
        yield from (obj.factor, obj.offset)
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _numbers(v)


def _our_view(system: System):
    comps = {n: (c.source, {k: v.kind for k, v in c.connectors.items()}, c.parameters)
             for n, c in system.components.items()}
    return comps, [(c.start, c.end) for c in system.connections], system.units


def _read_or_refuse(text: str):
    """Read ``text`` as a file; return (system or None, the path). A refusal must be a
    SystemDescriptionError whose message is one line that starts with the file's path
    (or with that of a file it references: an .ssv next to it)."""
    with tempfile.TemporaryDirectory(prefix="prop_ssd_") as tmp:
        path = Path(tmp) / "mutated.ssd"
        path.write_text(text, encoding="utf-8")
        try:
            return ssp.read(path), path
        except CosimError as exc:
            msg = str(exc)
            assert isinstance(exc, SystemDescriptionError), (type(exc), msg)
            assert "\n" not in msg, msg
            assert msg.startswith(f"{path}:") or msg.startswith(f"{path.parent}{os.sep}"), msg
            event("refused: " + ("not well-formed" if "well-formed" in msg else
                                 "schema" if ".xsd)" in msg else "by the reader"))
            return None, path


@props(200)
@given(mutated_ssd())
def test_a_mutated_ssd_loads_or_is_refused_in_one_line_naming_the_file(text):
    system, _ = _read_or_refuse(text)
    if system is None:
        return
    event("loaded")
    assert _xsd_valid(text)  # nothing the schema forbids gets through
    assert "." not in "".join(system.components)
    ours = _our_view(system)
    times = (system.start_time, system.stop_time, system.step)
    assert all(math.isfinite(x) for x in _numbers((ours, times))), (ours, times)  # no INF/NaN
    theirs = _fmpy_view(text)  # and fmpy's reader finds the same system in it
    if theirs is not None:
        event("compared with fmpy.ssp.ssd")
        assert ours == theirs


@props(60)
@given(st.data())
def test_a_garbled_step_annotation_is_refused_in_one_line_naming_the_file(data):
    """The step annotations, which no XSD validates (once a ValueError or, for a step
    hint of 'INF', an OverflowError): any text loads as a finite step or is refused."""
    root = etree.fromstring(BASES[1])
    targets = [e for e in root.iter() if isinstance(e.tag, str) and _step_annotation(e)]
    for el in data.draw(st.lists(st.sampled_from(targets), min_size=1, max_size=3, unique=True)):
        el.set(STEP_ANNOTATIONS[(etree.QName(el).namespace, etree.QName(el).localname)],
               data.draw(GARBLED_NUMBER))
    system, _ = _read_or_refuse(etree.tostring(root, encoding="unicode"))
    if system is not None:
        assert system.step is None or math.isfinite(system.step)
        assert all(c.rate > 0 for c in system.components.values())


def _read_back(system: System, el, key: str):
    """Where the enriched example's xs:double ``key`` of ``el`` is in the System read."""
    name = etree.QName(el).localname
    if key in ("startTime", "stopTime"):
        return system.start_time if key == "startTime" else system.stop_time
    if name == "Real":
        return system.components["road"].parameters[el.getparent().get("name")]
    holder = system.units["mm"] if name == "BaseUnit" else system.connections[0].transformation
    return getattr(holder, key)


def _double_attributes(root):
    for e in root.iter():
        if not isinstance(e.tag, str):
            continue
        name = etree.QName(e).localname
        for k in e.attrib:
            if k in ("startTime", "stopTime") or (name == "Real" and k == "value") \
                    or (name in ("BaseUnit", "LinearTransformation") and k in ("factor", "offset")):
                yield e, k


@props(150)
@given(st.data())
def test_a_number_in_the_ssd_is_read_as_the_float_of_its_text_or_refused(data):
    """One xs:double of the example replaced by any text: read as ``float(text)`` if the
    schema takes the text and it is a finite number, else refused in one line. libxml2
    takes '1e' (an exponent without digits) and 'INF' for xs:double (those once escaped
    float() as ValueError, or were read as inf)."""
    root = etree.fromstring(BASES[1])
    el, key = data.draw(st.sampled_from(list(_double_attributes(root))))
    text = data.draw(st.one_of(GARBLED_NUMBER, DANGLING_EXPONENT,
                               st.floats(allow_nan=False).map(repr)))
    el.set(key, text)
    document = etree.tostring(root, encoding="unicode")
    try:
        number = float(text)
    except ValueError:
        number = math.nan
    system, _ = _read_or_refuse(document)
    assert (system is not None) == (_xsd_valid(document) and math.isfinite(number))
    if system is not None:
        event("read")
        got = _read_back(system, el, key)
        assert got == number and type(got) is float


# -- 2. units: value_SI = factor * value + offset --------------------------------------

EXPONENTS = st.tuples(*[st.integers(-3, 3)] * 8)
FACTOR = st.builds(lambda m, e, s: s * m * 10.0 ** e, st.floats(1.0, 10.0), st.integers(-4, 4),
                   st.sampled_from([1.0, 1.0, 1.0, -1.0]))


def magnitude(top: float):
    """0 or a float of magnitude 1e-6..top, either sign: no product of two of them (or
    with a factor) is subnormal, where no relative 1e-12 is left to hold."""
    return st.one_of(st.just(0.0), st.floats(1e-6, top), st.floats(-top, -1e-6))


OFFSET = magnitude(500.0)
VALUE = magnitude(1e3)


def unit_of(exponents, name):
    return st.builds(Unit, st.just(name), st.just(exponents), FACTOR, OFFSET)


@st.composite
def compatible(draw, n):
    exps = draw(EXPONENTS)
    return [draw(unit_of(exps, f"u{i}")) for i in range(n)]


def convert(a: Unit, b: Unit, x: float) -> float:
    f, o = units.conversion(a.name, a, b.name, b)
    return f * x + o


def si(u: Unit, x) -> Fraction:
    """The SSP/FMI definition, exactly: value_SI = factor * value + offset."""
    return Fraction(u.factor) * Fraction(x) + Fraction(u.offset)


def scale(u: Unit, x) -> float:
    """The size of the terms of ``si`` (what a rounding error is relative to)."""
    return abs(u.factor * x) + abs(u.offset)


@props(200)
@given(compatible(2), VALUE)
def test_conversion_keeps_the_si_value_and_its_inverse_is_the_identity(pair, x):
    a, b = pair
    w = convert(a, b, x)
    # the converted value denotes the same SI quantity (exact arithmetic on the floats)
    assert abs(float(si(a, x) - si(b, w))) <= 1e-12 * (scale(a, x) + scale(b, w))
    # and back: a -> b -> a is the identity, relative to what the offsets put in
    back = convert(b, a, w)
    assert abs(back - x) <= 1e-12 * (abs(x) + (abs(a.offset) + abs(b.offset)) / abs(a.factor))


@props(150)
@given(compatible(3), VALUE)
def test_conversion_composes_a_to_b_to_c_is_a_to_c(triple, x):
    a, b, c = triple
    direct = convert(a, c, x)
    via = convert(b, c, convert(a, b, x))
    size = abs(x) + sum(abs(u.offset) for u in triple) / abs(a.factor)
    assert abs(via - direct) <= 1e-12 * abs(a.factor / c.factor) * size


@props(100)
@given(EXPONENTS, EXPONENTS, FACTOR, OFFSET, FACTOR, OFFSET)
def test_different_exponents_are_refused_naming_both_units(ea, eb, fa, oa, fb, ob):
    assume(ea != eb)
    a, b = Unit("ua", ea, fa, oa), Unit("ub", eb, fb, ob)
    with pytest.raises(IncompatibleConnectionError) as err:
        units.conversion(a.name, a, b.name, b, "x.y -> z.w")
    msg = str(err.value)
    assert msg.startswith("x.y -> z.w: ") and "'ua'" in msg and "'ub'" in msg
    assert "\n" not in msg


@props(40)
@given(compatible(2), st.sampled_from([0.0, -0.0, math.inf, -math.inf, math.nan]),
       st.booleans())
def test_a_unit_of_factor_zero_or_not_finite_is_refused_naming_it(pair, factor, first):
    """A BaseUnit factor of 0 (the XSD allows it) once made the conversion divide by
    zero, which escaped resolve.resolve and `cosim check`; now it is refused, as is an
    infinite or NaN factor, on either side of a connection."""
    a, b = pair
    bad = Unit("bad", a.exponents, factor, b.offset)
    start, end = (bad, b) if first else (a, bad)
    with pytest.raises(IncompatibleConnectionError) as err:
        units.conversion(start.name, start, end.name, end, "x.y -> z.w")
    assert str(err.value).startswith("x.y -> z.w: ") and "'bad'" in str(err.value)
    assert "\n" not in str(err.value)


def _md(name, variables) -> ModelDescription:
    """A model description without an FMU: Real variables ``{name: causality}``."""
    vs = {v: Variable(v, i, "Real", c, "continuous", None, 0.0, None, None)
          for i, (v, c) in enumerate(variables.items())}
    return ModelDescription(Path(f"{name}.fmu"), name, name, "", "2.0", vs, {}, {}, True,
                            False, None, None, fmpy=None)


def _num(x: float) -> str:
    return repr(float(x))


@props(120)
@given(compatible(2), magnitude(100.0), magnitude(100.0), st.booleans(), st.booleans(), VALUE)
def test_a_connection_applies_its_linear_transformation_after_the_unit_conversion(
        pair, k, c, suppress, with_lt, x):
    """An SSD written here (ssd:Units, connector units, a LinearTransformation) is read
    by cosim.ssp and resolved against model descriptions without FMUs: the resolved
    ``end = factor * start + offset`` is SSP's ``k * convert(x) + c`` (units first)."""
    a, b = pair
    exps = "".join(f' {n}="{e}"' for n, e in zip(units.BASE_UNITS, a.exponents) if e)
    unit_defs = "".join(
        f'<ssc:Unit name="{u.name}"><ssc:BaseUnit{exps} factor="{_num(u.factor)}" '
        f'offset="{_num(u.offset)}"/></ssc:Unit>' for u in pair)
    lt = (f'<ssc:LinearTransformation factor="{_num(k)}" offset="{_num(c)}"/>'
          if with_lt else "")
    sup = ' suppressUnitConversion="true"' if suppress else ""
    text = (
        '<?xml version="1.0" encoding="UTF-8"?>'
        f'<ssd:SystemStructureDescription xmlns:ssd="{ssp.SSD_NS}" xmlns:ssc="{ssp.SSC_NS}" '
        'version="1.0" name="t"><ssd:System name="t"><ssd:Elements>'
        '<ssd:Component name="p" source="P.fmu"><ssd:Connectors>'
        f'<ssd:Connector name="y" kind="output"><ssc:Real unit="{a.name}"/></ssd:Connector>'
        '</ssd:Connectors></ssd:Component>'
        '<ssd:Component name="q" source="Q.fmu"><ssd:Connectors>'
        f'<ssd:Connector name="u" kind="input"><ssc:Real unit="{b.name}"/></ssd:Connector>'
        '</ssd:Connectors></ssd:Component></ssd:Elements><ssd:Connections>'
        f'<ssd:Connection startElement="p" startConnector="y" endElement="q" endConnector="u"{sup}>'
        f'{lt}</ssd:Connection></ssd:Connections></ssd:System>'
        f'<ssd:Units>{unit_defs}</ssd:Units></ssd:SystemStructureDescription>')
    system, _ = _read_or_refuse(text)
    assert system is not None
    models = {"p": _md("P", {"y": "output"}), "q": _md("Q", {"u": "input"})}
    resolved, _row = resolve._resolve_one(system.connections[0], system, models)
    got = resolved.factor * x + resolved.offset
    # SSP 1.0: the unit conversion (value in b with the same SI value), then end = k w + c
    w = x if suppress else (si(a, x) - Fraction(b.offset)) / Fraction(b.factor)
    want = Fraction(k) * w + Fraction(c) if with_lt else w
    terms = abs(x) if suppress else (scale(a, x) + abs(b.offset)) / abs(b.factor)
    size = (abs(k) * terms + abs(c)) if with_lt else terms
    assert abs(got - float(want)) <= 1e-12 * size


# -- 3. the fixed-step time grid -------------------------------------------------------

class _Model:
    """A model description with no variables: the algorithm only schedules its steps."""

    feedthrough: dict = {}
    variables: dict = {}

    def by_causality(self, causality):
        return []


class _Slave(Slave):
    """Records every ``do_step(t, h)``; the rest of the FMI calls do nothing. It has
    no raw calls, so the executor steps it through :meth:`do_step`."""

    name = "stand-in"

    def __init__(self):
        self.steps = []
        self._time = None

    @property
    def time(self):
        return self._time

    def do_step(self, t, h):
        self.steps.append((t, h))
        self._time = t + h

    def setup_experiment(self, start, stop=None, tolerance=None):
        self._time = start

    def batch(self, type_, vrs, out=None):
        return Batch(type_, vrs, out)

    def instantiate(self):
        pass

    def enter_initialization_mode(self):
        pass

    def exit_initialization_mode(self):
        pass

    def get(self, batch):
        pass

    def set(self, batch):
        pass

    def set_string(self, vrs, values):
        pass

    def get_string(self, vrs):
        return [""] * len(vrs)

    def reset(self):
        self._time = None

    def terminate(self):
        pass

    def free(self):
        pass

    def raw_calls(self):
        return None


RATES = st.sampled_from([Fraction(1), Fraction(1, 2), Fraction(1, 3), Fraction(1, 4),
                         Fraction(1, 5), Fraction(2), Fraction(3), Fraction(5)])


@st.composite
def grid(draw):
    """(rates, start, stop, base step): the stop either a whole number of the smallest
    micro-ticks after the start (as floats give it) or a clear fraction of one past it."""
    rates = {f"c{i}": r for i, r in enumerate(draw(st.lists(RATES, min_size=1, max_size=3)))}
    start = draw(st.one_of(st.just(0.0), st.floats(-5.0, 5.0)))
    step = draw(st.floats(1e-3, 0.5))
    lcd = math.lcm(*(r.denominator for r in rates.values()))
    ticks = draw(st.integers(1, 25 * lcd) | st.integers(1, 250 * lcd))
    frac = draw(st.one_of(st.just(0.0), st.floats(0.001, 0.999)))
    stop = start + (ticks + frac) * (step / lcd)
    assume(stop > start)
    return rates, start, stop, step


def _whole(q: Fraction) -> bool:
    return abs(q - round(q)) <= 1e-9 * q


@props(120)
@given(grid())
def test_every_component_steps_on_start_plus_k_steps_and_ends_exactly_at_the_stop(case):
    """Recording stand-in slaves: each component's communication points are
    ``start + k * (rate * H)`` to float resolution however many steps came before (no
    drift), its steps are ``rate * H`` but for the last, which is shortened to end at
    the stop time exactly when ``stop - start`` is not a whole multiple of its step."""
    rates, start, stop, step = case
    tol = 4 * EPS * (abs(start) + abs(stop))  # the floats' resolution, not k of it: no drift
    slaves = {c: _Slave() for c in rates}
    alg = FixedStepAlgorithm(slaves, {c: _Model() for c in rates}, [], step, rates=rates,
                             record=[])
    # step() returns the base points start + j*H, then the last micro-tick point if it
    # is short of the stop time and not a base point, then the stop time itself
    span = Fraction(stop) - Fraction(start)
    lcd = math.lcm(*(r.denominator for r in rates.values()))
    tick = Fraction(step) / lcd
    whole_ticks = _whole(span / tick)
    n_ticks = round(span / tick) if whole_ticks else math.floor(span / tick)
    marks = list(range(lcd, n_ticks + 1, lcd)) + ([n_ticks] if n_ticks % lcd else [])
    points = [Fraction(start) + m * tick for m in marks]
    points = (points[:-1] if whole_ticks else points) + [Fraction(stop)]
    alg.initialize(start, stop)
    expected_calls, returned = alg.n_steps, []
    while not alg.done and len(returned) <= len(points):
        returned.append(alg.step())
    assert alg.done and len(returned) == len(points) == expected_calls
    assert returned[-1] == stop
    for t, exact in zip(returned, points):
        assert abs(t - float(exact)) <= tol
    shortened = shortened_last_step(rates, start, stop, step)
    for c, slave in slaves.items():
        own = rates[c] * Fraction(step)  # the component's communication step, exactly
        q = span / own
        full = round(q) if _whole(q) else math.floor(q)
        short = not _whole(q)
        event("a shortened last step" if short else "ends on a whole step")
        assert len(slave.steps) == full + short, c
        for k, (t, h) in enumerate(slave.steps):
            assert abs(t - float(Fraction(start) + k * own)) <= tol, (c, k)  # start + k step
            if k < full:
                assert abs(h - float(own)) <= 4 * EPS * float(own), (c, k)
        t_last, h_last = slave.steps[-1]
        assert abs(t_last + h_last - stop) <= tol
        last_full = float(Fraction(start) + full * own)
        assert last_full <= stop or _whole(q)
        assert stop - last_full < float(own)
        # the shortened last step is exactly what shortened_last_step predicts
        assert (c in shortened) == short, c
        if short:
            assert abs(shortened[c] - last_full) <= tol
            assert 0 < h_last < float(own)


@props(150)
@given(st.dictionaries(st.sampled_from("abcdef"),
                       st.one_of(st.integers(1, 12).map(Fraction),
                                 st.integers(1, 12).map(lambda n: Fraction(1, n))),
                       min_size=1))
def test_micro_ticks_are_the_least_common_grid_of_the_rates(rates):
    ticks_per_step, period = periods(rates)
    # every component's step is a whole number of micro-ticks: rate * H = period * H / L
    assert all(Fraction(period[c], ticks_per_step) == r for c, r in rates.items())
    # and the grid is the coarsest that does it: L is the lcm of the denominators
    assert ticks_per_step == math.lcm(*(r.denominator for r in rates.values()))
    assert math.gcd(ticks_per_step, *period.values()) == 1


@props(50)
@given(st.integers(1, 6), st.integers(2, 6))
def test_a_rate_neither_n_nor_1_over_n_is_refused(num, den):
    rate = Fraction(num, den)
    assume(rate.numerator != 1 and rate.denominator != 1)
    with pytest.raises(SystemDescriptionError, match="n or 1/n"):
        periods({"x": Fraction(1), "y": rate})


# -- 4. names: component.variable splits at the first dot ------------------------------

#: characters XML 1.0 can hold in an attribute as they are (no controls, which
#: attribute-value normalization turns into spaces, no surrogates or non-characters)
XML_TEXT = st.characters(codec="utf-8", exclude_categories=("Cs", "Cc", "Cn"))
COMPONENT = st.text(XML_TEXT, min_size=1, max_size=8).filter(lambda s: "." not in s)
VARIABLE = st.text(XML_TEXT, min_size=1, max_size=10)


@props(200)
@given(COMPONENT, VARIABLE)
def test_a_qualified_name_splits_at_its_first_dot(comp, var):
    assert split_name(f"{comp}.{var}") == (comp, var)
    assert str(Connection((comp, var), (comp, var))) == f"{comp}.{var} -> {comp}.{var}"
    if comp.strip() == comp and var.strip() == var and "=" not in comp + var:
        assert _param(f"{comp}.{var}=1") == (f"{comp}.{var}", "1")


@props(100)
@given(st.text(XML_TEXT, max_size=10))
def test_a_name_without_component_or_variable_is_refused(text):
    for bad in (text.replace(".", ""), "." + text, text.replace(".", "") + "."):
        with pytest.raises(SystemDescriptionError, match="COMPONENT.VARIABLE"):
            split_name(bad)


SSV_VALUE = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                      st.integers(-2**31, 2**31 - 1), st.booleans(), st.text(XML_TEXT, max_size=6))


@props(60)
@given(st.lists(COMPONENT, min_size=1, max_size=3, unique=True), st.data())
def test_names_and_values_survive_writing_and_reading_an_ssd(comps, data):
    """``System`` -> cosim.sspwrite -> file -> cosim.ssp: the same components, rates,
    parameters (type and value) and connections, whatever characters the names hold."""
    start = data.draw(st.floats(-1e3, 1e3))
    s = System("t", start_time=start, stop_time=start + data.draw(st.floats(1e-3, 1e3)),
               step=data.draw(st.floats(1e-6, 1.0)))
    for c in comps:
        s.add_component(c, "x.fmu", rate=data.draw(RATES), parameters=data.draw(
            st.dictionaries(VARIABLE | VARIABLE.map(lambda v: f" {v} "), SSV_VALUE, max_size=3)))
    for _ in range(data.draw(st.integers(0, 3))):
        start = f"{data.draw(st.sampled_from(comps))}.{data.draw(VARIABLE)}"
        end = f"{data.draw(st.sampled_from(comps))}.{data.draw(VARIABLE)}"
        s.connect(start, end, factor=data.draw(st.none() | st.floats(-1e3, 1e3)))
    text = sspwrite.to_bytes(s, {c: "x.fmu" for c in comps}).decode("utf-8")
    back, _ = _read_or_refuse(text)
    assert back is not None
    assert (back.start_time, back.stop_time, back.step) == (s.start_time, s.stop_time, s.step)
    assert list(back.components) == comps
    for c in comps:
        a, b = s.components[c], back.components[c]
        assert (b.rate, b.parameters) == (a.rate, a.parameters)
        assert all(type(b.parameters[k]) is type(v) for k, v in a.parameters.items())
    assert back.connections == s.connections


# -- 5. the suggestions for a variable that does not exist ----------------------------

#: names from a wide alphabet, or from a narrow one (many names close to each other)
NAME = st.one_of(st.text("abcdefghijklmnopqrstuvwxyz_0123456789.", min_size=4, max_size=10),
                 st.text("abcd_", min_size=4, max_size=6))


@st.composite
def one_edit(draw, name):
    """``name`` after one deletion, insertion or substitution of a character."""
    i = draw(st.integers(0, len(name) - 1))
    ch = draw(st.sampled_from("abcdefghijklmnopqrstuvwxyz_"))
    return draw(st.sampled_from([name[:i] + name[i + 1:], name[:i] + ch + name[i:],
                                 name[:i] + ch + name[i + 1:]]))


def _closest_in(message: str) -> list[str]:
    m = re.search(r"; closest: (.*?)(?:; its |$)", message)
    return re.findall(r"'([^']*)'", m.group(1)) if m else []


@props(150)
@given(st.lists(NAME, min_size=1, max_size=30, unique=True), st.data())
def test_a_name_one_edit_from_a_variable_is_suggested_and_suggestions_are_real(names, data):
    causality = st.sampled_from(["output", "output", "input", "parameter"])
    md = _md("M", {n: data.draw(causality) for n in names})
    # difflib matches greedily, longest block first: with a repeated character one edit
    # can fall below the cutoff ('0a00' for '0000': ratio 0.5), so the edited name is
    # one without repeats, as variable names mostly are
    plain = [n for n in names if len(set(n)) == len(n)]
    assume(plain)
    real = data.draw(st.sampled_from(plain))
    typo = data.draw(one_edit(real))
    assume(typo not in md.variables)
    msg = md.no_variable(typo, ("output",))
    close = _closest_in(msg)
    assert msg.startswith(f"has no variable {typo!r}") and "\n" not in msg
    assert set(close) <= set(names)  # only real names are suggested
    assert real in close or len(close) >= 3  # the one-edit name, unless three others are
    outputs = sorted((n for n in names if md.variables[n].causality == "output"), key=str.lower)
    listed = msg.split("; its outputs: ")[1] if outputs else None
    if outputs:
        shown = listed.split(", ... (")[0].split(", ")
        assert shown == outputs[:12]
        assert listed.endswith(f"({len(outputs) - 12} more)") == (len(outputs) > 12)
    else:
        assert msg.endswith("; it has no outputs")

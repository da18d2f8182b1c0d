"""The C FMU kit of the tests: small FMI 2.0 co-simulation FMUs of our own, built with gcc,
that behave like other tools' FMUs (or misbehave, as some do).

Other tools' behaviour is tested with FMUs like these, never with copies of their code.
Three pieces, each in one place:

- **The skeleton** ``examples/thirdparty/fmi2_cs.h`` (shared with the third-party example
  FMUs): all 34 functions of the FMI 2.0 co-simulation API over an ``Instance`` with
  ``m->r`` (Reals), ``m->i`` (Integers and Enumerations), ``m->b`` (Booleans), ``m->s``
  (Strings), ``m->x`` (hidden state), ``m->time`` and ``m->terminated``. A model writes
  three functions, ``model_reset``, ``model_outputs`` and ``model_step`` (which returns an
  ``fmi2Status``: ``fmi2Discard`` with ``m->terminated = 1`` ends the run the way FMI 2.0
  says), and optional hooks (``MODEL_SETUP_EXPERIMENT``, ``MODEL_ENTER_INITIALIZATION``,
  ``MODEL_EXIT_INITIALIZATION``, ``MODEL_TERMINATE``); ``LOG(m, status, category,
  format, ...)`` hands printf arguments to the host's logger as they are. The header's
  comment is its documentation.
- **The builder** :func:`build_c_fmu` ``(name, source, model_description, out_dir)``
  (``examples/thirdparty/build.py``): compiles the source with gcc and fmpy's FMI
  headers and zips ``<name>.fmu``. ``source=None`` makes a description-only FMU,
  ``platforms=("win64",)`` one without a binary for this platform. It generates
  ``variables.h`` from the description (GUID, counts, start values, one
  ``V_<name>`` value reference per variable), so a source says nothing twice.
- **The descriptions** :func:`model_description` ``(name, variables, ...)`` writes a
  valid FMI 2.0 modelDescription.xml from :class:`Var` records (value references
  0..n-1 per type, the ModelStructure from each output's ``depends``).

A new FMU, e.g. one that crashes in its step (C sources may also live in a test)::

    from tests.cfmu import Var, build_c_fmu, model_description

    SOURCE = '''
    #include <signal.h>
    #include "variables.h"
    #include "fmi2_cs.h"
    static void model_reset(Instance *m) { (void)m; }
    static void model_outputs(Instance *m) { m->r[V_y] = m->time; }
    static fmi2Status model_step(Instance *m, double t, double h)
    {
        LOG(m, fmi2Warning, "logStatusWarning", "step at t = %g s, h = %g s", t, h);
        if (t >= m->r[V_t_crash]) raise(SIGSEGV);
        return fmi2OK;
    }
    '''
    fmu = build_c_fmu("Crash", SOURCE, model_description("Crash", [
        Var("t_crash", causality="parameter", start=0.5),
        Var("y", causality="output")]), tmp_path)

The FMUs that stand for the tools of docs/interop.md's table are in :data:`FMUS` (their
sources ``tests/cfmu/<file>.c``), built with :func:`build`.
"""
from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from examples.thirdparty.build import build_c_fmu, gcc

HERE = Path(__file__).resolve().parent

__all__ = ["Var", "model_description", "build_c_fmu", "build", "gcc", "FMUS"]


@dataclass(frozen=True)
class Var:
    """One FMI 2.0 ScalarVariable of :func:`model_description`.

    ``type`` is Real, Integer, Enumeration (``declared`` names its type, from the
    ``enumerations`` of :func:`model_description`), Boolean or String. ``variability``
    and ``initial`` default by causality as FMI 2.0 wants them (a parameter is fixed and
    exact, an output calculated); ``start`` goes where FMI 2.0 allows it. ``depends``
    (outputs only): the inputs it depends on at the same instant (None: none).
    """

    name: str
    causality: str = "local"
    type: str = "Real"
    start: object = None
    unit: str | None = None
    variability: str | None = None
    initial: str | None = None
    declared: str | None = None
    depends: tuple[str, ...] | None = None
    min: float | None = None
    max: float | None = None


def _variability(v: Var) -> str:
    if v.variability:
        return v.variability
    if v.causality == "parameter":
        return "fixed"
    return "continuous" if v.type == "Real" else "discrete"


def _initial(v: Var) -> str | None:
    if v.initial:
        return v.initial
    if v.causality == "parameter":
        return "exact"
    if v.causality == "output" and v.start is None:
        return "calculated"
    return None


def _start(v: Var) -> str | None:
    if v.start is None:
        if v.causality in ("input", "parameter"):
            return {"Real": "0", "String": ""}.get(v.type, "false" if v.type == "Boolean"
                                                   else "1" if v.type == "Enumeration"
                                                   else "0")
        return None
    if isinstance(v.start, bool):
        return "true" if v.start else "false"
    return str(v.start) if not isinstance(v.start, float) else repr(v.start)


def model_description(name: str, variables, *, guid: str | None = None,
                      enumerations: dict | None = None, units=(), fmi_version="2.0",
                      can_handle_variable_step=True, can_get_and_set_state=True,
                      default_experiment: str | None = None,
                      interface: str = "CoSimulation") -> str:
    """An FMI 2.0 co-simulation modelDescription.xml for ``variables`` (:class:`Var`).

    Value references count 0, 1, ... within each type (Integer and Enumeration
    together), in the order given: what ``fmi2_cs.h`` indexes by. ``enumerations``:
    ``{type name: [item, ...]}`` (item values 1, 2, ...); ``units``: unit names of SI
    base unit 1 (dimensionless for the master's conversions); ``default_experiment``:
    the attributes of <DefaultExperiment>, e.g. ``'stopTime="1" stepSize="0.01"'``;
    ``interface="ModelExchange"``: a model-exchange FMU instead.
    """
    guid = guid or "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"pneusim-cfmu:{name}")
    counters: dict[str, int] = {}
    index = {v.name: k for k, v in enumerate(variables, 1)}
    rows, outputs, initial_unknowns = [], [], []
    for v in variables:
        group = "Integer" if v.type == "Enumeration" else v.type
        vr = counters.get(group, 0)
        counters[group] = vr + 1
        start = _start(v)
        attrs = "".join(f' {k}={quoteattr(str(val))}' for k, val in (
            ("declaredType", v.declared), ("unit", v.unit), ("start", start),
            ("min", v.min), ("max", v.max)) if val is not None)
        initial = _initial(v)
        rows.append(f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{vr}" '
                    f'causality="{v.causality}" variability="{_variability(v)}"'
                    + (f' initial="{initial}"' if initial else "")
                    + f'><{v.type}{attrs}/></ScalarVariable>')
        if v.causality == "output":
            deps = " ".join(str(index[d]) for d in (v.depends or ()))
            outputs.append(f'      <Unknown index="{index[v.name]}" dependencies="{deps}"/>')
            if initial in ("calculated", "approx"):
                initial_unknowns.append(f'      <Unknown index="{index[v.name]}"/>')
    types = "".join(
        f'    <SimpleType name={quoteattr(t)}><Enumeration>'
        + "".join(f'<Item name={quoteattr(item)} value="{k}"/>' for k, item in enumerate(items, 1))
        + "</Enumeration></SimpleType>\n" for t, items in (enumerations or {}).items())
    unit_defs = "".join(f'    <Unit name={quoteattr(u)}/>\n' for u in units)
    flags = (f'canGetAndSetFMUstate="{str(can_get_and_set_state).lower()}" '
             f'canSerializeFMUstate="{str(can_get_and_set_state).lower()}"')
    if interface == "CoSimulation":
        flags = ('canHandleVariableCommunicationStepSize='
                 f'"{str(can_handle_variable_step).lower()}" ' + flags)
    return "\n".join(filter(None, [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="{fmi_version}" modelName="{name}" guid="{guid}" '
        'generationTool="pneusim tests/cfmu" variableNamingConvention="structured" '
        'numberOfEventIndicators="0">',
        f'  <{interface} modelIdentifier="{name}" {flags}/>',
        f"  <UnitDefinitions>\n{unit_defs}  </UnitDefinitions>" if unit_defs else "",
        f"  <TypeDefinitions>\n{types}  </TypeDefinitions>" if types else "",
        f"  <DefaultExperiment {default_experiment}/>" if default_experiment else "",
        "  <ModelVariables>", *rows, "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>" if outputs else "", *outputs, "    </Outputs>" if outputs else "",
        "    <InitialUnknowns>" if initial_unknowns else "", *initial_unknowns,
        "    </InitialUnknowns>" if initial_unknowns else "",
        "  </ModelStructure>",
        "</fmiModelDescription>", ""]))


# -- the FMUs that behave like other tools' ------------------------------------------

P, IN, OUT = "parameter", "input", "output"

#: modelIdentifier -> (C source under tests/cfmu/, model_description keyword arguments)
FMUS = {
    # a linear block of our own: y = a u + b (feedthrough), x = integral of u, ramp =
    # slope t, the step count as an Integer; the workhorse of system tests
    "Block": ("block.c", dict(variables=[
        Var("a", P, start=1.0), Var("b", P, start=0.0), Var("slope", P, start=1.0),
        Var("u", IN, start=0.0),
        Var("y", OUT, depends=("u",)), Var("x", OUT), Var("ramp", OUT),
        Var("n_steps", OUT, "Integer")])),
    # 20-sim: fmi2SetupExperiment puts every parameter back to its start value, so a
    # value set before it is lost; y = k t, and the other types read back as they were
    "SetupReset": ("setup_reset.c", dict(variables=[
        Var("k", P, start=1.0), Var("n", P, "Integer", start=1),
        Var("on", P, "Boolean", start=False), Var("label", P, "String", start="default"),
        Var("y", OUT)])),
    # an FMU that silently clamps what it is given to the range it declares (on leaving
    # initialization): a binding above the max is not taken
    "Clamp": ("clamp.c", dict(variables=[
        Var("gain", P, start=1.0, max=10.0), Var("count", P, "Integer", start=1, max=5),
        Var("u", IN, start=1.0), Var("y", OUT, depends=("u",))])),
    # a model that ends the run: the step that would pass t_end makes it to t_end,
    # returns fmi2Discard and says fmi2Terminated (or, terminated=false, only discards)
    "Terminator": ("terminator.c", dict(variables=[
        Var("t_end", P, start=0.5), Var("terminated", P, "Boolean", start=True),
        Var("x", OUT)])),
    # String and Enumeration variables of every causality
    "Labeller": ("labeller.c", dict(enumerations={"Mode": ["off", "low", "high"]}, variables=[
        Var("prefix", P, "String", start="n="),
        Var("u_text", IN, "String", start=""), Var("u_int", IN, "Integer", start=0),
        Var("u_mode", IN, "Enumeration", declared="Mode", start=1),
        Var("text", OUT, "String", depends=()), Var("echo", OUT, "String", depends=("u_text",)),
        Var("count", OUT, "Integer"), Var("mode", OUT, "Enumeration", declared="Mode"),
        Var("length", OUT, "Integer", depends=("u_text",)),
        Var("y", OUT, depends=("u_int", "u_mode"))])),
    # a third-party FMU at its worst, from the step at t_fault on (faulty.c): fault 1
    # segfaults, 2 aborts, 3 hangs, 4 exits, 5 returns an error with a printf-formatted
    # reason, 6 floods the logger with one message of flood_bytes, 7 logs at every step
    "Faulty": ("faulty.c", dict(variables=[
        Var("fault", P, "Integer", start=0), Var("t_fault", P, start=0.0),
        Var("step_sleep", P, start=0.0), Var("flood_bytes", P, "Integer", start=16777216),
        Var("u", IN, start=0.0),
        Var("y", OUT), Var("echo", OUT, depends=("u",)), Var("n", OUT, "Integer")])),
    # an output that turns non-finite at t_bad: kind 0 NaN, 1 +inf, 2 -inf
    "NanAt": ("nan_at.c", dict(variables=[
        Var("t_bad", P, start=0.5), Var("kind", P, "Integer", start=0),
        Var("y", OUT), Var("z", OUT)])),
}


def build(name: str, out_dir, **overrides) -> Path:
    """Build the kit's FMU ``name`` (:data:`FMUS`) into ``out_dir/<name>.fmu``;
    ``overrides`` go to :func:`build_c_fmu` (e.g. ``platforms=("win64",)``)."""
    source, description = FMUS[name]
    return build_c_fmu(name, HERE / source, model_description(name, **description),
                       out_dir, **overrides)

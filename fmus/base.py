"""Runtime base of every unit FMU: variable declarations and the PythonFMU slave.

A unit declares its FMI variables once, as a tuple of :class:`Variable` (name, type,
causality, variability, initial, start, unit, description, min/max and, for outputs,
the inputs they depend on at the same instant). The FMU build writes the
modelDescription.xml from these declarations, and :class:`UnitSlave` serves them to the
PythonFMU C++ loader through fast batched ``get_real``/``set_real`` (one ``getattr`` per
value reference: the master calls these every step).

A unit implements three hooks:

- ``build()``: make the model objects from the parameter attributes (called once the
  parameters are known: at exit from initialization, or lazily at the first get);
- ``compute_outputs()``: set the output attributes from the state and current inputs;
- ``advance(t, h)``: advance the state over ``[t, t + h]`` with the inputs held.

Every Real variable lives in one array of doubles, ``_reals``, indexed by value
reference (the attribute of a Real variable is a property over its slot), with two
flags after the last slot (``DIRTY``, ``STALE``): *outputs stale* (after a parameter change, a state restore,
or a step of a unit whose outputs all feed through) and *feedthrough stale* (after an
input was set: only the outputs that declare a dependency on inputs are out of date).
A get recomputes the outputs when a flag says so, so a feedthrough output always
reflects the inputs set last. ``do_step`` computes the outputs at its end (they are
read next) unless every output feeds through (a unit may leave the feedthrough ones to
the first get: ``compute_after_step``); it computes them first only if the unit sets
``OUTPUTS_BEFORE_STEP`` (its ``advance`` reads what ``compute_outputs`` sets).

The array is what makes the FMI calls of a master cheap: the libpython shim of our
builds (``fmus/shim``) serves ``fmi2GetReal`` from it and writes ``fmi2SetReal`` of
inputs into it without entering Python, and passes every other call, and every get the
flags mark stale, to PythonFMU (``_register_fast_path``, docs/performance.md). Without
the shim the same array serves PythonFMU's ``get_real``/``set_real``.

The whole instance (model objects included) is the FMU state: ``copy.deepcopy`` saves
and restores it (``_reals`` in place), ``pickle`` serializes it.
"""
from __future__ import annotations

import _ctypes
import copy
import ctypes
import dataclasses
import os
import pickle
import sys
from array import array
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

_DEFAULT_START = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}
_CAST = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
# Attributes of a slave that are bookkeeping of the PythonFMU loader, not model state.
_NOT_STATE = frozenset({"log_queue"})
# -- The contract of the shim's fast path (fmus/shim/shim.c), defined here only: the
# shim is compiled with a header that fmus.shim writes from these names
# (shim_contract.h), with the names of UnitSlave._sync and UnitSlave._fast_step. The unit
# passes FAST_INTERFACE when it registers and the shim refuses another number (no fast
# path, a warning through the FMU logger): bump it when any of these changes meaning.
FAST_INTERFACE = 1
FLAG_SLOTS = 2   # _reals holds a slot per value reference, then these flags:
DIRTY = -2   # all outputs need recomputing (parameters, state or model objects changed)
STALE = -1   # an input was set since: the outputs that feed through need recomputing
# Per value reference, one byte of these bits:
FAST_REAL = 1         # a Real variable: fmi2GetReal may read its slot
FAST_INPUT = 2        # a Real input: fmi2SetReal may write its slot
FAST_FEEDTHROUGH = 4  # an output with same-instant dependencies on inputs
# Attribute names a variable may not take: Fmi2Slave's and UnitSlave's own.
_RESERVED = frozenset({"time", "params", "model", "unit", "vars", "instance_name", "resources",
                       "visible", "log_queue", "guid", "author", "license", "version",
                       "copyright", "modelName", "description", "default_experiment"})


class UnitError(ValueError):
    """A user error in a unit's parameters or files (one-line message)."""


@dataclass(frozen=True)
class Variable:
    """Declaration of one FMI 2.0 scalar variable of a unit.

    Attributes
    ----------
    name : str
        FMI name (docs/interfaces.md); may be structured, e.g. ``y[1]``.
    type : str
        ``Real``, ``Integer``, ``Boolean`` or ``String``.
    causality, variability : str
        FMI 2.0 causality and variability.
    initial : str or None
        FMI 2.0 initial (None for parameters and inputs, where it is implied).
    start : Any
        Start value (None where ``initial="calculated"``).
    unit : str or None
        SI unit of a Real (a name of ``fmus.build.UNIT_DEFINITIONS``), None if unitless.
    description : str
        One line.
    min, max : float or None
        Physical range, where there is one.
    depends : tuple of str
        For outputs: the inputs it depends on at the same instant (direct feedthrough).
    attr : str
        Python attribute holding the value (derived from ``name`` if empty).
    """

    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    start: Any
    unit: str | None
    description: str
    min: float | None = None
    max: float | None = None
    depends: tuple[str, ...] = ()
    attr: str = ""

    def __post_init__(self):
        if not self.attr:
            attr = self.name.replace("[", "_").replace("]", "").replace(".", "_")
            object.__setattr__(self, "attr", attr)


def parameter(name, start, unit, description, *, type="Real", min=None, max=None,
              variability="fixed"):
    """Declare a parameter (``initial`` exact, set before initialization ends)."""
    return Variable(name, type, "parameter", variability, None, start, unit,
                    description, min, max)


def calculated_parameter(name, unit, description, *, type="Real", min=None, max=None):
    """Declare a calculated parameter (computed from the parameters at initialization)."""
    return Variable(name, type, "calculatedParameter", "fixed", "calculated", None, unit,
                    description, min, max)


def input_(name, unit, description, *, start=None, type="Real", min=None, max=None):
    """Declare an input; its start is the value used while nobody sets it."""
    variability = "continuous" if type == "Real" else "discrete"
    start = _DEFAULT_START[type] if start is None else start
    return Variable(name, type, "input", variability, None, start, unit, description,
                    min, max)


def output(name, unit, description, *, depends=(), start=None, type="Real", min=None,
           max=None):
    """Declare an output.

    ``start`` given: ``initial="exact"`` (the value at the start time is that start,
    whatever the parameters). ``start`` None: ``initial="calculated"`` (it depends on the
    parameters, or feeds through inputs). ``depends`` names the inputs with direct
    feedthrough.
    """
    variability = "continuous" if type == "Real" else "discrete"
    initial = "calculated" if start is None else "exact"
    return Variable(name, type, "output", variability, initial, start, unit, description,
                    min, max, tuple(depends))


def parameters_of(params_cls, meta, exclude=()):
    """Declare a model dataclass's fields as parameters, defaults from the dataclass.

    The dataclass is the one place of the defaults (docs/architecture.md); ``meta`` adds
    what FMI needs. A field without metadata is a bug of the unit, caught at import.

    Parameters
    ----------
    params_cls : dataclass type
        E.g. ``models.tyre.TyreParams``.
    meta : dict
        ``field -> (unit, description)`` or ``(unit, description, {"min": .., ...})``;
        the options dict may give ``type`` (``Integer``/``String``/``Boolean``).
    exclude : iterable of str
        Fields this unit does not use (not exposed).
    """
    exclude = set(exclude)
    fields = [f for f in dataclasses.fields(params_cls) if f.name not in exclude]
    missing = {f.name for f in fields} ^ (set(meta) - exclude)
    if missing:
        raise TypeError(f"{params_cls.__name__}: fields and FMU metadata differ in "
                        f"{sorted(missing)}")
    out = []
    for f in fields:
        unit, description, *rest = meta[f.name]
        opts = dict(rest[0]) if rest else {}
        type_ = opts.pop("type", "Real")
        start = _CAST[type_](f.default)
        out.append(parameter(f.name, start, unit, description, type=type_, **opts))
    return tuple(out)


def params_from(slave, params_cls, exclude=()):
    """Make ``params_cls`` from the slave's parameter attributes of the same names.

    A ``ValueError`` of the dataclass validation becomes a :class:`UnitError` naming the
    instance, so the user gets one line.
    """
    names = [f.name for f in dataclasses.fields(params_cls) if f.name not in exclude]
    try:
        return params_cls(**{n: getattr(slave, n) for n in names})
    except (TypeError, ValueError) as e:
        raise UnitError(f"{slave.instance_name}: {e}") from None


class UnitSlave(Fmi2Slave):
    """PythonFMU slave serving declared variables; subclass per unit.

    Class attributes
    ----------------
    VARIABLES : tuple of Variable
        The unit's interface, in value-reference order.
    DESCRIPTION : str
        The FMU's description.
    DEFAULT_EXPERIMENT : tuple
        ``(start, stop, step)`` in s.
    MAX_STEP : tuple, callable or None
        ``(seconds, why)``: the largest communication step at which the unit's model
        holds (a sampled law's stability, a tested accuracy), or a function returning
        it (computed at build time only); None if it has none.
    CHECKS : dict
        ``variable -> (min, max, why)``: the range where the model holds, or outside
        which a state is physically suspect (None: no bound on that side). Written,
        with ``MAX_STEP``, as the ``pneusim`` vendor annotations (docs/interfaces.md).
    SUMMARY : tuple of str
        Variables whose values at the end of a run are results of the run.
    LABELS : dict
        ``variable -> {value: text}``: words for special values of a SUMMARY variable
        (``{-1.0: "never"}`` for a time that has not come).
    ALLOWED : dict
        ``variable -> (values, ignore_case)``: the only values a String parameter
        takes, so that a master refuses another before any FMU starts.
    """

    VARIABLES: ClassVar[tuple[Variable, ...]] = ()
    DESCRIPTION: ClassVar[str] = ""
    DEFAULT_EXPERIMENT: ClassVar[tuple[float, float, float]] = (0.0, 10.0, 1e-3)
    MAX_STEP: ClassVar[Any] = None
    CHECKS: ClassVar[dict[str, tuple]] = {}
    SUMMARY: ClassVar[tuple[str, ...]] = ()
    LABELS: ClassVar[dict[str, dict[float, str]]] = {}
    ALLOWED: ClassVar[dict[str, tuple[tuple[str, ...], bool]]] = {}
    #: ``advance()`` uses what ``compute_outputs()`` sets, so pending outputs are
    #: computed before a step. Off by default: the master sets inputs after reading
    #: outputs every step, and recomputing outputs nobody reads cost ~10 µs a step.
    OUTPUTS_BEFORE_STEP: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        bad = [v.name for v in cls.VARIABLES
               if v.attr in _RESERVED or v.attr.startswith("_") or hasattr(Fmi2Slave, v.attr)]
        if bad:
            raise TypeError(f"{cls.__name__}: variable names {bad} clash with the slave's")
        flags, outputs = [], []
        for vr, v in enumerate(cls.VARIABLES):
            f = 0
            if v.type == "Real":
                setattr(cls, v.attr, _real_slot(vr))
                f = FAST_REAL | (FAST_INPUT if v.causality == "input" else 0)
            if v.causality == "output":
                outputs.append(v)
                if v.depends:
                    f |= FAST_FEEDTHROUGH
            flags.append(f)
        cls._FAST_FLAGS = bytes(flags)
        #: outputs computed at the end of a step: unless every one feeds through (then the
        #: master sets the inputs before it reads any, and they are computed at that get)
        cls._EAGER = any(not v.depends for v in outputs)

    def __init__(self, **kwargs):
        self._reals = array("d", bytes(8 * (len(self.VARIABLES) + FLAG_SLOTS)))
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        for v in self.VARIABLES:
            setattr(self, v.attr, _DEFAULT_START[v.type] if v.start is None else v.start)
        self.time = 0.0
        self._built = False    # model objects made from the current parameters
        self._reals[DIRTY] = 1.0
        self._register_fast_path()

    def _register_fast_path(self):
        """Give the shim of this FMU (if it has one) the address of ``_reals`` and self.

        The shim (``binaries/linux64/<modelIdentifier>.so``, already loaded by the host:
        opened here with ``RTLD_NOLOAD``) keeps it for the instance being created on this
        thread, and calls :meth:`_sync` itself before serving a stale get, if it speaks
        :data:`FAST_INTERFACE` (else it warns through the FMU logger). A build
        without the shim, a host that loaded the binary from elsewhere, or a platform
        without it: nothing happens, every call goes through PythonFMU.
        """
        if not self.resources or not sys.platform.startswith("linux"):
            return
        so = os.path.join(os.path.dirname(os.path.abspath(self.resources)), "binaries",
                          "linux64", f"{type(self).__name__}.so")
        try:
            # PyDLL: the call keeps the GIL (the shim interns a Python string in it)
            lib = ctypes.PyDLL(so, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            return
        try:
            register = lib.pneusim_fast_register
            register.restype = None
            register.argtypes = (ctypes.c_long, ctypes.c_void_p, ctypes.c_size_t,
                                 ctypes.c_char_p, ctypes.py_object)
            # _FAST_FLAGS is a class attribute: it lives as long as the instances; the
            # shim borrows self, which PythonFMU holds until fmi2FreeInstance
            register(FAST_INTERFACE, self._reals.buffer_info()[0], len(self.VARIABLES),
                     self._FAST_FLAGS, self)
        except AttributeError:
            pass                # a binary without the fast path
        finally:
            _ctypes.dlclose(lib._handle)   # the host's reference keeps it loaded

    # -- hooks ------------------------------------------------------------------------
    def build(self):
        """Make the model objects from the parameter attributes."""

    def compute_outputs(self):
        """Set the output attributes from the state and the current inputs."""

    def compute_feedthrough(self):
        """Set the outputs that feed through inputs (called when only inputs changed
        since :meth:`compute_outputs`); by default all of them."""
        self.compute_outputs()

    def compute_after_step(self):
        """Set the outputs at the end of a step; return True if the feedthrough ones
        were left out (they are then computed by :meth:`compute_feedthrough` at the
        first get). By default all of them are computed."""
        self.compute_outputs()
        return False

    def advance(self, t, h):
        """Advance the state from ``t`` to ``t + h`` s with the inputs held."""

    # -- lookup tables, once per class ----------------------------------------------
    @classmethod
    def _tables(cls):
        tables = cls.__dict__.get("_TABLES")
        if tables is None:
            get = {t: {} for t in _CAST}
            put = {t: {} for t in _CAST}
            params = set()
            for vr, v in enumerate(cls.VARIABLES):
                get[v.type][vr] = v.attr
                if v.causality in ("parameter", "input"):
                    put[v.type][vr] = v.attr
                if v.causality == "parameter":
                    params.add(vr)
            tables = cls._TABLES = (get, put, frozenset(params))
        return tables

    def _sync(self):
        r = self._reals
        if not self._built:
            self.build()
            self._built = True
            r[DIRTY] = 1.0
        if r[DIRTY] != 0.0:
            self.compute_outputs()
            r[DIRTY] = r[STALE] = 0.0
        elif r[STALE] != 0.0:
            self.compute_feedthrough()
            r[STALE] = 0.0

    def _get(self, type_, vrs):
        if not vrs:       # nothing asked: the shim's way to have PythonFMU flush the log
            return []
        self._sync()
        attrs, cast = self._tables()[0][type_], _CAST[type_]
        try:
            return [cast(getattr(self, attrs[vr])) for vr in vrs]
        except KeyError as e:
            raise TypeError(f"{self.instance_name}: no {type_} variable with "
                            f"valueReference {e.args[0]}") from None

    def _set(self, type_, vrs, values):
        _, put, params = self._tables()
        attrs, cast = put[type_], _CAST[type_]
        for vr, value in zip(vrs, values):
            try:
                setattr(self, attrs[vr], cast(value))
            except KeyError:
                raise TypeError(f"{self.instance_name}: valueReference {vr} is no "
                                f"settable {type_} variable") from None
            if vr in params:
                self._built = False
                self._reals[DIRTY] = 1.0
            else:
                self._reals[STALE] = 1.0

    def get_real(self, vrs):
        return self._get("Real", vrs)

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        return self._get("String", vrs)

    def set_real(self, vrs, values):
        self._set("Real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # -- FMI life cycle ---------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)

    def exit_initialization_mode(self):
        try:
            self._sync()
        except UnitError as e:
            self.log(str(e), Fmi2Status.error)
            raise
        except ValueError as e:
            self.log(f"{self.instance_name}: {e}", Fmi2Status.error)
            raise

    def do_step(self, current_time, step_size):
        r = self._reals
        try:
            if not self._built:
                self.build()
                self._built = True
                r[DIRTY] = 1.0
            if self.OUTPUTS_BEFORE_STEP and (r[DIRTY] != 0.0 or r[STALE] != 0.0):
                self.compute_outputs()
            r[DIRTY] = 1.0       # from here the state moves: stale until recomputed
            self.advance(current_time, step_size)
            self.time = current_time + step_size
            if self._EAGER:
                # the outputs read next; the feedthrough ones are left to the first get,
                # after the master has set the inputs (computing them here too is work
                # done twice, at every step)
                r[STALE] = 1.0 if self.compute_after_step() else 0.0
                r[DIRTY] = 0.0
        except ValueError as e:   # the models' one-line errors (bad input, parameter)
            self.log(f"{self.instance_name}: {e}", Fmi2Status.error)
            raise
        return True

    def _fast_step(self, current_time, step_size):
        """:meth:`do_step` for the shim's fast path, which takes no model error.

        Returns None when the step succeeded with nothing logged; else the FMI status to
        return (ok with messages; discard for a step ``do_step`` refused; error for the
        models' one-line errors, a bad input or a state outside the model, after which
        this instance stops but no other is harmed (FMI 2.0 §2.1.3); fatal for any other
        exception, a bug), the messages left in the log queue for PythonFMU to deliver.
        PythonFMU itself, without the shim, reports every exception as fatal.
        KeyboardInterrupt and SystemExit (no ``Exception``) pass: they are the host's (a
        Ctrl-C its handler raised here), and the shim hands them back to it.
        """
        try:
            done = self.do_step(current_time, step_size)
        except ValueError:           # do_step has logged it
            return int(Fmi2Status.error)
        except Exception as e:       # noqa: BLE001 (an FMU must not raise into C)
            self.log(f"{type(e).__name__}: {e}", Fmi2Status.fatal)
            return int(Fmi2Status.fatal)
        if not done:                 # as PythonFMU: a step refused is fmi2Discard
            return int(Fmi2Status.discard)
        return int(Fmi2Status.ok) if self.log_queue else None

    # -- whole-instance FMU state -----------------------------------------------------
    def _get_fmu_state(self):
        return copy.deepcopy({k: v for k, v in self.__dict__.items()
                              if k not in _NOT_STATE})

    def _set_fmu_state(self, state):
        # Copy again: the master may restore the same saved state more than once. The
        # values go into the array the shim points at, not into a new one.
        state = copy.deepcopy(state)
        values = state.pop("_reals")
        if len(values) != len(self._reals):  # the shim holds the array: never resize it
            raise ValueError(f"{self.instance_name}: an FMU state of "
                             f"{len(values) - FLAG_SLOTS} values, this unit has "
                             f"{len(self._reals) - FLAG_SLOTS}")
        self._reals[:] = values
        self.__dict__.update(state)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return pickle.dumps(state, protocol=4)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return pickle.loads(data)


def _real_slot(vr):
    """The attribute of the Real variable ``vr``: a property over ``_reals[vr]``."""
    def get(self):
        return self._reals[vr]

    def put(self, value):
        self._reals[vr] = value
    return property(get, put)


class LinearSlave(UnitSlave):
    """A unit wrapping a ``models.linear.LinearUnit``: exact ZOH steps, ``y = Cx + Du``.

    Subclasses set ``INPUTS`` and ``OUTPUTS`` (attribute names in the order of the
    unit's ``u`` and ``y``) and ``make_unit()``. A step computes the outputs that do
    not feed through; the others (those with ``depends``) are computed at the first
    get, after the master has set the inputs, and again after every input set.
    """

    INPUTS: ClassVar[tuple[str, ...]] = ()
    OUTPUTS: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        vr = {v.attr: i for i, v in enumerate(cls.VARIABLES)}
        deps = {v.attr: v.depends for v in cls.VARIABLES}
        cls._IN_VR = tuple(vr[n] for n in cls.INPUTS)
        cls._OUT_VR = tuple(vr[n] for n in cls.OUTPUTS)
        ft = tuple(i for i, n in enumerate(cls.OUTPUTS) if deps[n])
        state = tuple(i for i, n in enumerate(cls.OUTPUTS) if not deps[n])
        cls._FT_ROWS, cls._FT_VR = ft, tuple(cls._OUT_VR[i] for i in ft)
        cls._STATE_ROWS, cls._STATE_VR = state, tuple(cls._OUT_VR[i] for i in state)

    def make_unit(self):
        """Return the ``LinearUnit`` for the current parameters."""
        raise NotImplementedError

    def build(self):
        self.unit = self.make_unit()

    def _u(self):
        # plain floats: the unit's float path costs half its numpy one (models/linear.py)
        b = self._reals
        return [b[i] for i in self._IN_VR]

    def compute_outputs(self):
        b = self._reals
        for i, y in zip(self._OUT_VR, self.unit.output_values(self._u())):
            b[i] = y

    def compute_feedthrough(self):
        self._compute_rows(self._FT_ROWS, self._FT_VR)

    def compute_after_step(self):
        self._compute_rows(self._STATE_ROWS, self._STATE_VR)
        return bool(self._FT_ROWS)

    def _compute_rows(self, rows, vrs):
        b = self._reals
        for i, y in zip(vrs, self.unit.output_values(self._u(), rows)):
            b[i] = y

    def advance(self, t, h):
        self.unit.step_values(self._u(), h)


def feedthrough(D, inputs, outputs):
    """``{output: inputs with a nonzero D entry}``: the same-instant dependencies."""
    D = np.asarray(D)
    return {o: tuple(inputs[j] for j in range(len(inputs)) if D[i, j] != 0.0)
            for i, o in enumerate(outputs)}

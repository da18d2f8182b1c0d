"""The slave layer: one FMU instance behind a small interface (libcosim's ``slave``).

The algorithm talks to every FMU through :class:`Slave` only, so another host (an FMU in
a child process, a remote one) can replace :class:`FmpySlave` later. Values move in
*batches*: a batch is a fixed list of value references of one type with a preallocated
NumPy value array; the algorithm creates its batches once and then only calls
:meth:`Slave.get` / :meth:`Slave.set` on them. Method names mirror FMI 2.0
(``fmi2DoStep`` -> :meth:`Slave.do_step`), so the standard documents the code.
"""
from __future__ import annotations

import ast
import copy
import ctypes
import math
import re
import shutil
import threading
from abc import abstractmethod
from typing import Callable, Mapping, NamedTuple, Protocol, runtime_checkable

import numpy as np

from . import interrupts, native
from .errors import FmuLoadError, ModelTerminated, SimulationError
from .messages import MessageLog

#: FMI 2.0 status codes (fmi2Functions.h)
OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")

#: PythonFMU's prefix of a logged Python exception, a line of its own
_PY_FATAL = re.compile(r"^Fatal py exception encountered: \[[^\]]*\].*$")
#: ``ExceptionClass('message')``: the repr PythonFMU logs instead of the message
_EXC_REPR = re.compile(r"^[A-Za-z_][\w.]*\((?P<q>['\"])(?P<msg>.*)(?P=q)\)$", re.DOTALL)


def _reason(message: str, name: str = "") -> str:
    """The human part of an FMU's log message, on one line.

    PythonFMU logs a Python exception as ``Fatal py exception encountered: [getReal]
    PyObject_CallMethod`` followed by the exception's repr, ``UnitError('car: Ms must
    be > 0')``; the user needs only ``Ms must be > 0`` (the instance ``name`` prefix is
    dropped: our error names the component already). Other FMUs' messages pass through
    (their last non-empty line).
    """
    lines = [ln.strip() for ln in message.splitlines() if ln.strip() and not _PY_FATAL.match(ln.strip())]
    text = lines[-1] if lines else message.strip()
    m = _EXC_REPR.match(text)
    if m:
        try:  # undo repr's escapes (\' \n); keep the raw text if it is not a literal
            text = ast.literal_eval(m["q"] + m["msg"] + m["q"])
        except (ValueError, SyntaxError):
            text = m["msg"]
    text = " ".join(str(text).split())
    if name and text.startswith(f"{name}: "):
        text = text[len(name) + 2:]
    return text


#: NumPy dtype holding each FMI type's values in a batch (fmi2Boolean is a C int)
DTYPES = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32,
          "Boolean": np.int32}
_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Enumeration": ctypes.c_int,
           "Boolean": ctypes.c_int}


class Batch:
    """A fixed list of value references of one FMI type and a preallocated value array.

    ``values`` may be a view into a larger array owned by the caller (``out=``), so a
    get writes straight into the master's buffer without a copy. ``c_args`` are the
    three last arguments of ``fmi2Get<type>``/``fmi2Set<type>(c, vr, nvr, value)`` as
    ctypes objects pointing at ``vrs`` and ``values``, made once.
    """

    __slots__ = ("type", "vrs", "values", "c_args")

    def __init__(self, type_: str, vrs, out: np.ndarray | None = None):
        self.type = type_
        self.vrs = np.ascontiguousarray(vrs, dtype=np.uint32)
        if type_ == "String":  # str objects, through fmi2GetString/fmi2SetString only
            self.values = np.full(len(self.vrs), "", dtype=object)
            self.c_args = None
            return
        dtype = DTYPES[type_]
        if out is None:
            out = np.zeros(len(self.vrs), dtype=dtype)
        if out.dtype != dtype or not out.flags.c_contiguous or len(out) != len(self.vrs):
            raise ValueError("batch buffer must be a contiguous array of the batch's dtype")
        self.values = out
        self.c_args = (self.vrs.ctypes.data_as(ctypes.POINTER(ctypes.c_uint)),
                       ctypes.c_size_t(len(self.vrs)),
                       out.ctypes.data_as(ctypes.POINTER(_CTYPES[type_])))

    def __len__(self) -> int:
        return len(self.vrs)


class RawCalls(NamedTuple):
    """A slave's C entry points, for the executors' fast path (:meth:`Slave.raw_calls`).

    The executors call them directly, without a Python method around each call:
    ``do_step(instance, c_double(t), c_double(h), 1)`` and ``get[type](instance,
    *batch.c_args)`` / ``set[type](...)``, each returning the FMI status as an int.
    The C executor (:mod:`cosim.fastloop`) calls them from C when they are ctypes
    function objects; any other callable of the same signature is called from Python.
    """

    #: the ``fmi2Component``, as a ``ctypes.c_void_p``
    instance: ctypes.c_void_p
    #: ``fmi2DoStep(c, currentCommunicationPoint, communicationStepSize,
    #: noSetFMUStatePriorToCurrentPoint)``
    do_step: Callable
    #: FMI type -> ``fmi2Get<type>(c, vr, nvr, value)`` (Enumeration: fmi2GetInteger)
    get: Mapping[str, Callable]
    #: FMI type -> ``fmi2Set<type>(c, vr, nvr, value)``
    set: Mapping[str, Callable]
    #: the slave's time (:attr:`Slave.time`): whoever makes a step through ``do_step``
    #: writes the communication point it reached here after the call succeeded
    time: ctypes.c_double
    #: ``check(status, what)``: for a status above fmi2Warning of the call named
    #: ``what`` (``"fmi2GetReal"``), raise the error :meth:`Slave.get` would raise
    check: Callable[[int, str], None]
    #: ``check_step(status, t, h)``: the same for ``do_step`` from ``t`` by ``h``
    check_step: Callable[[int, float, float], None]


@runtime_checkable
class Slave(Protocol):
    """One FMI 2.0 co-simulation instance: what the master uses of a slave, and all.

    The algorithm and its executors use a slave only through these members, so an
    FMU in another process or on another machine takes the place of
    :class:`FmpySlave` by implementing them. The methods mirror FMI 2.0 (named in
    each docstring) and follow its state machine: ``instantiate``, then
    ``setup_experiment``, values set, ``enter_initialization_mode``, values exchanged,
    ``exit_initialization_mode``, then ``do_step`` with gets and sets between steps,
    ``terminate``; ``reset`` brings a slave from any state but fatal back to just
    instantiated (a new run with the same instance); ``free`` ends it.

    Errors: every FMI call that returns fmi2Error, fmi2Discard or fmi2Fatal raises
    :class:`~cosim.errors.SimulationError` with one line naming the component, the
    FMI call, the slave's time and the FMU's own reason (its last logged message).
    After fmi2Fatal no FMI function of the instance is called again (FMI 2.0 §2.1.3):
    later calls raise, and ``free`` releases only what this side holds. fmi2Warning is
    not an error. A step that returns fmi2Discard while the FMU says
    ``fmi2Terminated`` raises :class:`~cosim.errors.ModelTerminated` (a
    SimulationError): the model has ended the run. Calls out of the state machine's
    order are the caller's bug; what they do is up to the FMU.
    """

    #: the component (instance) name, used in every error message
    name: str

    @property
    @abstractmethod
    def time(self) -> float | None:
        """The slave's current communication point, s: the start time after
        ``setup_experiment``, then ``t + h`` after each successful ``do_step(t, h)``
        (or what an executor wrote into :attr:`RawCalls.time`); None before the
        first ``setup_experiment`` and after ``reset``. Read only: the slave keeps it."""

    @abstractmethod
    def instantiate(self) -> None:
        """``fmi2Instantiate`` (co-simulation, logging on). Raises SimulationError."""

    @abstractmethod
    def setup_experiment(self, start: float, stop: float | None = None,
                         tolerance: float | None = None) -> None:
        """``fmi2SetupExperiment(tolerance, start, stop)``; the slave's time becomes
        ``start``. Some exporters reset parameters here: set values after it."""

    @abstractmethod
    def enter_initialization_mode(self) -> None:
        """``fmi2EnterInitializationMode``."""

    @abstractmethod
    def exit_initialization_mode(self) -> None:
        """``fmi2ExitInitializationMode``."""

    @abstractmethod
    def batch(self, type_: str, vrs, out: np.ndarray | None = None) -> Batch:
        """A :class:`Batch` of value references ``vrs`` of FMI type ``type_`` (Real,
        Integer, Enumeration, Boolean, String: str objects), its values in ``out`` if
        given; made once, then passed to :meth:`get`/:meth:`set` at every exchange.
        Raises ValueError for an ``out`` that does not fit."""

    @abstractmethod
    def get(self, batch: Batch) -> None:
        """``fmi2Get<type>``: read the batch's variables into ``batch.values``."""

    @abstractmethod
    def set(self, batch: Batch) -> None:
        """``fmi2Set<type>``: write ``batch.values`` to the batch's variables."""

    @abstractmethod
    def set_string(self, vrs, values) -> None:
        """``fmi2SetString`` of value references ``vrs`` to the str ``values``."""

    @abstractmethod
    def get_string(self, vrs) -> list[str]:
        """``fmi2GetString`` of value references ``vrs``: their values as str (UTF-8)."""

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """``fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint=fmi2True)``: advance
        from communication point ``t`` by ``h`` (s). The error names ``h`` and ``t``;
        :class:`~cosim.errors.ModelTerminated` if the model ended the run there
        (``check_step`` of :class:`RawCalls` raises the same)."""

    @abstractmethod
    def reset(self) -> None:
        """``fmi2Reset``: back to the state right after ``instantiate``, every variable
        at its start value, the time None; the instance, its batches and raw calls stay
        valid. A run after it equals a run of a new instance. Raises SimulationError,
        also for an instance that returned fmi2Fatal (it cannot be reset)."""

    @abstractmethod
    def terminate(self) -> None:
        """``fmi2Terminate``; nothing is called (and nothing raised) after fmi2Fatal."""

    @abstractmethod
    def free(self) -> None:
        """``fmi2FreeInstance`` and every resource the slave holds (library, extracted
        files); never raises for a fatal instance; safe to call twice."""

    @abstractmethod
    def raw_calls(self) -> RawCalls | None:
        """The C entry points for the fast path, or None: then the executors call
        :meth:`get`, :meth:`set` and :meth:`do_step` (a slave in another process
        has none). Asked once, when the plan is made after ``instantiate``; what it
        returns must stay valid until ``free``, across ``reset``."""


_double = ctypes.c_double
#: The FMI 2.0 CS calls made every step, with their result type; their arguments are
#: passed as ctypes objects (see :func:`raw_functions`).
HOT_CALLS = ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal",
             "fmi2SetInteger", "fmi2SetBoolean", "fmi2DoStep")


def raw_functions(dll) -> dict:
    """The entry points of :data:`HOT_CALLS` of a loaded FMU library, without ``argtypes``.

    fmpy declares ``argtypes`` on its function objects, and ctypes then converts every
    argument on every call: 0.5 µs of a 0.9 µs ``fmi2GetReal`` here. These are new
    function objects (``dll[name]``: fmpy's own keep their declarations) returning a C
    int, to be called with arguments that are ctypes objects already (the instance as
    ``c_void_p``, counts as ``c_size_t``, times as ``c_double``); a Python int is passed
    as a C int, which is right only for the ``fmi2Boolean`` flag of ``fmi2DoStep``.
    """
    out = {}
    for name in HOT_CALLS:
        fn = dll[name]
        fn.restype = ctypes.c_int
        out[name] = fn
    return out


#: (extraction directory, model identifier) -> [fmpy FMU2Slave, raw functions, users]
_LIBRARIES: dict[tuple[str, str], list] = {}
_LIBRARIES_LOCK = threading.Lock()


def _loaded(md, directory: str, name: str):
    """``(FMU2Slave, raw functions, key)`` for a new instance ``name`` of the FMU
    extracted in ``directory``. The instances of one extracted FMU share the loaded
    library and fmpy's wrappers of its functions (an FMU2Slave of its own costs a
    ``dlopen`` and ~40 ``inspect.signature`` calls, 5 to 90 ms: 10,000 instances were
    minutes); each has its own copy of the FMU2Slave for its instance name, component
    and callbacks. The library is unloaded when the last of them is freed
    (:func:`_unload`)."""
    from fmpy.fmi2 import FMU2Slave

    key = (str(directory), md.model_identifier)
    with _LIBRARIES_LOCK:
        entry = _LIBRARIES.get(key)
        if entry is None:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(directory),
                            modelIdentifier=md.model_identifier, instanceName=name)
            entry = _LIBRARIES[key] = [fmu, raw_functions(fmu.dll), 0]
        entry[2] += 1
    fmu = copy.copy(entry[0])
    fmu.instanceName, fmu.component, fmu.callbacks = name, None, None
    return fmu, entry[1], key


def _unload(key) -> None:
    """One instance fewer of the library ``key``; unloaded when none is left."""
    with _LIBRARIES_LOCK:
        entry = _LIBRARIES[key]
        entry[2] -= 1
        if entry[2] > 0:
            return
        del _LIBRARIES[key]
    entry[0].freeLibrary()


class FmpySlave(Slave):
    """An FMI 2.0 co-simulation FMU in this process, over :class:`fmpy.fmi2.FMU2Slave`.

    fmpy's ``getReal``/``setReal`` build ctypes arrays and lists on every call; here
    each batch keeps its ctypes pointers, and the raw ``fmi2GetReal``/``fmi2SetReal``/
    ``fmi2DoStep`` entry points are called directly with their status checked here,
    so that a failure names the component and the time. The same entry points are
    offered to the executors (:meth:`raw_calls`).

    Parameters
    ----------
    name : str
        The component (instance) name, used in every error message.
    md : cosim.modeldesc.ModelDescription
        The FMU's model description.
    unzip_dir : str or None
        Where the FMU is extracted; extracted here (and removed by :meth:`free`) if None.
    log : cosim.messages.MessageLog, optional
        Where the FMU's messages go (formatted in C by :mod:`cosim.native`, cut at
        4 KiB, repeats counted); a log of its own if None. The newest warning or worse
        is the reason an error of this slave gives.
    """

    def __init__(self, name: str, md, unzip_dir: str | None = None, log=None):
        import fmpy

        self.name = name
        self.md = md
        #: the slave's time (see :attr:`Slave.time`), NaN for None; the executors
        #: write it through :meth:`raw_calls` (from C, too)
        self._time = ctypes.c_double(math.nan)
        self._own_dir = unzip_dir is None
        try:
            self._dir = fmpy.extract(str(md.path)) if unzip_dir is None else unzip_dir
            self._fmu, fn, self._library = _loaded(md, self._dir, name)
        except Exception as exc:  # fmpy raises bare Exception for a missing binary
            self._cleanup_dir()
            raise FmuLoadError(f"component {name!r} ({md.path.name}): cannot load: {exc}") from None
        self._get = {"Real": fn["fmi2GetReal"], "Integer": fn["fmi2GetInteger"],
                     "Enumeration": fn["fmi2GetInteger"], "Boolean": fn["fmi2GetBoolean"]}
        self._set = {"Real": fn["fmi2SetReal"], "Integer": fn["fmi2SetInteger"],
                     "Enumeration": fn["fmi2SetInteger"], "Boolean": fn["fmi2SetBoolean"]}
        self._do_step = fn["fmi2DoStep"]
        self._c = None  # the instance as a ctypes.c_void_p, for the raw entry points
        self._raw = None
        self._instantiated = False
        self._freed = False
        self._fatal = False
        #: the FMU's messages (the last of them is the reason our errors give)
        self.log = MessageLog() if log is None else log
        self._release_logger = None
        self._callbacks = self._make_callbacks()

    def _make_callbacks(self):
        """Callbacks whose logger formats the FMU's messages (in C, where it can) into
        :attr:`log`."""
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def log(status, category, text, length=None):
            self.log.add(self.name, status, category, text, length)

        cb = fmi2CallbackFunctions()
        native_logger = native.logger(log, native.passes_text_as_format(self._dir))
        if native_logger is not None:
            cb.logger, cb.componentEnvironment, self._release_logger = native_logger
        else:  # fmpy's ctypes logger: the printf format only, without its arguments
            def logger(_env, _instance, status, category, message):
                log(status, (category or b"").decode("utf-8", "replace"),
                    (message or b"").decode("utf-8", "replace"))
            cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        return cb

    def _reason(self) -> str:
        """``: REASON`` from the FMU's newest warning or error, or ``""``."""
        last = self.log.last(self.name, WARNING)
        return f": {_reason(last, self.name)}" if last else ""

    @property
    def time(self) -> float | None:
        t = self._time.value
        return None if math.isnan(t) else t

    # -- status ----------------------------------------------------------------------
    def _check(self, status: int, what: str, t: float | None = None) -> None:
        """Raise for a status above fmi2Warning of the call ``what`` (at the slave's
        time, or at ``t``)."""
        if status > WARNING:
            # FMI 2.0 §2.1.3: after fmi2Fatal no function of the instance may be called
            self._fatal = self._fatal or status == FATAL
            t = self.time if t is None else t
            at = "" if t is None else f" at t = {t:.9g} s"
            raise SimulationError(f"component {self.name!r}: {what} returned "
                                  f"{_STATUS[status] if status < 6 else status}{at}"
                                  f"{self._reason()}")

    def _check_step(self, status: int, t: float, h: float) -> None:
        if status == DISCARD and self._terminated():
            raise ModelTerminated(self.name, t, self._last_successful_time())
        self._check(status, f"fmi2DoStep(h = {h:.9g} s)", t)

    def _terminated(self) -> bool:
        """``fmi2GetBooleanStatus(fmi2Terminated)``: the FMU says it has ended the run
        (False where it cannot say)."""
        from fmpy.fmi2 import fmi2Terminated

        try:
            return bool(self._fmu.getBooleanStatus(fmi2Terminated))
        except Exception:  # noqa: BLE001 - fmi2Discard/fmi2Error: it does not say so
            return False

    def _last_successful_time(self) -> float | None:
        from fmpy.fmi2 import fmi2LastSuccessfulTime

        try:
            return float(self._fmu.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:  # noqa: BLE001 - not every FMU answers it
            return None

    def _call(self, what: str, fn, *args) -> None:
        """Call an fmpy wrapper that raises on error, and turn that into our error."""
        from fmpy.fmi1 import FMICallException

        if self._fatal:
            raise SimulationError(f"component {self.name!r}: {what} not called: the "
                                  "instance returned fmi2Fatal before")
        try:
            status = fn(*args)
        except FMICallException as exc:
            status = exc.status
        if isinstance(status, int):
            self._check(status, what)

    # -- life cycle ------------------------------------------------------------------
    def instantiate(self) -> None:
        # A signal does not cut an instantiation short: it is raised once the instance
        # is made (the run then frees it). PythonFMU runs the unit's import and
        # constructor inside fmi2Instantiate, and its error path after an exception
        # there is the least exercised of its code (a SIGSEGV once in ~500 start-ups
        # signalled here).
        try:
            with interrupts.deferred():
                self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            raise SimulationError(f"component {self.name!r}: fmi2Instantiate failed "
                                  f"({exc}){self._reason()}") from None
        self._c = ctypes.c_void_p(self._fmu.component)
        self._instantiated = True
        self._raw = RawCalls(self._c, self._do_step, self._get, self._set, self._time,
                             self._check, self._check_step)

    def setup_experiment(self, start, stop=None, tolerance=None) -> None:
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, tolerance, start, stop)
        self._time.value = start

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def reset(self) -> None:
        self._call("fmi2Reset", self._fmu.reset)
        self._time.value = math.nan
        self.log.clear(self.name)

    def terminate(self) -> None:
        if not self._fatal:
            self._call("fmi2Terminate", self._fmu.terminate)

    def free(self) -> None:
        if self._freed:
            return
        self._freed = True
        self._raw = None
        try:
            if self._instantiated and not self._fatal:
                self._fmu.fmi2FreeInstance(self._c)
            _unload(self._library)
        finally:
            if self._release_logger is not None:
                self._release_logger()
            self._cleanup_dir()

    def _cleanup_dir(self) -> None:
        if self._own_dir and getattr(self, "_dir", None):
            shutil.rmtree(self._dir, ignore_errors=True)

    def raw_calls(self) -> RawCalls | None:
        return None if self._fatal else self._raw

    # -- values ----------------------------------------------------------------------
    def batch(self, type_, vrs, out=None) -> Batch:
        return Batch(type_, vrs, out)

    def get(self, batch: Batch) -> None:
        if batch.type == "String":
            batch.values[:] = self.get_string(batch.vrs.tolist())
            return
        status = self._get[batch.type](self._c, *batch.c_args)
        if status > WARNING:
            self._check(status, f"fmi2Get{batch.type}")

    def set(self, batch: Batch) -> None:
        if batch.type == "String":
            self.set_string(batch.vrs.tolist(), batch.values.tolist())
            return
        status = self._set[batch.type](self._c, *batch.c_args)
        if status > WARNING:
            self._check(status, f"fmi2Set{batch.type}")

    def set_string(self, vrs, values) -> None:
        self._call("fmi2SetString", self._fmu.setString, list(vrs), list(values))

    def get_string(self, vrs) -> list[str]:
        from fmpy.fmi1 import FMICallException

        if self._fatal:
            raise SimulationError(f"component {self.name!r}: fmi2GetString not called: the "
                                  "instance returned fmi2Fatal before")
        try:
            values = self._fmu.getString(list(vrs))
        except FMICallException as exc:
            self._check(exc.status, "fmi2GetString")
            raise
        return [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
                for v in values]

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(self._c, _double(t), _double(h), 1)
        if status > WARNING:
            self._check_step(status, t, h)
        self._time.value = t + h

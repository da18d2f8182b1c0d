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
import ctypes
import re
import shutil
from abc import ABC, abstractmethod
from collections import deque

import numpy as np

from .errors import FmuLoadError, SimulationError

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


class Batch:
    """A fixed list of value references of one FMI type and a preallocated value array.

    ``values`` may be a view into a larger array owned by the caller (``out=``), so a
    get writes straight into the master's buffer without a copy.
    """

    def __init__(self, type_: str, vrs, out: np.ndarray | None = None):
        self.type = type_
        self.vrs = np.ascontiguousarray(vrs, dtype=np.uint32)
        dtype = DTYPES[type_]
        if out is None:
            out = np.zeros(len(self.vrs), dtype=dtype)
        if out.dtype != dtype or not out.flags.c_contiguous or len(out) != len(self.vrs):
            raise ValueError("batch buffer must be a contiguous array of the batch's dtype")
        self.values = out
        self.handle = None  # the host's cached form (ctypes pointers for FmpySlave)
        #: ``(get_fn, set_fn, args)`` where ``fn(*args)`` is the host's raw call,
        #: returning an FMI status; the algorithm calls it directly, and
        #: ``self.check(status, what)`` on a status above warning. None: use get/set.
        self.raw = None
        self.check = None

    def __len__(self) -> int:
        return len(self.vrs)


class Slave(ABC):
    """One FMU instance. Every method raises :class:`SimulationError` on error/discard."""

    name: str

    @abstractmethod
    def instantiate(self) -> None: ...

    @abstractmethod
    def setup_experiment(self, start: float, stop: float | None = None,
                         tolerance: float | None = None) -> None: ...

    @abstractmethod
    def enter_initialization_mode(self) -> None: ...

    @abstractmethod
    def exit_initialization_mode(self) -> None: ...

    @abstractmethod
    def batch(self, type_: str, vrs, out: np.ndarray | None = None) -> Batch:
        """A batch for ``vrs`` of FMI type ``type_``, prepared for fast get/set."""

    @abstractmethod
    def get(self, batch: Batch) -> None:
        """Read the batch's variables into ``batch.values``."""

    @abstractmethod
    def set(self, batch: Batch) -> None:
        """Write ``batch.values`` to the batch's variables."""

    @abstractmethod
    def set_string(self, vrs, values) -> None: ...

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """``fmi2DoStep(t, h)``: advance from communication point ``t`` by ``h`` (s)."""

    @abstractmethod
    def get_state(self) -> object: ...

    @abstractmethod
    def set_state(self, state: object) -> None: ...

    @abstractmethod
    def free_state(self, state: object) -> None: ...

    @abstractmethod
    def terminate(self) -> None: ...

    @abstractmethod
    def free(self) -> None:
        """Free the instance and every resource it holds; safe to call twice."""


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


class FmpySlave(Slave):
    """An FMI 2.0 co-simulation FMU in this process, over :class:`fmpy.fmi2.FMU2Slave`.

    fmpy's ``getReal``/``setReal`` build ctypes arrays and lists on every call; here
    each batch keeps its ctypes pointers, and the raw ``fmi2GetReal``/``fmi2SetReal``/
    ``fmi2DoStep`` entry points are called directly with their status checked here,
    so that a failure names the component and the time.

    Parameters
    ----------
    name : str
        The component (instance) name, used in every error message.
    md : cosim.modeldesc.ModelDescription
        The FMU's model description.
    unzip_dir : str or None
        Where the FMU is extracted; extracted here (and removed by :meth:`free`) if None.
    """

    def __init__(self, name: str, md, unzip_dir: str | None = None):
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.md = md
        self.time = None  # the last communication point, for error messages
        self._own_dir = unzip_dir is None
        try:
            self._dir = fmpy.extract(str(md.path)) if unzip_dir is None else unzip_dir
            self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                                  modelIdentifier=md.model_identifier, instanceName=name)
        except Exception as exc:  # fmpy raises bare Exception for a missing binary
            self._cleanup_dir()
            raise FmuLoadError(f"component {name!r} ({md.path.name}): cannot load: {exc}") from None
        fn = raw_functions(self._fmu.dll)
        self._get = {"Real": fn["fmi2GetReal"], "Integer": fn["fmi2GetInteger"],
                     "Enumeration": fn["fmi2GetInteger"], "Boolean": fn["fmi2GetBoolean"]}
        self._set = {"Real": fn["fmi2SetReal"], "Integer": fn["fmi2SetInteger"],
                     "Enumeration": fn["fmi2SetInteger"], "Boolean": fn["fmi2SetBoolean"]}
        self._do_step = fn["fmi2DoStep"]
        self._c = None  # the instance as a ctypes.c_void_p, for the raw entry points
        self._instantiated = False
        self._freed = False
        self._fatal = False
        self._messages = deque(maxlen=4)  # the FMU's last warnings/errors, for our errors
        self._callbacks = self._make_callbacks()

    def _make_callbacks(self):
        """Callbacks whose logger keeps the FMU's own reason for a failure."""
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def logger(_env, _instance, status, _category, message):
            if status >= WARNING and message:
                self._messages.append(message.decode("utf-8", "replace").strip())

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        return cb

    # -- status ----------------------------------------------------------------------
    def _check(self, status: int, what: str) -> None:
        if status > WARNING:
            # FMI 2.0 §2.1.3: after fmi2Fatal no function of the instance may be called
            self._fatal = self._fatal or status == FATAL
            at = "" if self.time is None else f" at t = {self.time:.9g} s"
            reason = f": {_reason(self._messages[-1], self.name)}" if self._messages else ""
            raise SimulationError(f"component {self.name!r}: {what} returned "
                                  f"{_STATUS[status] if status < 6 else status}{at}{reason}")

    def _call(self, what: str, fn, *args) -> None:
        """Call an fmpy wrapper that raises on error, and turn that into our error."""
        from fmpy.fmi1 import FMICallException

        try:
            status = fn(*args)
        except FMICallException as exc:
            status = exc.status
        if isinstance(status, int):
            self._check(status, what)

    # -- life cycle ------------------------------------------------------------------
    def instantiate(self) -> None:
        try:
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            reason = f": {_reason(self._messages[-1], self.name)}" if self._messages else ""
            raise SimulationError(f"component {self.name!r}: fmi2Instantiate failed "
                                  f"({exc}){reason}") from None
        self._c = ctypes.c_void_p(self._fmu.component)
        self._instantiated = True
        #: ``(fn, instance, check)``: ``fn(instance, c_double(t), c_double(h), 1)`` is
        #: the raw fmi2DoStep (the master sets :attr:`time` first), ``check(status, h)``
        #: raises on a status above warning, as :meth:`do_step` does
        self.raw_step = (self._do_step, self._c, self._check_step)

    def setup_experiment(self, start, stop=None, tolerance=None) -> None:
        self.time = start
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, tolerance, start, stop)

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def terminate(self) -> None:
        if not self._fatal:
            self._call("fmi2Terminate", self._fmu.terminate)

    def free(self) -> None:
        if self._freed:
            return
        self._freed = True
        try:
            if self._instantiated and not self._fatal:
                self._fmu.fmi2FreeInstance(self._c)
            self._fmu.freeLibrary()
        finally:
            self._cleanup_dir()

    def _cleanup_dir(self) -> None:
        if self._own_dir and getattr(self, "_dir", None):
            shutil.rmtree(self._dir, ignore_errors=True)

    # -- values ----------------------------------------------------------------------
    def batch(self, type_, vrs, out=None) -> Batch:
        b = Batch(type_, vrs, out)
        ctype = ctypes.c_double if type_ == "Real" else ctypes.c_int
        b.handle = (b.vrs.ctypes.data_as(ctypes.POINTER(ctypes.c_uint)),
                    ctypes.c_size_t(len(b.vrs)), b.values.ctypes.data_as(ctypes.POINTER(ctype)))
        if self._c is not None:  # the raw entry points need the instance
            b.raw = (self._get[type_], self._set[type_], (self._c,) + b.handle)
            b.check = self._check
        return b

    def get(self, batch: Batch) -> None:
        vr, n, values = batch.handle
        status = self._get[batch.type](self._c, vr, n, values)
        if status > WARNING:
            self._check(status, f"fmi2Get{batch.type}")

    def set(self, batch: Batch) -> None:
        vr, n, values = batch.handle
        status = self._set[batch.type](self._c, vr, n, values)
        if status > WARNING:
            self._check(status, f"fmi2Set{batch.type}")

    def set_string(self, vrs, values) -> None:
        self._call("fmi2SetString", self._fmu.setString, list(vrs), list(values))

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        status = self._do_step(self._c, _double(t), _double(h), 1)
        if status > WARNING:
            self._check_step(status, h)

    def _check_step(self, status: int, h: float) -> None:
        self._check(status, f"fmi2DoStep(h = {h:.9g} s)")

    # -- state -----------------------------------------------------------------------
    def get_state(self):
        if not self.md.can_get_and_set_state:
            raise SimulationError(f"component {self.name!r}: FMU cannot get/set its state")
        try:
            return self._fmu.getFMUstate()
        except Exception as exc:
            raise SimulationError(f"component {self.name!r}: fmi2GetFMUstate failed ({exc})") from None

    def set_state(self, state) -> None:
        self._call("fmi2SetFMUstate", self._fmu.setFMUstate, state)

    def free_state(self, state) -> None:
        self._call("fmi2FreeFMUstate", self._fmu.freeFMUstate, state)

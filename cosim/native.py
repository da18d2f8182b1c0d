"""The C side of the FMUs in this process (``native.c``): their logger and a crash note.

- :func:`logger` gives the ``fmi2CallbackLogger`` for a slave: the C function
  ``cosim_logger`` formats the FMU's printf arguments (which fmpy's ctypes logger
  cannot see) and hands the message, cut at :data:`cosim.messages.MESSAGE_MAX` bytes
  with its full length, to the slave's ``log(status, category, text, length)``.
- :func:`guard` registers the directories of a run's FMUs, so that a fatal signal in
  one of them (a segfault, an abort) is named on stderr, ``cosim: fatal: SIGSEGV
  (segmentation fault) in the FMU of component 'x' ...``, before Python's
  ``faulthandler`` (enabled with it) prints the master's Python traceback and the
  process dies. The rows of a CSV are on disk up to the last block handed over (at most
  :attr:`cosim.execution.Execution.BLOCK_SECONDS` of wall time earlier): the master
  cannot survive an FMU in its own process, an isolated one it can (:mod:`cosim.isolate`).

Compiled and loaded like the C loop (:func:`cosim.clib.compiled`); without a C
compiler, the logger is fmpy's (messages as their printf template) and no crash note
is written (``faulthandler``'s traceback still is).
"""
from __future__ import annotations

import ctypes
import faulthandler
import threading
from contextlib import contextmanager
from pathlib import Path

from . import clib

SOURCE = Path(__file__).with_name("native.c")
_SINK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                         ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t)
_lib = None
_tried = False
_loggers: dict[int, object] = {}   # componentEnvironment -> the slave's log(...)
_next = [1]
_lock = threading.Lock()


def library():
    """The loaded native.c, compiled on first use; None if it cannot be had."""
    global _lib, _tried
    if _tried:
        return _lib
    _tried = True
    lib = clib.compiled(SOURCE, ctypes.CDLL)
    if lib is None:
        return None
    lib.cosim_guard_install.restype = ctypes.c_int
    lib.cosim_guard_register.restype = ctypes.c_int
    lib.cosim_guard_register.argtypes = (ctypes.c_char_p, ctypes.c_char_p)
    lib.cosim_guard_forget.argtypes = (ctypes.c_char_p,)
    lib._sink = _SINK(_deliver)  # kept alive as long as the library
    lib.cosim_set_sink(lib._sink)
    _lib = lib
    return _lib


def _deliver(env, instance, status, category, text, length):
    log = _loggers.get(env or 0)
    if log is not None:
        log(status, (category or b"").decode("utf-8", "replace"),
            (text or b"").decode("utf-8", "replace"), length)


def logger(log, literal: bool = False):
    """``(logger, environment, release)`` for a slave whose messages go to
    ``log(status, category, text, length)``: the ``fmi2CallbackLogger`` function
    pointer (an ``fmi2CallbackLoggerTYPE``) and the ``componentEnvironment`` to pass
    with it, and ``release()`` to call once the instance is freed; None without the
    library. ``literal``: the FMU's messages are text, not printf formats (PythonFMU
    passes a Python string as the format: a ``%`` in it would read arguments that are
    not there)."""
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE

    lib = library()
    if lib is None:
        return None
    with _lock:
        env = _next[0] << 1 | bool(literal)
        _next[0] += 1
        _loggers[env] = log
    fn = fmi2CallbackLoggerTYPE(ctypes.cast(lib.cosim_logger, ctypes.c_void_p).value)
    return fn, ctypes.c_void_p(env), lambda: _loggers.pop(env, None)


def passes_text_as_format(unzip_dir) -> bool:
    """Whether the FMU extracted in ``unzip_dir`` was made with PythonFMU (it has
    ``resources/slavemodule.txt``), whose logger passes messages as the format."""
    return (Path(unzip_dir) / "resources" / "slavemodule.txt").is_file()


@contextmanager
def guard(fmus: dict):
    """Within the block, a fatal signal in the code of an FMU under one of the
    directories ``fmus`` (``{directory: [component, ...]}``) is named on stderr, and
    Python's ``faulthandler`` prints the Python traceback after it."""
    lib = library()
    if not faulthandler.is_enabled():
        try:
            faulthandler.enable(all_threads=False)
        except (ValueError, OSError, AttributeError):  # no usable stderr (a service)
            pass
    if lib is None or lib.cosim_guard_install() != 0:
        yield
        return
    keys = []
    for directory, names in fmus.items():
        key = str(directory).encode()
        if lib.cosim_guard_register(key, _names(names).encode()) == 0:
            keys.append(key)
    try:
        yield
    finally:
        for key in keys:
            lib.cosim_guard_forget(key)


def _names(names) -> str:
    """``'car'`` or ``'car_1', 'car_2' and 62 more``, within the C side's 199 bytes."""
    names = list(names)
    text = ", ".join(repr(n) for n in names[:3])
    if len(names) > 3:
        text += f" and {len(names) - 3} more"
    return text if len(text) < 190 else text[:180] + " ..."

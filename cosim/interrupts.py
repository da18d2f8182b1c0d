"""SIGINT and SIGTERM stop a run as *interrupted*: the rows so far kept, never an FMU's fault.

While :func:`handling` is active (``cosim run`` from its first line, and every
:func:`cosim.simulate` called from the main thread), both signals raise
:class:`Interrupted` in the main thread at the next bytecode it runs: in the master's
Python loop, after the C loop's block (which returns at least every
``Execution.BLOCK_SECONDS``), after an FMU call returns, or inside a Python unit's own
code, from where the shim of our FMUs hands it back to the host (``fmus/shim/shim.c``,
``hand_back_interrupt``). An exception that ends a run after a signal arrived is
replaced by :class:`Interrupted` (:func:`attribute`): an FMU whose call was cut short by
the signal and returned fmi2Error is not to blame.

One signal is enough: further ones are noted and ignored, so that the clean-up (the
last rows, the sidecar, freeing the FMUs, removing temporary directories) completes;
a signal that arrives during that clean-up (:func:`deferred`) is raised after it. A
third signal ends the process at once with the signal's default action.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

#: the signals that interrupt a run
SIGNALS = (signal.SIGINT, signal.SIGTERM)

_received: list[int] = []   # the signals received while handling() is active
_state = {"raised": False, "defer": 0}


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (a KeyboardInterrupt, so that the shim of our FMUs
    and Python's own machinery let it through as they let Ctrl-C through).

    ``signum`` is the signal; ``time`` the simulated time the run had reached, once the
    execution knows it (None before the run starts).
    """

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.time: float | None = None

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """128 + the signal number, as a shell reports a process killed by it."""
        return 128 + self.signum

    def __reduce__(self):  # picklable (worker processes)
        return (type(self), (self.signum,))


def _handler(signum, frame):
    _received.append(signum)
    if len(_received) >= 3:  # the user insists: the default action, now
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)
    if _state["raised"] or _state["defer"]:
        return
    _state["raised"] = True
    raise Interrupted(signum)


@contextmanager
def handling():
    """Turn SIGINT and SIGTERM into :class:`Interrupted` within the block.

    Only in the main thread (the only one Python delivers signals to) and only where
    the block is not inside another ``handling()``; elsewhere it does nothing. The
    previous handlers come back on leaving.
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is _handler):
        yield
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    _received.clear()
    _state["raised"] = False
    try:
        for s in SIGNALS:
            signal.signal(s, _handler)
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _received.clear()


@contextmanager
def deferred():
    """A block that a signal does not cut short (the end of a run: its last rows, its
    sidecar, the FMUs freed, the temporary directories removed): a signal that arrives
    in it raises :class:`Interrupted` when the block is done."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
    if not _state["defer"] and _received and not _state["raised"]:
        _state["raised"] = True
        raise Interrupted(_received[0])


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived and its exception was lost (code
    that catches every exception, as an FMU's Python wrapper may, took it): the loops
    call this between blocks of steps."""
    if _received and not _state["defer"]:
        _state["raised"] = True
        raise Interrupted(_received[0])


def received() -> int | None:
    """The first signal received inside the active :func:`handling`, else None."""
    return _received[0] if _received else None


def attribute(exc: BaseException) -> BaseException:
    """What ended a run: ``exc``, or :class:`Interrupted` if a signal came first (an
    FMU call that a signal cut short fails, and the failure is the signal's). A bare
    KeyboardInterrupt (Python's own SIGINT handler) is an Interrupted by SIGINT."""
    if isinstance(exc, Interrupted):
        return exc
    signum = received()
    if signum is not None or type(exc) is KeyboardInterrupt:
        out = Interrupted(signal.SIGINT if signum is None else signum)
        out.__cause__ = None if type(exc) is KeyboardInterrupt else exc
        return out
    return exc

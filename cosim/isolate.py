"""FMUs in processes of their own, behind the slave protocol (``--isolate``).

An FMU that segfaults, aborts or hangs in the master's process takes the master with it
(:mod:`cosim.native` can only name it as it dies). :class:`IsolatedSlave` runs one
FMU instance in a child process, ``python -m cosim.isolate FD``, which hosts it in a
:class:`cosim.slave.FmpySlave` (the same FMI wrapper, logger and error messages as in
the master) and serves it over a Unix socket. The master sees a
:class:`cosim.slave.Slave` like any other; its executors call it through the protocol
(:meth:`IsolatedSlave.raw_calls` is None: the Python executor runs the plan). A crash
or an exit of the child, or no answer within ``timeout`` seconds (``--step-timeout``),
raises :class:`~cosim.errors.SlaveLostError` naming the component, the signal or the
timeout, the call and the time: the run ends as failed with every step made before it
on disk, and ``cosim run`` exits 3.

Why not an existing mechanism. libcosim and ecos run an FMU in another process with
proxy-fmu (the ``proxyfmu`` executable ecospy ships): a C++ server spoken to over
Apache Thrift on a TCP port of localhost, one remote call per FMI call (a step, each
read and write) and no time limit on a call; a Python master would need a Thrift
client generated from its interface, and would pay three round trips per step where
one does. fmpy's remoting (``fmpy/remoting``) rewrites an FMU's binaries to a client
of a server for another platform (win32 on win64, linux64 on Windows): Linux on Linux
is not one of its cases, and it also makes one rpclib call per FMI call. Here, the
child is our own FmpySlave, so its messages and errors are the master's, and the
master batches: the sets of a component are sent with the step that follows them, and
the outputs read after a step (learned from the calls the plan made after the step
before) come back with the step's answer. A step is one round trip; a get after a set
(feedthrough) another. Frames on the socket: ``<u32 length><kind><body>``; kinds
``C`` (a control call, pickled), ``X`` (an exchange: sets ``s``, a step ``t``, gets
``g``, packed), ``R`` (the answer: the values got, packed), ``E`` (the call failed: the
pickled error), ``M`` (a message the FMU logged, sent at once, so that the last words
of an FMU that then crashes are kept).

The child ignores SIGINT (a Ctrl-C is the master's to handle; it runs in a session of
its own, so the terminal's does not reach it) and is killed by the system if the master
dies (``PR_SET_PDEATHSIG``); the master kills it (SIGKILL) when it stops answering or
the run ends in a way that leaves the protocol mid-call.
"""
from __future__ import annotations

import ctypes
import os
import pickle
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from .errors import SimulationError, SlaveLostError
from .messages import MessageLog, cut
from .slave import Batch, RawCalls, Slave

#: seconds the child may take to start and instantiate its FMU when a timeout is
#: given (starting an interpreter and loading an FMU is not a step)
START_TIMEOUT = 120.0
#: seconds an FMU may take to free itself at the end before its process is killed
FREE_TIMEOUT = 5.0
_HEAD = struct.Struct("<I")
_ID = struct.Struct("<H")
_STEP = struct.Struct("<dd")


class _Batch(Batch):
    """A batch of an isolated slave: also its number on the child's side."""

    __slots__ = ("ref",)


class IsolatedSlave(Slave):
    """One FMU instance in a child process, behind :class:`cosim.slave.Slave`.

    Parameters
    ----------
    name : str
        The component (instance) name.
    md : cosim.modeldesc.ModelDescription
    unzip_dir : str
        Where the FMU is extracted (by the caller, who removes it).
    log : cosim.messages.MessageLog, optional
        Where the FMU's messages go, as for :class:`~cosim.slave.FmpySlave`.
    timeout : float, optional
        Seconds of wall time the FMU may take to answer a call (a step and the calls
        sent with it); None: no limit. The child's start and ``fmi2Instantiate`` may
        take up to :data:`START_TIMEOUT` then.
    """

    def __init__(self, name: str, md, unzip_dir: str, log=None, timeout: float | None = None):
        self.name, self.md = name, md
        self.log = MessageLog() if log is None else log
        self.timeout = timeout
        self._time = None
        self._batches: list[_Batch] = []
        self._pending: list[bytes] = []      # sets not sent yet (they go with the next call)
        self._cache: dict[int, np.ndarray] = {}
        self._fresh: set[int] = set()        # batches whose values came with the last step
        self._prefetch: list[int] = []       # batches read after a step, before any set
        self._after_step = False
        self._lost: SlaveLostError | None = None
        self._broken = False                 # a call was cut short: the protocol is lost
        self._freed = False
        self._buffer = bytearray()
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "cosim.isolate", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                start_new_session=True, env=_child_env())
        finally:
            theirs.close()
        self._sock = ours
        # sent now, answered when the child has started: the children of a run start
        # side by side, and instantiate() takes the answer
        self._opening = True
        payload = b"C" + pickle.dumps(("open", (name, str(md.path), str(unzip_dir))))
        self._sock.sendall(_HEAD.pack(len(payload)) + payload)

    # -- the protocol ----------------------------------------------------------------
    @property
    def time(self) -> float | None:
        return self._time

    def instantiate(self) -> None:
        t = None if self.timeout is None else max(self.timeout, START_TIMEOUT)
        self._control("instantiate", timeout=t, what="fmi2Instantiate")

    def _opened(self) -> None:
        """Take the answer to the ``open`` sent by the constructor (the child started
        and loaded the FMU), before the first call."""
        self._opening = False
        t = None if self.timeout is None else max(self.timeout, START_TIMEOUT)
        self._call(None, "its start (loading the FMU)", t)

    def setup_experiment(self, start, stop=None, tolerance=None) -> None:
        self._control("setup_experiment", start, stop, tolerance, what="fmi2SetupExperiment")
        self._time = float(start)

    def enter_initialization_mode(self) -> None:
        self._control("enter_initialization_mode", what="fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self._control("exit_initialization_mode", what="fmi2ExitInitializationMode")
        self._fresh.clear()

    def batch(self, type_, vrs, out=None) -> Batch:
        b = _Batch(type_, vrs, out)
        b.ref = self._control("batch", type_, b.vrs.tolist(), what="a batch")
        self._batches.append(b)
        return b

    def get(self, batch: Batch) -> None:
        ref = batch.ref
        if ref in self._fresh:           # came with the step's answer, nothing set since
            batch.values[...] = self._cache[ref]
            return
        if self._after_step and ref not in self._prefetch:
            self._prefetch.append(ref)   # from the next step on, it comes with the step
        body = self._exchange([*self._pending, b"g" + _ID.pack(ref)], f"fmi2Get{batch.type}")
        batch.values[...] = np.frombuffer(body, dtype=batch.values.dtype)

    def set(self, batch: Batch) -> None:
        self._pending.append(b"s" + _ID.pack(batch.ref) + batch.values.tobytes())
        self._fresh.clear()
        self._after_step = False

    def set_string(self, vrs, values) -> None:
        self._control("set_string", list(vrs), list(values), what="fmi2SetString")

    def get_string(self, vrs) -> list[str]:
        return self._control("get_string", list(vrs), what="fmi2GetString")

    def do_step(self, t: float, h: float) -> None:
        refs = self._prefetch
        ops = [*self._pending, b"t" + _STEP.pack(t, h), *(b"g" + _ID.pack(r) for r in refs)]
        body = self._exchange(ops, f"fmi2DoStep(h = {h:.9g} s)", t)
        self._time = t + h
        at = 0
        for r in refs:
            values = self._batches[r].values
            n = values.nbytes
            self._cache[r] = np.frombuffer(body, dtype=values.dtype, count=len(values),
                                           offset=at)
            at += n
        self._fresh = set(refs)
        self._after_step = True

    def reset(self) -> None:
        self._control("reset", what="fmi2Reset")
        self._time = None
        self._fresh.clear()
        self.log.clear(self.name)

    def terminate(self) -> None:
        self._control("terminate", what="fmi2Terminate")

    def free(self) -> None:
        if self._freed:
            return
        self._freed = True
        try:
            if (self._lost is None and not self._broken and not self._opening
                    and self._proc.poll() is None):
                try:
                    self._control("free", timeout=FREE_TIMEOUT, what="fmi2FreeInstance")
                except (SimulationError, OSError):
                    pass
        finally:
            self._sock.close()
            self._end_process(FREE_TIMEOUT)

    def raw_calls(self) -> RawCalls | None:
        return None

    # -- calls -----------------------------------------------------------------------
    def _control(self, method, *args, timeout=..., what=None):
        """A control call of the child's slave (the sets before it sent first)."""
        if self._opening:
            self._opened()
        if self._pending:
            self._exchange(list(self._pending), "fmi2Set")
        body = self._call(b"C" + pickle.dumps((method, args)), what or method,
                          self.timeout if timeout is ... else timeout)
        return pickle.loads(body)

    def _exchange(self, ops, what, t=None) -> bytes:
        if self._opening:
            self._opened()
        self._pending = []
        return self._call(b"X" + b"".join(ops), what, self.timeout, t)

    def _call(self, payload: bytes | None, what: str, timeout, t=None) -> bytes:
        """Send a frame (None: the one sent already), wait for the answer (messages on
        the way go to the log)."""
        if self._lost is not None:
            raise self._lost
        if self._broken or self._freed:
            raise SimulationError(f"component {self.name!r}: {what} not called: its "
                                  "process was stopped in an earlier call")
        t = self._time if t is None else t
        deadline = None if timeout is None else _now() + timeout
        try:
            if payload is not None:
                self._sock.sendall(_HEAD.pack(len(payload)) + payload)
            while True:
                kind, body = self._frame(deadline)
                if kind != b"M":
                    break
                self.log.add(self.name, *pickle.loads(body))
        except _Lost as lost:
            raise self._lose(what, t, lost.timed_out) from None
        except BaseException:
            self._broken = True  # a signal mid-call: the answer would come to nobody
            raise
        if kind == b"E":
            raise _unpickled_error(body, self.name)
        return body

    def _frame(self, deadline) -> tuple[bytes, memoryview]:
        buf = self._buffer
        while True:
            if len(buf) >= 4:
                n = _HEAD.unpack_from(buf)[0]
                if len(buf) >= 4 + n:
                    frame = bytes(buf[4:4 + n])
                    del buf[:4 + n]
                    return frame[:1], memoryview(frame)[1:]
            if deadline is not None:
                left = deadline - _now()
                if left <= 0 or not select.select([self._sock], [], [], left)[0]:
                    raise _Lost(timed_out=True)
            try:
                data = self._sock.recv(1 << 20)
            except ConnectionResetError:
                data = b""
            if not data:
                raise _Lost(timed_out=False)
            buf += data

    def _lose(self, what: str, t, timed_out: bool) -> SlaveLostError:
        """The error for a child that died or stopped answering in ``what``; it is
        killed (if it still runs) and every later call raises the same error."""
        self._end_process(0.0 if timed_out else 1.0)
        at = "" if t is None else f" at t = {t:.9g} s"
        code = self._proc.returncode
        if timed_out:
            why = (f"no answer to {what}{at} within {self.timeout:g} s (--step-timeout); "
                   "its process was killed")
        elif code is not None and code < 0:
            why = f"its process was killed by {_signal_name(-code)} in {what}{at}"
        else:
            why = f"its process exited with status {code} in {what}{at}"
        self._lost = SlaveLostError(f"component {self.name!r}: {why}")
        return self._lost

    def _end_process(self, grace: float) -> None:
        proc = self._proc
        if proc.poll() is None and grace > 0:
            try:
                proc.wait(grace)
            except subprocess.TimeoutExpired:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()


class _Lost(Exception):
    def __init__(self, timed_out: bool):
        self.timed_out = timed_out


def _now() -> float:
    import time

    return time.monotonic()


def _signal_name(signum: int) -> str:
    try:
        name = signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
    what = {"SIGSEGV": "segmentation fault", "SIGABRT": "abort", "SIGBUS": "bus error",
            "SIGFPE": "arithmetic exception", "SIGILL": "illegal instruction",
            "SIGKILL": "killed"}.get(name)
    return f"{name} ({what})" if what else name


def _unpickled_error(body, name) -> BaseException:
    try:
        exc = pickle.loads(body)
    except Exception:  # noqa: BLE001 - an error that does not unpickle is still an error
        return SimulationError(f"component {name!r}: the FMU's process failed: "
                               f"{bytes(body)[:200]!r}")
    return exc if isinstance(exc, BaseException) else SimulationError(str(exc))


def _child_env() -> dict:
    """The master's environment, with this cosim first on the child's path."""
    env = dict(os.environ)
    here = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (here, env.get("PYTHONPATH")) if p)
    return env


# -- the child -----------------------------------------------------------------------

class _Child:
    """The server of one FMU instance in the child process."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.slave = None
        self.batches: list[Batch] = []
        self.lock = threading.Lock()  # an FMU may log from a thread of its own
        self.log = _ForwardingLog(self)

    def send(self, kind: bytes, body: bytes) -> None:
        with self.lock:
            self.sock.sendall(_HEAD.pack(len(body) + 1) + kind + body)

    def serve(self) -> None:
        buf = bytearray()
        while True:
            while len(buf) < 4 or len(buf) < 4 + _HEAD.unpack_from(buf)[0]:
                data = self.sock.recv(1 << 20)
                if not data:
                    return            # the master is gone
                buf += data
            n = _HEAD.unpack_from(buf)[0]
            frame = bytes(buf[4:4 + n])
            del buf[:4 + n]
            try:
                if frame[:1] == b"X":
                    self.send(b"R", self.exchange(memoryview(frame)[1:]))
                    continue
                method, args = pickle.loads(frame[1:])
                result = getattr(self, f"do_{method}")(*args)
            except Exception as exc:  # noqa: BLE001 - the master's to raise
                self.send(b"E", _pickled(exc))
                continue
            self.send(b"R", pickle.dumps(result))
            if method == "free":
                return

    def exchange(self, ops: memoryview) -> bytes:
        slave, batches, out, at = self.slave, self.batches, [], 0
        while at < len(ops):
            op = ops[at]
            at += 1
            if op == ord("t"):
                t, h = _STEP.unpack_from(ops, at)
                at += _STEP.size
                slave.do_step(t, h)
                continue
            b = batches[_ID.unpack_from(ops, at)[0]]
            at += _ID.size
            if op == ord("s"):
                n = b.values.nbytes
                b.values[...] = np.frombuffer(ops, dtype=b.values.dtype, count=len(b.values),
                                              offset=at)
                at += n
                slave.set(b)
            else:
                slave.get(b)
                out.append(b.values.tobytes())
        return b"".join(out)

    # control calls: do_<method>
    def do_open(self, name, path, unzip_dir):
        from .modeldesc import read
        from .slave import FmpySlave

        self.slave = FmpySlave(name, read(path), unzip_dir, log=self.log)

    def do_instantiate(self):
        self.slave.instantiate()

    def do_setup_experiment(self, start, stop, tolerance):
        self.slave.setup_experiment(start, stop, tolerance)

    def do_enter_initialization_mode(self):
        self.slave.enter_initialization_mode()

    def do_exit_initialization_mode(self):
        self.slave.exit_initialization_mode()

    def do_batch(self, type_, vrs):
        self.batches.append(self.slave.batch(type_, vrs))
        return len(self.batches) - 1

    def do_set_string(self, vrs, values):
        self.slave.set_string(vrs, values)

    def do_get_string(self, vrs):
        return self.slave.get_string(vrs)

    def do_reset(self):
        self.slave.reset()

    def do_terminate(self):
        self.slave.terminate()

    def do_free(self):
        self.slave.free()



class _ForwardingLog(MessageLog):
    """The child's log: kept (for the reasons of its errors) and sent to the master at
    once, each message, so that what an FMU said before it crashed is not lost."""

    def __init__(self, child: _Child):
        super().__init__()
        self.child = child

    def add(self, component, status, category, text, length=None):
        length = max(length or 0, len(text.encode("utf-8", "replace")))
        text = cut(text, length)
        super().add(component, status, category, text, length)
        self.child.send(b"M", pickle.dumps((status, category, text, length)))


def _pickled(exc: BaseException) -> bytes:
    try:
        return pickle.dumps(exc)
    except Exception:  # noqa: BLE001
        return pickle.dumps(SimulationError(str(exc)))


def _die_with_parent() -> None:
    """Have the system kill this process when the master's thread that made it ends
    (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), so no FMU outlives its master."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the master's to handle
    parent = os.getppid()
    _die_with_parent()
    if os.getppid() != parent:  # the master died before the line above
        return 0
    child = _Child(socket.socket(fileno=int(argv[0])))
    try:
        child.serve()
    except (BrokenPipeError, ConnectionResetError):  # the master went away
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

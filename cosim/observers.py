"""Observers of a run: CSV + JSON sidecar, an in-memory recorder, a progress bar.

An observer has three methods, called by :class:`cosim.execution.Execution`:
``start(columns, units, meta)`` before the first sample, ``observe(t, values)`` at every
communication point (``values`` is reused by the caller: copy it to keep it) and
``finish(error)`` at the end, with the exception that ended the run or ``None``. The
samples after the first come in blocks, ``observe_block(times, rows)`` (row ``k`` the
values at ``times[k]``; reused too), which :class:`Observer` passes on to ``observe``
one sample at a time; an observer that can take a block at once overrides it.
``update_meta(fields)`` adds to the provenance given at ``start`` what the run learns
on the way (the parameters read back after initialization, ...).
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import stat
import struct
import sys
import threading
from pathlib import Path

import numpy as np

from .errors import OutputError, check_writable, writing


class Observer:
    """Base observer: does nothing."""

    def start(self, columns: list[str], units: dict[str, str], meta: dict) -> None:
        pass

    def observe(self, t: float, values: np.ndarray) -> None:
        pass

    def observe_block(self, times: np.ndarray, rows: np.ndarray) -> None:
        for t, values in zip(times, rows):
            self.observe(float(t), values)

    def update_meta(self, fields: dict) -> None:
        pass

    def finish(self, error: BaseException | None) -> None:
        pass


class Subset(Observer):
    """Show ``observer`` only the first ``n`` columns of a run (the master records
    more than the user asked for: what :class:`cosim.guards.Guards` watches)."""

    def __init__(self, observer: Observer, n: int):
        self.observer, self.n = observer, n

    def start(self, columns, units, meta):
        columns = list(columns)[:self.n]
        self.observer.start(columns, {c: units[c] for c in columns if c in units}, meta)

    def observe(self, t, values):
        self.observer.observe(t, values[:self.n])

    def observe_block(self, times, rows):
        self.observer.observe_block(times, rows[:, :self.n])

    def update_meta(self, fields):
        self.observer.update_meta(fields)

    def finish(self, error):
        self.observer.finish(error)


class CsvRecorder(Observer):
    """Write ``time`` and one column per variable AS THE RUN GOES, plus a JSON sidecar.

    One writer per result: :meth:`claim` takes an exclusive lock on the CSV (a POSIX
    record lock, which the system drops when the process ends, however it ends) before
    the run, and a second run into the same file refuses with
    :class:`~cosim.errors.OutputError` naming the holder's pid. The lock covers the
    sidecar too: only the CSV's holder writes it. The file's old contents stay until
    the run's first row is due.

    Values are written as ``repr`` (exact), a negative zero as ``0.0``. Each block of
    samples the execution hands over goes to the file in one ``write``, unbuffered, so
    what was observed is on disk (in the system's cache) even if the process dies the
    next instant; the execution hands a block over at least every
    :attr:`cosim.execution.Execution.BLOCK_SECONDS` of wall time. A write that a signal
    cuts short is completed by :meth:`finish`: no row is ever half written.

    The sidecar ``<file>.json`` holds each column's unit and the run's provenance
    (``meta``) and says how the run ended: ``status`` ``running``, then ``completed``,
    ``failed`` (with ``error``) or ``interrupted`` (with ``signal``), with the number of
    ``rows`` written and the ``last_time``. It is written atomically (a temporary file
    renamed over it) and is valid JSON on every path: a non-finite number is null.
    At the end it also holds what the observers before it added to ``meta`` when the
    run ended (``warnings``, ``summary``): ``meta`` is kept by reference.
    A run a model ended (``terminated_by``, see :class:`~cosim.errors.ModelTerminated`)
    ends ``terminated``: complete up to then.

    A file that cannot be written (either of the two, or a parent directory; a full
    disk) raises :class:`~cosim.errors.OutputError` naming it.
    """

    def __init__(self, path: str | Path, messages=None):
        self.path = Path(path)
        self.sidecar = sidecar_of(self.path)
        if self.sidecar == self.path:
            raise OutputError(path, "the CSV file would be its own JSON sidecar; "
                                    "give it another suffix (.csv)")
        #: the run's FMU messages (:class:`cosim.messages.MessageLog`), for the sidecar
        self.messages = messages
        self._fd = None
        self._created = False
        self._buffer, self._base = b"", 0   # the bytes of the last write, its offset
        self._pending = (0, None)            # its rows and their last time
        self._offset, self._regular, self._key = 0, True, None
        self.rows, self.last_time = 0, None

    def check(self) -> None:
        """Raise the :class:`~cosim.errors.OutputError` that writing the CSV or its
        sidecar is certain to meet (:func:`~cosim.errors.check_writable`), before a run."""
        check_writable(self.path)
        check_writable(self.sidecar)

    # -- the lock ----------------------------------------------------------------
    def claim(self) -> None:
        """Take the result for this run: open the CSV (made if missing, its contents
        kept) and lock it. Raises OutputError if another run holds it."""
        if self._fd is not None:
            return
        with writing(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._created = not self.path.exists()
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        key, self._regular = _key(fd), stat.S_ISREG(os.fstat(fd).st_mode)
        if not self._regular:  # a device or a pipe (/dev/stdout): nothing to lock
            self._fd, self._key = fd, None
            return
        with _claimed_lock:
            mine = key in _claimed
            if not mine:
                try:
                    fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    mine = True
            if mine:
                holder = os.getpid() if key in _claimed else _lock_holder(fd)
                os.close(fd)
                who = f"another run (pid {holder})" if holder else "another run"
                raise OutputError(self.path, f"{who} is writing it")
            _claimed.add(key)
        self._fd, self._key = fd, key

    def release(self) -> None:
        """Give the result up (closing the CSV drops the lock); a CSV this run made
        and never wrote a row to is removed, so a run that did not start leaves
        nothing behind. Safe to call twice."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if self._created and self.rows == 0 and self._base == 0 and not self._buffer:
                self.path.unlink(missing_ok=True)
        finally:
            if self._key is not None:
                with _claimed_lock:
                    _claimed.discard(self._key)
            os.close(fd)

    # -- the run -----------------------------------------------------------------
    def start(self, columns, units, meta):
        strings = set(meta.get("strings", ()))
        #: per column, True for a String (written CSV-quoted); None: all numbers
        self._text = [c in strings for c in columns] if strings else None
        self.claim()
        if self._regular:
            with writing(self.path):
                os.ftruncate(self._fd, 0)
        self._base, self._buffer, self._offset = 0, b"", 0
        self.rows, self.last_time = 0, None
        self._write(",".join(["time", *columns]) + "\n")
        self._created = False  # written to: it stays, whatever happens now
        self._columns = {"time": "s", **{c: units.get(c, "") for c in columns}}
        self._meta = meta  # by reference: what observers add at the end goes in too
        self._write_sidecar(status="running", pid=os.getpid())

    # + 0.0 makes a -0.0 (an FMU's -(0.0 * k), say) the 0.0 it means
    def observe(self, t, values):
        self._write(repr(float(t) + 0.0) + "," + self._line(values) + "\n", 1, float(t))

    def observe_block(self, times, rows):
        if not len(times):
            return
        if self._text is None:
            text = "".join(f"{t!r},{','.join(map(repr, row))}\n"
                           for t, row in zip((times + 0.0).tolist(), (rows + 0.0).tolist()))
        else:
            text = "".join(f"{t!r},{self._line(row)}\n"
                           for t, row in zip((times + 0.0).tolist(), rows))
        self._write(text, len(times), float(times[-1]))

    def _line(self, values) -> str:
        """One row's values: numbers as ``repr``, Strings CSV-quoted."""
        if self._text is None:
            return ",".join(map(repr, (values + 0.0).tolist()))
        return ",".join(quoted(v) if text else repr(float(v) + 0.0)
                        for v, text in zip(list(values), self._text))

    def finish(self, error):
        if self._fd is None:
            return
        problem = None
        try:
            try:
                self._complete()
            except OutputError as exc:  # a full disk: the file ends at the last whole row
                problem = exc
                if self._regular:
                    with contextlib.suppress(OSError):
                        os.ftruncate(self._fd, self._base)
            ending = _ending(error if error is not None else problem)
            if ending["status"] == "completed" and self._meta.get("terminated_by"):
                ending["status"] = "terminated"  # a model ended it: complete up to then
            self._write_sidecar(**ending, rows=self.rows, last_time=self.last_time,
                                **self._messages())
        finally:
            self.release()
        if problem is not None:
            raise problem

    # -- writing -----------------------------------------------------------------
    def _write(self, text: str, rows: int = 0, last_time=None) -> None:
        """One ``write`` of ``text`` (``rows`` rows, the last at ``last_time``): the
        rest too, if the system takes only a part of it."""
        self._complete()
        self._base = self._tell()
        self._buffer, self._pending = text.encode(), (rows, last_time)
        self._complete()

    def _tell(self) -> int:
        """The file's offset: the system's for a file, counted here for a pipe."""
        return os.lseek(self._fd, 0, os.SEEK_CUR) if self._regular else self._offset

    def _complete(self) -> None:
        """Write what of the last buffer is not in the file yet: the file offset says
        how far it got, wherever an exception (a signal) came in between."""
        try:
            while self._buffer:
                done = self._tell() - self._base
                if done >= len(self._buffer):
                    rows, last = self._pending
                    self._buffer = b""
                    self.rows += rows
                    self.last_time = last if rows else self.last_time
                    break
                self._offset += os.write(self._fd, memoryview(self._buffer)[done:])
        except OSError as exc:  # a full disk, say
            raise OutputError.of(self.path, exc) from None

    def _messages(self) -> dict:
        return {} if self.messages is None else {"messages": self.messages.summary()}

    def update_meta(self, fields):
        """Add ``fields`` to the sidecar, written again at once (still running)."""
        self._meta.update(fields)
        if self._fd is not None:
            self._write_sidecar(status="running", pid=os.getpid())

    def _write_sidecar(self, **extra):
        write_json(self.sidecar, {"columns": self._columns, **self._meta, **extra})


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (a temporary file beside it, renamed
    over it): a reader sees the old file or the new one, never a part. Non-finite
    numbers are written as null (JSON has none), NumPy scalars as numbers."""
    text = json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n"
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with writing(path):
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def _jsonable(obj):
    """``obj`` with what JSON cannot hold made plain: NaN and infinities None, NumPy
    scalars and arrays Python numbers and lists, anything else unknown its str."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return str(obj)


def _ending(error) -> dict:
    """The sidecar's fields for how a run ended (``error`` None: completed)."""
    from .interrupts import Interrupted

    if error is None:
        return {"status": "completed"}
    if isinstance(error, KeyboardInterrupt):
        name = error.signal_name if isinstance(error, Interrupted) else "SIGINT"
        return {"status": "interrupted", "signal": name, "error": f"interrupted by {name}"}
    return {"status": "failed", "error": str(error)}


#: the (device, inode) of every CSV a run of this process holds: a POSIX lock does not
#: keep out another thread of the same process
_claimed: set = set()
_claimed_lock = threading.Lock()


def _key(fd: int) -> tuple:
    st = os.fstat(fd)
    return st.st_dev, st.st_ino


#: struct flock of Linux (l_type, l_whence, l_start, l_len, l_pid), for F_GETLK
_FLOCK = "hhxxxxqqixxxx"


def _lock_holder(fd: int) -> int | None:
    """The pid of the process holding a lock on ``fd``'s file (F_GETLK), or None."""
    try:
        query = struct.pack(_FLOCK, fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0)
        l_type, _, _, _, pid = struct.unpack(_FLOCK, fcntl.fcntl(fd, fcntl.F_GETLK, query))
    except (OSError, struct.error):
        return None
    return pid if l_type != fcntl.F_UNLCK and pid > 0 else None


def read_samples(path: str | Path, columns, strings=()) -> np.ndarray:
    """The samples of a run's CSV as the structured array :class:`MemoryRecorder`
    gives (fields ``columns``, float64, the ``strings`` columns objects, their texts):
    the values as written, to the last bit."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    columns, strings = list(columns), set(strings)
    table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
        column_types={c: pa.string() if c in strings else pa.float64() for c in columns},
        include_columns=columns, strings_can_be_null=False, quoted_strings_can_be_null=False))
    out = np.empty(table.num_rows, dtype=np.dtype(
        [(c, object if c in strings else np.float64) for c in columns]))
    for c in columns:
        out[c] = (table.column(c).to_pylist() if c in strings
                  else table.column(c).to_numpy())
    return out


def quoted(text: str) -> str:
    """A String value as a CSV field (RFC 4180): always in double quotes, a quote
    doubled, so a text that looks like a number or holds a comma stays a text."""
    return '"' + str(text).replace('"', '""') + '"'


def sidecar_of(csv: str | Path) -> Path:
    """The JSON sidecar of the CSV file ``csv``: ``run.csv`` -> ``run.json``."""
    return Path(csv).with_suffix(".json")


class MemoryRecorder(Observer):
    """Keep every sample in memory; :attr:`data` is a NumPy structured array.

    Fields are ``time`` and the column names (``"car.a_s"``), float64, but for the
    String variables recorded (the sidecar's ``strings``): objects, their texts.
    """

    def __init__(self, capacity: int = 1024):
        self._capacity = max(1, int(capacity))
        self.columns: list[str] = []
        self.units: dict[str, str] = {}
        self.meta: dict = {}

    def start(self, columns, units, meta):
        self.columns, self.units, self.meta = list(columns), dict(units), dict(meta)
        self._strings = set(meta.get("strings", ()))
        self._rows = np.empty((self._capacity, len(columns) + 1),
                              dtype=object if self._strings else np.float64)
        self._n = 0

    def observe(self, t, values):
        if self._n == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        row = self._rows[self._n]
        row[0] = t
        row[1:] = values
        self._n += 1

    def observe_block(self, times, rows):
        n, k = self._n, len(times)
        while n + k > len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        self._rows[n:n + k, 0] = times
        self._rows[n:n + k, 1:] = rows
        self._n = n + k

    @property
    def data(self) -> np.ndarray:
        strings = getattr(self, "_strings", set())
        dtype = np.dtype([(name, object if name in strings else np.float64)
                          for name in ["time", *self.columns]])
        out = np.empty(self._n, dtype=dtype)
        for i, name in enumerate(dtype.names):
            out[name] = self._rows[:self._n, i]
        return out


class ProgressBar(Observer):
    """A tqdm bar over simulated time, only when ``stream`` (stderr) is a terminal."""

    def __init__(self, stop: float, start: float = 0.0, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.start_time, self.stop = start, stop
        self._bar = None

    def start(self, columns, units, meta):
        if not getattr(self.stream, "isatty", lambda: False)():
            return
        from tqdm import tqdm

        self._bar = tqdm(total=self.stop - self.start_time, unit="s", file=self.stream,
                         bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
        self._shown = self.start_time

    def observe(self, t, values):
        if self._bar is not None and t - self._shown >= 0.01 * (self.stop - self.start_time):
            self._bar.update(t - self._shown)
            self._shown = t

    def observe_block(self, times, rows):
        if len(times):
            self.observe(float(times[-1]), rows[-1])

    def finish(self, error):
        if self._bar is not None:
            self._bar.update(max(0.0, self.stop - self._shown) if error is None else 0.0)
            self._bar.close()

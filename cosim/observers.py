"""Observers of a run: CSV + JSON sidecar, an in-memory recorder, a progress bar.

An observer has three methods, called by :class:`cosim.execution.Execution`:
``start(columns, units, meta)`` before the first sample, ``observe(t, values)`` at every
communication point (``values`` is reused by the caller: copy it to keep it) and
``finish(error)`` at the end, with the exception that ended the run or ``None``. The
samples after the first come in blocks, ``observe_block(times, rows)`` (row ``k`` the
values at ``times[k]``; reused too), which :class:`Observer` passes on to ``observe``
one sample at a time; an observer that can take a block at once overrides it.
"""
from __future__ import annotations

import json
import sys
import time as _time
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

    def finish(self, error: BaseException | None) -> None:
        pass


class CsvRecorder(Observer):
    """Write ``time`` and one column per variable AS THE RUN GOES, plus a JSON sidecar.

    Rows are flushed at least every ``flush_interval`` seconds of wall time and at the
    end, also when the run fails, so a failed run keeps what it computed. Values are
    written as ``repr`` (exact), a negative zero as ``0.0``. The sidecar
    ``<file>.json`` holds each column's unit and the run's provenance (``meta``); after
    the run it also says whether the run completed and, if not, why.

    A file that cannot be written (either of the two, or a parent directory; a full
    disk) raises :class:`~cosim.errors.OutputError` naming it.
    """

    def __init__(self, path: str | Path, flush_interval: float = 0.5):
        self.path = Path(path)
        self.sidecar = sidecar_of(self.path)
        if self.sidecar == self.path:
            raise OutputError(path, "the CSV file would be its own JSON sidecar; "
                                    "give it another suffix (.csv)")
        self.flush_interval = flush_interval
        self._file = None

    def check(self) -> None:
        """Raise the :class:`~cosim.errors.OutputError` that writing the CSV or its
        sidecar is certain to meet (:func:`~cosim.errors.check_writable`), before a run."""
        check_writable(self.path)
        check_writable(self.sidecar)

    def start(self, columns, units, meta):
        with writing(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", encoding="utf-8", newline="")
            self._file.write(",".join(["time", *columns]) + "\n")
            self._file.flush()
        self._last_flush = _time.monotonic()
        self._meta = {"columns": {"time": "s", **{c: units.get(c, "") for c in columns}},
                      **meta}
        try:
            self._write_sidecar(status="running")
        except BaseException:
            self._close()
            raise

    def observe(self, t, values):
        try:
            # + 0.0 makes a -0.0 (an FMU's -(0.0 * k), say) the 0.0 it means
            self._file.write(repr(float(t) + 0.0) + ","
                             + ",".join(map(repr, (values + 0.0).tolist())) + "\n")
            now = _time.monotonic()
            if now - self._last_flush > self.flush_interval:
                self._file.flush()
                self._last_flush = now
        except OSError as exc:  # a full disk, say
            raise OutputError.of(self.path, exc) from None

    def finish(self, error):
        if self._file is None:
            return
        self._close()
        if error is None:
            self._write_sidecar(status="completed")
        else:
            self._write_sidecar(status="failed", error=str(error))

    def _close(self):
        file, self._file = self._file, None
        with writing(self.path):
            file.close()  # closed also when its last flush fails

    def _write_sidecar(self, **extra):
        text = json.dumps({**self._meta, **extra}, indent=2, default=str) + "\n"
        with writing(self.sidecar):
            self.sidecar.write_text(text, encoding="utf-8")


def sidecar_of(csv: str | Path) -> Path:
    """The JSON sidecar of the CSV file ``csv``: ``run.csv`` -> ``run.json``."""
    return Path(csv).with_suffix(".json")


class MemoryRecorder(Observer):
    """Keep every sample in memory; :attr:`data` is a NumPy structured array.

    Fields are ``time`` and the column names (``"car.a_s"``), all float64.
    """

    def __init__(self, capacity: int = 1024):
        self._capacity = max(1, int(capacity))
        self.columns: list[str] = []
        self.units: dict[str, str] = {}
        self.meta: dict = {}

    def start(self, columns, units, meta):
        self.columns, self.units, self.meta = list(columns), dict(units), dict(meta)
        self._rows = np.empty((self._capacity, len(columns) + 1))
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
        dtype = np.dtype([(name, np.float64) for name in ["time", *self.columns]])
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

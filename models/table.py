"""Time tables read from CSV: measured road or manoeuvre data, recorded demands.

The paper drove its half car with measured (scaled) car data (docs/physics.md §6); a
Table replays such data, interpolated linearly in time and held at the ends.
"""
from __future__ import annotations

import csv
from bisect import bisect_right
from pathlib import Path

import numpy as np


class TableError(ValueError):
    """A malformed table file; the message is one line naming the file."""


class Table:
    """Columns of data against a strictly increasing time, linearly interpolated.

    Parameters
    ----------
    time : array_like, shape (n,)
        Strictly increasing time, s.
    data : array_like, shape (n, m)
        One column per signal, in its own unit.
    columns : sequence of str
        Names of the m data columns.
    time_name : str
        Name of the time column.

    Attributes
    ----------
    columns : tuple of str
        Names of the data columns (time excluded), in file order.
    """

    def __init__(self, time, data, columns, time_name="time", source="table"):
        t = np.asarray(time, dtype=float).ravel()
        d = np.asarray(data, dtype=float).reshape(t.size, -1)
        if t.size == 0:
            raise TableError(f"{source}: no data rows")
        if d.shape[1] != len(columns):
            raise TableError(f"{source}: {len(columns)} column names for {d.shape[1]} columns")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(d))):
            raise TableError(f"{source}: values must be finite numbers")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise TableError(f"{source}: time is not strictly increasing at t = {t[bad[0] + 1]}")
        self.columns = tuple(columns)
        self.time_name = time_name
        self.time = t
        self.data = d
        self._t = t.tolist()  # bisect on a list is the fast path for one time per call
        self._slope = np.diff(d, axis=0) / np.diff(t)[:, None] if t.size > 1 else d[:0]

    @classmethod
    def from_csv(cls, path):
        """Read a CSV with a header row, time (s) in the first column.

        Raises
        ------
        TableError
            One line naming the file (and line) for a missing file, a missing or
            short header, a row of the wrong length, a non-number, or time that
            does not strictly increase.
        """
        path = Path(path)
        try:
            with open(path, newline="") as f:
                rows = [(i, r) for i, r in enumerate(csv.reader(f), 1)
                        if r and any(c.strip() for c in r)]
        except OSError as exc:
            raise TableError(f"{path}: cannot read ({exc.strerror})") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise TableError(f"{path}: not a CSV file ({exc})") from None
        if not rows:
            raise TableError(f"{path}: empty file, expected a header row")
        header = [c.strip() for c in rows[0][1]]
        if len(header) < 2:
            raise TableError(f"{path}: header needs a time column and at least one data column")
        values = []
        for line, row in rows[1:]:
            if len(row) != len(header):
                raise TableError(f"{path}: line {line} has {len(row)} values, "
                                 f"header has {len(header)}")
            try:
                values.append([float(c) for c in row])
            except ValueError:
                raise TableError(f"{path}: line {line} holds a value that is not a number") from None
        if not values:
            raise TableError(f"{path}: header but no data rows")
        a = np.array(values)
        return cls(a[:, 0], a[:, 1:], header[1:], header[0], source=str(path))

    def value(self, t):
        """All data columns at time t (s), linear between rows, held beyond the ends.

        Returns
        -------
        ndarray, shape (m,)
            A new array, in the columns' units.
        """
        t = float(t)
        if t <= self._t[0]:
            return self.data[0].copy()
        if t >= self._t[-1]:
            return self.data[-1].copy()
        i = bisect_right(self._t, t) - 1
        return self.data[i] + (t - self._t[i]) * self._slope[i]

"""Table unit: columns of a CSV file against time, linearly interpolated.

FMI variables are fixed when the FMU is built, so the unit has a fixed set of outputs
``y[1]`` .. ``y[8]``: ``y[k]`` is data column k of the file (CSV column k + 1, time
being the first). ``n_columns`` tells how many the file has.

An FMU cannot know which of its outputs a system connects, so the system says how many
it reads: ``min_columns`` = k makes a file with fewer than k data columns an error at
initialization (naming the file, its number of columns and the first output without
one). Outputs past the file's last column are NaN, not 0: a value of a column that does
not exist is not a number, and a NaN that reaches a unit shows in everything downstream
where a 0 would pass for data.

The file is a String parameter: an absolute path, or a relative one, looked up in the
current directory of the process first and then in the FMU's resources directory.
"""
import math
import os
from pathlib import Path
from urllib.parse import unquote, urlparse

from models.table import Table as TableModel
from fmus.base import (UnitError, UnitSlave, calculated_parameter, output, parameter)

N_OUTPUTS = 8


def _resources_dir(resources):
    """The resources directory as a path (the loader may pass a file URI)."""
    if resources and str(resources).startswith("file:"):
        return Path(unquote(urlparse(str(resources)).path))
    return Path(resources or ".")


def resolve(file, resources):
    """The path ``file`` names: as is if absolute, else the first existing of
    ``cwd/file`` and ``resources/file``.

    Raises
    ------
    UnitError
        Without the instance name: ``file`` is relative and in neither place (the
        message names both).
    """
    path = Path(file)
    if path.is_absolute():
        return path
    tried = [Path(os.getcwd()) / path, _resources_dir(resources) / path]
    for candidate in tried:
        if candidate.is_file():
            return candidate
    raise UnitError(f"file '{file}' not found: not in the current directory ({tried[0]}) "
                    f"nor in the FMU resources ({tried[1]})")


def _plural(n):
    return f"{n} data column" + ("" if n == 1 else "s")


class Table(UnitSlave):
    """FMU ``Table``: ``y[k](t)`` from the CSV ``file``."""

    DESCRIPTION = ("Time table from a CSV file (header row, time in s first), linear "
                   "interpolation, held at the ends: measured road or manoeuvre data, "
                   "recorded force demands")
    VARIABLES = (
        parameter("file", "", None, "CSV file: an absolute path, or a relative one looked "
                  "up in the current directory of the process, then in the FMU resources",
                  type="String"),
        parameter("min_columns", 0, None, "Data columns the file must have at least: the "
                  f"highest k of the y[k] the system reads (1..{N_OUTPUTS}); fewer is an "
                  "error at initialization. 0: no check", type="Integer", min=0,
                  max=N_OUTPUTS),
        calculated_parameter("n_columns", None, "Number of data columns in the file",
                             type="Integer", min=0),
    ) + tuple(output(f"y[{k}]", None, f"Data column {k} of the file (CSV column {k + 1}),"
                     " in that column's unit; NaN if the file has no such column")
              for k in range(1, N_OUTPUTS + 1))

    def build(self):
        name = self.instance_name
        if not self.file:
            raise UnitError(f"{name}: parameter 'file' is empty")
        if not 0 <= self.min_columns <= N_OUTPUTS:
            raise UnitError(f"{name}: min_columns must be 0 .. {N_OUTPUTS} (the outputs "
                            f"y[1] .. y[{N_OUTPUTS}]), got {self.min_columns}")
        try:
            path = resolve(self.file, self.resources)
            self.model = TableModel.from_csv(path)
        except ValueError as e:
            raise UnitError(f"{name}: {e}") from None
        n = self.n_columns = len(self.model.columns)
        if n < self.min_columns:
            raise UnitError(f"{name}: {path} has {_plural(n)}, but min_columns = "
                            f"{self.min_columns}: y[{n + 1}] has no column")
        if n > N_OUTPUTS:
            self.log(f"{name}: {path} has {n} data columns; "
                     f"only the first {N_OUTPUTS} are outputs")
        self._present = [f"y_{k + 1}" for k in range(min(n, N_OUTPUTS))]
        for k in range(n, N_OUTPUTS):
            setattr(self, f"y_{k + 1}", math.nan)

    def compute_outputs(self):
        for attr, value in zip(self._present, self.model.value(self.time).tolist()):
            setattr(self, attr, value)

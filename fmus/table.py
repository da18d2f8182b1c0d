"""Table unit: columns of a CSV file against time, linearly interpolated.

FMI variables are fixed when the FMU is built, so the unit has a fixed set of outputs
``y[1]`` .. ``y[8]``: ``y[k]`` is data column k of the file (CSV column k + 1, time
being the first); outputs past the file's last column stay 0. ``n_columns`` tells how
many are in use. The file is a String parameter: an absolute path, or one relative to
the FMU's resources directory.
"""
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


class Table(UnitSlave):
    """FMU ``Table``: ``y[k](t)`` from the CSV ``file``."""

    DESCRIPTION = ("Time table from a CSV file (header row, time in s first), linear "
                   "interpolation, held at the ends: measured road or manoeuvre data, "
                   "recorded force demands")
    VARIABLES = (
        parameter("file", "", None, "CSV file: absolute, or relative to the FMU "
                  "resources", type="String"),
        calculated_parameter("n_columns", None, "Number of data columns in the file",
                             type="Integer", min=0),
    ) + tuple(output(f"y[{k}]", None, f"Data column {k} of the file (CSV column {k + 1}),"
                     " in that column's unit; 0 if absent")
              for k in range(1, N_OUTPUTS + 1))

    def build(self):
        if not self.file:
            raise UnitError(f"{self.instance_name}: parameter 'file' is empty")
        path = Path(self.file)
        if not path.is_absolute():
            path = _resources_dir(self.resources) / path
        try:
            self.model = TableModel.from_csv(path)
        except ValueError as e:
            raise UnitError(f"{self.instance_name}: {e}") from None
        self.n_columns = len(self.model.columns)
        if self.n_columns > N_OUTPUTS:
            self.log(f"{self.instance_name}: {path} has {self.n_columns} data columns; "
                     f"only the first {N_OUTPUTS} are outputs")

    def compute_outputs(self):
        values = self.model.value(self.time)
        for k in range(N_OUTPUTS):
            setattr(self, f"y_{k + 1}", float(values[k]) if k < values.size else 0.0)

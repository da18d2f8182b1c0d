"""The study's results: one Parquet table, one row per case, kept as the cases finish.

The table's layout is the contract with ``cosim view`` (TEAM.md, "Study results
table"): ``case``, ``status``, ``error``, ``wall_s``, ``worker``, ``traces``, then a
``param.<component.variable>`` column per case parameter (typed as the FMU variable)
and a ``kpi.<name>`` column per KPI (float64, NaN for a failed case); the schema's
metadata key ``pneusim.study`` holds the study's description as JSON.

A Parquet file cannot be appended to, so each finished row goes at once to a journal
beside the table (``<table>.journal``, one JSON line per row, flushed: a crashed study
keeps every case it finished), and the table is rewritten from all rows, atomically
(a temporary file, then ``os.replace``), at most every ``flush_interval`` seconds and
at the end; the journal is then emptied. Opening a table again reads both, so a study
that stopped for any reason resumes with every finished case.
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from ..errors import StudyError, writing

META_KEY = b"pneusim.study"
RUN_KEY = b"pneusim.run"
FIXED = ("case", "status", "error", "wall_s", "worker", "traces")


def arrow_type(fmi_type: str):
    """The Parquet column type of a case parameter of FMI type ``fmi_type``."""
    import pyarrow as pa

    return {"Real": pa.float64(), "Integer": pa.int64(), "Enumeration": pa.int64(),
            "Boolean": pa.bool_()}.get(fmi_type, pa.string())


class ResultsTable:
    """The table at ``path`` for a study whose rows have ``param_types`` (name ->
    FMI type) and ``kpis`` (names); ``info`` is the ``pneusim.study`` metadata, whose
    ``study_sha256`` must match a table that is resumed."""

    def __init__(self, path, info: dict, param_types: dict, kpis, flush_interval=2.0):
        self.path = Path(path)
        self.journal = self.path.with_name(self.path.name + ".journal")
        self.traces_dir = self.path.with_name(self.path.stem + "_traces")
        self.info, self.param_types, self.kpis = info, dict(param_types), list(kpis)
        self.flush_interval = flush_interval
        self.rows: dict[int, dict] = {}
        self._file = None
        self._last = time.monotonic()
        self._dirty = False

    # -- opening -----------------------------------------------------------------
    def open(self, fresh: bool = False) -> dict[int, dict]:
        """Read what an earlier run of the same study left (unless ``fresh``: start
        over), open the journal; returns the rows by case."""
        if fresh:
            for p in (self.path, self.journal):
                with writing(p):
                    p.unlink(missing_ok=True)
        if self.path.exists():
            self._read_table()
        if self.journal.exists():
            self._read_journal()
        with writing(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self.flush(force=True)  # the journal's rows are in the table now
        with writing(self.journal):
            self._file = open(self.journal, "w", encoding="utf-8")
        return dict(self.rows)

    def _read_table(self):
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(self.path)
        except (pa.ArrowInvalid, OSError) as exc:
            raise StudyError(f"{self.path}: not a study table "
                             f"({str(exc).splitlines()[0]}); give another --out or --fresh") from None
        raw = (table.schema.metadata or {}).get(META_KEY)
        old = json.loads(raw) if raw else {}
        self._check_same(old.get("study_sha256"))
        for row in table.to_pylist():
            self.rows[int(row["case"])] = row

    def _read_journal(self):
        with open(self.journal, encoding="utf-8") as f:
            lines = f.read().splitlines()
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except ValueError:
                if i == len(lines) - 1:  # the line being written when the study stopped
                    break
                raise StudyError(f"{self.journal}: line {i + 1} is not JSON") from None
            if i == 0 and "study_sha256" in row:
                self._check_same(row["study_sha256"])
                continue
            self.rows[int(row["case"])] = row

    def _check_same(self, digest):
        if digest != self.info["study_sha256"]:
            raise StudyError(f"{self.path}: written by another study (or another version "
                             "of its file or system); give another --out, or --fresh to "
                             "start over")

    # -- rows --------------------------------------------------------------------
    def add(self, row: dict) -> None:
        """Keep ``row`` (a finished case; a case seen before is replaced)."""
        row = self._normal(row)
        self.rows[row["case"]] = row
        with writing(self.journal):
            if self.journal.stat().st_size == 0:
                self._file.write(json.dumps({"study_sha256": self.info["study_sha256"]}) + "\n")
            self._file.write(json.dumps(row) + "\n")
            self._file.flush()
        self._dirty = True
        self.flush()

    def _normal(self, row):
        out = {k: row.get(k) for k in FIXED}
        out["case"] = int(out["case"])
        for name in self.param_types:
            out[f"param.{name}"] = row.get(f"param.{name}")
        for name in self.kpis:
            v = row.get(f"kpi.{name}")
            out[f"kpi.{name}"] = math.nan if v is None else float(v)
        return out

    def flush(self, force: bool = False) -> None:
        """Rewrite the table from every row, if due (or ``force``)."""
        if not force and (not self._dirty or time.monotonic() - self._last < self.flush_interval):
            return
        import pyarrow.parquet as pq

        table = self.arrow()
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with writing(self.path):
            pq.write_table(table, tmp)
            os.replace(tmp, self.path)
            if self._file is not None:
                self._file.truncate(0)
                self._file.seek(0)
        self._last, self._dirty = time.monotonic(), False

    def arrow(self):
        """Every row as a pyarrow Table, by case, with the study's metadata."""
        import pyarrow as pa

        rows = [self.rows[c] for c in sorted(self.rows)]
        fields = [pa.field("case", pa.int64()), pa.field("status", pa.string()),
                  pa.field("error", pa.string()), pa.field("wall_s", pa.float64()),
                  pa.field("worker", pa.string()), pa.field("traces", pa.string())]
        fields += [pa.field(f"param.{n}", arrow_type(t)) for n, t in self.param_types.items()]
        fields += [pa.field(f"kpi.{n}", pa.float64()) for n in self.kpis]
        schema = pa.schema(fields, metadata={META_KEY: json.dumps(self.info).encode()})
        return pa.Table.from_pydict({f.name: [r.get(f.name) for r in rows] for f in fields},
                                    schema=schema)

    def close(self) -> None:
        self.flush(force=True)
        if self._file is not None:
            self._file.close()
            self._file = None
            if self.journal.exists() and self.journal.stat().st_size == 0:
                self.journal.unlink()

    # -- traces --------------------------------------------------------------------
    def write_traces(self, case: int, data, units: dict, sidecar: dict) -> str:
        """One case's time series as ``<table>_traces/case_NNNNNN.parquet``; returns
        its path relative to the table's directory."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.traces_dir / f"case_{case:06d}.parquet"
        names = list(data.dtype.names)
        meta = {"columns": {n: units.get(n, "s" if n == "time" else "") for n in names},
                **sidecar}
        table = pa.table({n: pa.array(data[n], pa.float64()) for n in names},
                         metadata={RUN_KEY: json.dumps(meta, default=str).encode()})
        with writing(path):
            self.traces_dir.mkdir(parents=True, exist_ok=True)
            pq.write_table(table, path)
        return path.relative_to(self.path.parent).as_posix()

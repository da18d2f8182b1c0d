"""``cosim view``: results as self-contained, interactive HTML pages (Plotly inlined).

- a run (``RESULT.csv`` and its JSON sidecar, or a study case's traces ``.parquet``):
  :mod:`cosim.view.run`;
- a study's results table (``STUDY.parquet`` with the ``pneusim.study`` metadata):
  :mod:`cosim.view.study`;
- a markdown document with interactive figures from a figure manifest
  (``figures.json`` + ``figdata.npz`` beside it, e.g. the paper's report), or the
  directory that holds it (``cosim view out/paper``): :mod:`cosim.view.document`.

Each page works from disk without a server or a network: the browser makes no request
but for the file itself.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import ResultError, check_writable
from .page import write_page


def default_out(path) -> Path:
    """``out/run.csv`` -> ``out/run.html``."""
    return Path(path).with_suffix(".html")


def view(path, out=None) -> Path:
    """Write the page of the result ``path`` (by suffix: ``.csv``, ``.parquet``,
    ``.md``; a directory: the report in it, :func:`report_in`) to ``out`` (default:
    beside it, ``.html``); return the page's path."""
    path = Path(path)
    if path.is_dir():
        path = report_in(path)
    out = Path(out) if out is not None else default_out(path)
    if out.resolve() == path.resolve():
        raise ResultError(f"{path}: the page would overwrite its result; give --out")
    check_writable(out)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        from . import run

        return write_page(out, run.page(run.read_csv(path)))
    if suffix == ".parquet":
        from . import study

        return study.write(path, out)
    if suffix == ".md":
        from . import document

        return document.write(path, out)
    raise ResultError(f"{path}: expected a result .csv, a study or traces .parquet, "
                      f"or a report .md")


def report_in(directory) -> Path:
    """The report of a report directory (``pneusim paper --out DIR``): its one ``.md``,
    or ``report.md`` among several."""
    directory = Path(directory)
    docs = sorted(directory.glob("*.md"))
    if len(docs) == 1:
        return docs[0]
    if directory / "report.md" in docs:
        return directory / "report.md"
    has = f"it holds {', '.join(p.name for p in docs)}" if docs else "it holds no .md"
    raise ResultError(f"{directory}: a directory, and no report in it to show ({has}); "
                      "give the .md")


__all__ = ["view", "default_out", "report_in"]

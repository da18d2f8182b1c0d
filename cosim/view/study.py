"""The page of a study: its cases as a sortable table, a scatter of any two KPIs
with the Pareto front of the study's objectives, and a page per case whose traces
were kept (the run page of :mod:`cosim.view.run`), opened by clicking the case.

Reads the study results table of docs/viewer.md (one row per case; ``param.*`` and
``kpi.*`` columns; the ``pneusim.study`` JSON in the Parquet schema's metadata).
"""
from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import ResultError
from . import run as runpage
from .page import esc, html_page, write_page

_REQUIRED = ("case", "status")


def read(path):
    """The table and its ``pneusim.study`` metadata (``None`` for a traces file)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        raise ResultError(f"{path}: no such result file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise ResultError(f"{path}: not a Parquet file ({str(exc).splitlines()[0]})") from None
    raw = (table.schema.metadata or {}).get(b"pneusim.study")
    if raw is None:
        return table, None
    try:
        info = json.loads(raw)
    except ValueError as exc:
        raise ResultError(f"{path}: metadata pneusim.study is not JSON ({exc})") from None
    missing = [c for c in _REQUIRED if c not in table.column_names]
    if missing:
        raise ResultError(f"{path}: a study table needs a {missing[0]!r} column")
    return table, info


def pareto(objectives: np.ndarray, directions) -> np.ndarray:
    """Whether each row of ``objectives`` (cases × objectives) is on the Pareto front:
    no other case is at least as good in every objective and better in one. Rows with
    a NaN are not on it. ``directions``: ``"minimize"`` or ``"maximize"`` per column."""
    sign = np.array([1.0 if d == "minimize" else -1.0 for d in directions])
    cost = np.asarray(objectives, dtype=float) * sign
    ok = np.all(np.isfinite(cost), axis=1)
    front = np.zeros(len(cost), dtype=bool)
    idx = np.flatnonzero(ok)
    c = cost[idx]
    for j, row in enumerate(c):
        dominated = np.all(c <= row, axis=1) & np.any(c < row, axis=1)
        front[idx[j]] = not dominated.any()
    return front


def _column(table, name):
    col = table.column(name)
    return col.to_pylist()


def write(path, out) -> Path:
    """Write the page of ``path`` (a study table, or one case's traces file) to
    ``out``; a study's kept traces get their pages in ``<out stem>_cases/``."""
    path, out = Path(path), Path(out)
    table, info = read(path)
    if info is None:
        if b"pneusim.run" in (table.schema.metadata or {}) or "time" in table.column_names:
            return write_page(out, runpage.page(runpage.read_parquet(path, table)))
        raise ResultError(f"{path}: neither a study table (metadata pneusim.study) nor a "
                          "case's traces (metadata pneusim.run)")
    cases = [int(c) for c in _column(table, "case")]
    traces = (_column(table, "traces") if "traces" in table.column_names
              else [None] * len(cases))
    hrefs = []
    case_dir = out.with_name(out.stem + "_cases")
    for case, rel in zip(cases, traces):
        href = None
        if rel:
            src = path.parent / rel
            if src.is_file():
                page = case_dir / f"case_{case}.html"
                name = info.get("name") or path.stem
                write_page(page, runpage.page(runpage.read_parquet(src),
                                              title=f"{name}: case {case}"))
                href = f"{case_dir.name}/{page.name}"
            else:
                warnings.warn(f"{path}: case {case}: traces {rel} not found")
        hrefs.append(href)
    return write_page(out, page_html(path, table, info, hrefs))


def page_html(path, table, info, hrefs) -> str:
    """The study's page (``hrefs``: each case's page, or None)."""
    names = table.column_names
    kpis = [n[4:] for n in names if n.startswith("kpi.")]
    params = [n[6:] for n in names if n.startswith("param.")]
    kinfo = info.get("kpis") or {}
    pinfo = info.get("params") or {}
    objectives = [o for o in info.get("objectives") or [] if o.get("kpi") in kpis]
    cols = {n: _column(table, n) for n in names}
    kval = {k: np.array([np.nan if v is None else float(v) for v in cols[f"kpi.{k}"]])
            for k in kpis}
    status = [str(s) for s in cols["status"]]
    done = np.array([s == "done" for s in status])
    front = np.zeros(len(status), dtype=bool)
    if objectives:
        obj = np.column_stack([kval[o["kpi"]] for o in objectives])
        obj[~done] = np.nan
        front = pareto(obj, [o.get("direction", "minimize") for o in objectives])
    data = {
        "kind": "study", "name": info.get("name") or Path(path).stem,
        "cases": [int(c) for c in cols["case"]], "status": status,
        "kpis": [{"name": k, "unit": (kinfo.get(k) or {}).get("unit", ""),
                  "description": (kinfo.get(k) or {}).get("description", ""),
                  "values": [None if not math.isfinite(v) else v for v in kval[k]]}
                 for k in kpis],
        "params": [{"name": p, "unit": (pinfo.get(p) or {}).get("unit", ""),
                    "values": cols[f"param.{p}"]} for p in params],
        "objectives": objectives, "pareto": front.tolist(), "href": hrefs,
    }
    title = f"{data['name']} — cosim view"
    body = f"""<div class="study">
<h1>{esc(title)}</h1>
{_summary(info, status, front, hrefs)}
<div class="controls">x <select id="xsel"></select> y <select id="ysel"></select>
<span id="clicked"></span></div>
<div id="scatter"></div>
<h2>Cases</h2>
{_cases_table(names, cols, front, hrefs, kinfo, pinfo)}
<h2>Study</h2>
{runpage.provenance_html({k: v for k, v in info.items()
                          if k not in ("kpis", "params", "objectives", "name")}, str(path))}
</div>"""
    return html_page(title, body, data, ("study.js",))


def _summary(info, status, front, hrefs) -> str:
    failed = sum(s != "done" for s in status)
    objectives = ", ".join(f"{o['kpi']} ({o.get('direction', 'minimize')})"
                           for o in info.get("objectives") or []) or "none"
    return (f'<p class="note">{len(status)} cases, {failed} failed; objectives: '
            f"{esc(objectives)}; {int(front.sum())} on the Pareto front (highlighted); "
            f"{sum(h is not None for h in hrefs)} with traces (click a point or a case "
            "number to open them). Click a column's header to sort.</p>")


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "NaN" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def _cases_table(names, cols, front, hrefs, kinfo, pinfo) -> str:
    order = (["case", "status"] + [n for n in names if n.startswith("param.")]
             + [n for n in names if n.startswith("kpi.")]
             + [n for n in ("wall_s", "worker", "error") if n in names])

    def head(n):
        unit = ((kinfo.get(n[4:]) or {}).get("unit") if n.startswith("kpi.")
                else (pinfo.get(n[6:]) or {}).get("unit") if n.startswith("param.") else None)
        return f'<th data-key="{esc(n)}">{esc(n)}' + (f" [{esc(unit)}]" if unit else "") + "</th>"

    rows = []
    for r in range(len(cols["case"])):
        cells = []
        for n in order:
            v = cols[n][r]
            sort = v if isinstance(v, (int, float)) and not isinstance(v, bool) else None
            text = esc(_fmt(v))
            if n == "case" and hrefs[r]:
                text = f'<a href="{esc(hrefs[r])}" target="_blank">{text}</a>'
            attr = "" if sort is None or (isinstance(sort, float) and math.isnan(sort)) \
                else f' data-v="{sort!r}"'
            cells.append(f"<td{attr}>{text}</td>")
        cls = " ".join(c for c, on in (("pareto", front[r]),
                                       ("failed", cols["status"][r] != "done")) if on)
        rows.append(f'<tr data-case="{cols["case"][r]}" class="{cls}">' + "".join(cells) + "</tr>")
    return ('<table class="cases" id="cases"><thead><tr>' + "".join(head(n) for n in order)
            + "</tr></thead><tbody>" + "".join(rows) + "</tbody></table>")

"""The page of one run: every signal, grouped by unit, in linked panels.

A run is read from its CSV and JSON sidecar (``cosim run --out``), or from a study
case's traces Parquet file (the sidecar in its metadata key ``pneusim.run``). Panels
group a component's signals by physical unit (one y axis each); all panels share the
time axis. Angles are shown in degrees.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ResultError
from ..observers import sidecar_of
from . import decimate
from .page import esc, f32, f64, html_page

#: sidecar unit -> (unit shown, factor): angles in degrees
_DEGREES = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}


@dataclass
class RunData:
    """What a page shows: ``time`` (s), ``values`` (samples × signals, float32),
    ``names`` (``component.variable``), ``units`` (name -> sidecar unit) and ``meta``
    (the sidecar without its ``columns``)."""

    time: np.ndarray
    values: np.ndarray
    names: list[str]
    units: dict[str, str]
    meta: dict = field(default_factory=dict)
    source: str = ""


def read_csv(path) -> RunData:
    """A run's CSV and its sidecar (a missing sidecar: no units, no provenance)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    path = Path(path)
    if not path.is_file():
        raise ResultError(f"{path}: no such result file")
    try:
        table = pacsv.read_csv(path)
    except pa.ArrowInvalid as exc:
        raise ResultError(f"{path}: not a result CSV ({str(exc).splitlines()[0]})") from None
    meta = {}
    side = sidecar_of(path)
    if side.is_file():
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ResultError(f"{side}: not a JSON sidecar ({exc})") from None
        if not isinstance(meta, dict):
            raise ResultError(f"{side}: not a JSON sidecar (expected an object)")
    return _from_table(table, meta, str(path))


def read_parquet(path, table=None) -> RunData:
    """A study case's traces file: ``time`` and ``component.variable`` columns, the
    run's sidecar JSON in the metadata key ``pneusim.run``."""
    import pyarrow.parquet as pq

    if table is None:
        table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(b"pneusim.run")
    try:
        meta = json.loads(raw) if raw else {}
    except ValueError as exc:
        raise ResultError(f"{path}: metadata pneusim.run is not JSON ({exc})") from None
    return _from_table(table, meta, str(path))


def _from_table(table, meta: dict, source: str) -> RunData:
    names = table.column_names
    if not names or names[0] != "time":
        raise ResultError(f"{source}: the first column must be 'time', not "
                          f"{names[0] if names else 'nothing'!r}")
    time = _numeric(table.column(0), source, "time").astype(np.float64)
    if len(time) == 0:
        raise ResultError(f"{source}: no samples")
    texts = set(meta.get("strings") or ())   # String columns (the sidecar's): no curve
    signals = [n for n in names[1:] if n not in texts]
    values = np.empty((len(time), len(signals)), dtype=np.float32)
    for j, name in enumerate(signals):
        values[:, j] = _numeric(table.column(name), source, name)
    columns = meta.get("columns") if isinstance(meta.get("columns"), dict) else {}
    units = {n: str(columns.get(n) or "") for n in signals}
    meta = {k: v for k, v in meta.items() if k != "columns"}
    return RunData(time, values, signals, units, meta, source)


def _numeric(column, source, name) -> np.ndarray:
    import pyarrow as pa

    if pa.types.is_boolean(column.type):
        column = column.cast(pa.int8())
    if not (pa.types.is_integer(column.type) or pa.types.is_floating(column.type)):
        raise ResultError(f"{source}: column {name!r} is not numeric ({column.type})")
    return column.to_numpy(zero_copy_only=False).astype(np.float64)


def shown_unit(unit: str) -> tuple[str, float]:
    """The unit a signal is shown in and the factor from the sidecar's unit."""
    if unit in _DEGREES:
        return _DEGREES[unit], 180.0 / math.pi
    return unit, 1.0


def panels_of(names, units) -> list[dict]:
    """Panels in column order: one per component and shown unit."""
    panels, index = [], {}
    for i, name in enumerate(names):
        comp = name.partition(".")[0] if "." in name else "(no component)"
        unit = shown_unit(units.get(name, ""))[0]
        key = (comp, unit)
        if key not in index:
            index[key] = len(panels)
            panels.append({"id": f"p{len(panels)}", "comp": comp, "unit": unit,
                           "signals": []})
        panels[index[key]]["signals"].append(i)
    return panels


def page(run: RunData, title: str | None = None, budget: int = decimate.VALUE_BUDGET) -> str:
    """The HTML of the run's page."""
    values = run.values
    factors = np.array([shown_unit(run.units.get(n, ""))[1] for n in run.names],
                       dtype=np.float32)
    if np.any(factors != 1.0):
        values = values * factors
    levels = decimate.pyramid(run.time, values, budget)
    system = run.meta.get("system") if isinstance(run.meta.get("system"), dict) else {}
    title = title or f"{system.get('name') or Path(run.source).stem} — cosim view"
    panels = panels_of(run.names, run.units)
    signals = [{"name": n, "var": n.partition(".")[2] or n,
                "unit": shown_unit(run.units.get(n, ""))[0],
                "from": run.units.get(n, ""),
                "levels": [f32(lv.values[:, j]) for lv in levels]}
               for j, n in enumerate(run.names)]
    data = {"kind": "run", "title": title, "samples": len(run.time),
            "range": [float(run.time[0]), float(run.time[-1])],
            "levels": [{"pairs": lv.pairs, "t": f64(lv.time), "n": len(lv.time)}
                       for lv in levels],
            "signals": signals, "panels": panels,
            "note": decimate.note(levels, len(run.time))}
    body = _body(run, title, panels, data["note"])
    return html_page(title, body, data, ("run.js",))


def _body(run, title, panels, note) -> str:
    comps: dict[str, list] = {}
    for p in panels:
        comps.setdefault(p["comp"], []).append(p)
    fmus = run.meta.get("fmus") if isinstance(run.meta.get("fmus"), dict) else {}
    sections, tree = [], []
    for comp, ps in comps.items():
        fmu = fmus.get(comp, {}).get("path") if isinstance(fmus.get(comp), dict) else None
        label = f' <span class="fmu">{esc(Path(fmu).name)}</span>' if fmu else ""
        sections.append(
            f'<section class="unit" data-comp="{esc(comp)}"><h3>{esc(comp)}{label}</h3>'
            + "".join(f'<div class="panel" id="{p["id"]}" data-comp="{esc(comp)}" '
                      f'data-unit="{esc(p["unit"])}"></div>' for p in ps)
            + "</section>")
        boxes = "".join(
            f'<label class="sig"><input type="checkbox" checked data-signal="{i}"> '
            f'{esc(run.names[i].partition(".")[2] or run.names[i])}'
            f'<span class="u">{esc(_unit_label(run.units.get(run.names[i], "")))}</span></label>'
            for p in ps for i in p["signals"])
        tree.append(f'<details class="comp" open><summary><label><input type="checkbox" '
                    f'checked data-comp="{esc(comp)}"> {esc(comp)}</label></summary>'
                    f'{boxes}</details>')
    return f"""<div id="layout">
<aside id="side">
<h1>{esc(title)}</h1>
<p class="note" id="decimation">{esc(note)}</p>
<input id="filter" type="search" placeholder="filter signals">
<div id="signals">{"".join(tree)}</div>
<h2>Provenance</h2>
<div id="provenance">{provenance_html(run.meta, run.source)}</div>
</aside>
<main id="main">
<div id="overview" class="panel"></div>
{"".join(sections)}
</main>
</div>"""


def _unit_label(unit: str) -> str:
    shown = shown_unit(unit)[0]
    return f"{shown} (from {unit})" if shown != unit else shown


def provenance_html(meta: dict, source: str) -> str:
    """The sidecar as HTML: status, system, timing, FMUs, overrides, warnings and
    messages first, then parameters and versions, then any field not known here."""
    meta = dict(meta)
    rows = [("result", source)]
    status = meta.pop("status", None)
    error = meta.pop("error", None)
    if status is not None:
        rows.append(("status", status + (f": {error}" if error else "")))
    system = meta.pop("system", None)
    if isinstance(system, dict):
        rows += [(f"system {k}", v) for k, v in system.items() if v is not None]
    elif system is not None:
        rows.append(("system", system))
    for key in ("start", "stop", "step", "algorithm"):
        if key in meta:
            rows.append((key, meta.pop(key)))
    out = [_kv(rows)]
    fmus = meta.pop("fmus", None)
    if isinstance(fmus, dict) and fmus:
        out.append("<h4>FMUs</h4>" + _table(
            ["component", "FMU", "GUID"],
            [[c, Path(str(f.get("path", ""))).name, f.get("guid", "")] if isinstance(f, dict)
             else [c, f, ""] for c, f in fmus.items()]))
    for key in ("warnings", "messages"):
        items = meta.pop(key, None)
        if items:
            items = items if isinstance(items, list) else [items]
            out.append(f'<h4>{key} ({len(items)})</h4><ul class="{key}">'
                       + "".join(f"<li>{esc(_text(i))}</li>" for i in items) + "</ul>")
    overrides = meta.pop("overrides", None)
    if overrides:
        out.append("<h4>overrides</h4>" + _kv(list(overrides.items())))
    params = meta.pop("parameters", None)
    if isinstance(params, dict) and params:
        out.append("<h4>parameters</h4>" + "".join(
            f"<details><summary>{esc(c)} ({len(p) if isinstance(p, dict) else 1})</summary>"
            f"{_kv(list(p.items()) if isinstance(p, dict) else [(c, p)])}</details>"
            for c, p in params.items()))
    rates = meta.pop("rates", None)
    if isinstance(rates, dict) and any(str(r) != "1" for r in rates.values()):
        out.append("<h4>rates</h4>" + _kv(list(rates.items())))
    versions = meta.pop("versions", None)
    if isinstance(versions, dict):
        out.append("<h4>versions</h4>" + _kv(list(versions.items())))
    for key, value in meta.items():  # fields added to the sidecar later
        out.append(f"<h4>{esc(key)}</h4><pre>{esc(_text(value))}</pre>")
    return "".join(out)


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value, indent=1, default=str)


def _kv(rows) -> str:
    return '<table class="kv">' + "".join(
        f"<tr><th>{esc(k)}</th><td>{esc(_text(v))}</td></tr>" for k, v in rows) + "</table>"


def _table(header, rows) -> str:
    return ("<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>"
                      for r in rows) + "</table>")

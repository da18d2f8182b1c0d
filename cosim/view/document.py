"""A markdown document as a page, its figures interactive where a manifest says what
they plot.

The manifest (``figures.json`` beside the document, arrays in ``figdata.npz``; the
contract of docs/viewer.md) lists each figure's PNG, title, caption, panels (axes
labels, scales, limits) and series (keys of arrays in the npz), and the time window
it opens zoomed on. An image of the document whose file a manifest figure names is
replaced by that figure drawn with Plotly; any other image is embedded as it is. The
text and the tables are the markdown's own (python-markdown, ``tables`` extension).
"""
from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np

from ..errors import ResultError
from . import decimate
from .page import esc, f64, html_page, write_page

MANIFEST, ARRAYS = "figures.json", "figdata.npz"
#: a series longer than this is drawn from a min/max envelope of half as many pairs
MAX_SERIES = 20_000
_DASH = {"-": "solid", "solid": "solid", "--": "dash", "dashed": "dash", ":": "dot",
         "dotted": "dot", "-.": "dashdot", "dashdot": "dashdot"}
_NO_LINE = {"none", "None", "", " "}  # matplotlib's "no line": markers only
_IMG = re.compile(r'(?:<p>)?\s*<img alt="(?P<alt>[^"]*)" src="(?P<src>[^"]+)"\s*/?>\s*(?:</p>)?')
_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
         ".svg": "image/svg+xml", ".gif": "image/gif"}


def read_manifest(directory) -> tuple[list[dict], dict]:
    """The figures of ``directory/figures.json`` and the arrays of its npz ([], {}
    without a manifest)."""
    directory = Path(directory)
    path = directory / MANIFEST
    if not path.is_file():
        return [], {}
    try:
        figures = json.loads(path.read_text(encoding="utf-8"))["figures"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ResultError(f"{path}: not a figure manifest ({exc})") from None
    npz = directory / ARRAYS
    if not npz.is_file():
        raise ResultError(f"{path}: its arrays {npz} are missing")
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return figures, arrays


def _colour(c):
    if c is None:
        return None
    from matplotlib.colors import to_hex

    try:
        return to_hex(c)
    except ValueError:
        return None


def _array(arrays, key, fig, where):
    if key not in arrays:
        raise ResultError(f"figure {fig}: {where}: array {key!r} not in {ARRAYS}")
    return np.asarray(arrays[key], dtype=np.float64).ravel()


def _series(s, arrays, fig, where) -> dict:
    x, y = _array(arrays, s["x"], fig, where), _array(arrays, s["y"], fig, where)
    if len(x) != len(y):
        raise ResultError(f"figure {fig}: {where}: x has {len(x)} values, y {len(y)}")
    decimated = False
    if len(x) > MAX_SERIES and np.all(np.diff(x) >= 0):
        lv = decimate.envelope(x, y[:, None], MAX_SERIES // 2)
        x, y, decimated = lv.time, lv.values[:, 0].astype(np.float64), True
    style = s.get("linestyle")
    return {"label": s.get("label", ""), "x": f64(x), "y": f64(y),
            "color": _colour(s.get("color")), "dash": _DASH.get(style, "solid"),
            "mode": "markers" if style in _NO_LINE else "lines",
            "decimated": decimated}


def figure_data(fig: dict, arrays: dict) -> dict:
    """One manifest figure as the page draws it (arrays as base64 float64)."""
    fid = fig.get("id", "?")
    panels = []
    for i, p in enumerate(fig.get("panels") or []):
        panels.append({k: p.get(k) for k in ("title", "xlabel", "ylabel", "xlim", "ylim")}
                      | {"xscale": p.get("xscale") or "linear",
                         "yscale": p.get("yscale") or "linear",
                         "series": [_series(s, arrays, fid, f"panel {i} series {j}")
                                    for j, s in enumerate(p.get("series") or [])]})
    return {"id": fid, "png": fig.get("png"), "title": fig.get("title", ""),
            "caption": fig.get("caption", ""), "zoom": fig.get("zoom"), "panels": panels}


def body_html(markdown_text: str, base_dir, figures: list[dict]) -> str:
    """The markdown as HTML, each manifest figure's image replaced by its plot's
    place, every other image embedded as a data: URL."""
    import markdown

    html = markdown.markdown(markdown_text, extensions=["tables", "fenced_code", "sane_lists"])
    by_png = {f["png"]: i for i, f in enumerate(figures) if f.get("png")}

    def image(m):
        src = m.group("src")
        if src in by_png:
            i = by_png[src]
            f = figures[i]
            caption = " ".join(x for x in (f.get("title"), f.get("caption")) if x)
            return (f'<div class="figure" id="fig-{esc(f["id"])}" data-fig="{i}">'
                    f'<div class="plot"></div><div class="caption">{esc(caption)}</div></div>')
        path = Path(base_dir) / src
        mime = _MIME.get(path.suffix.lower())
        if mime and path.is_file() and "://" not in src:
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            return f'<p><img alt="{m.group("alt")}" src="data:{mime};base64,{data}"></p>'
        return f'<p class="note">[image {esc(src)} not found]</p>'

    return _IMG.sub(image, html)


def page_html(markdown_text: str, base_dir, figures: list[dict], arrays: dict,
              title: str | None = None) -> str:
    """The page of a markdown document with interactive figures."""
    first = re.search(r"^#\s+(.+)$", markdown_text, re.MULTILINE)
    title = title or (first.group(1).strip() if first else "report")
    data = {"kind": "document", "figures": [figure_data(f, arrays) for f in figures]}
    body = f'<div class="doc">{body_html(markdown_text, base_dir, figures)}</div>'
    return html_page(title, body, data, ("document.js",))


def write(md_path, out) -> Path:
    """Write the page of the markdown file ``md_path`` (with the figure manifest
    beside it, if there is one) to ``out``."""
    md_path = Path(md_path)
    if not md_path.is_file():
        raise ResultError(f"{md_path}: no such document")
    figures, arrays = read_manifest(md_path.parent)
    text = md_path.read_text(encoding="utf-8")
    return write_page(out, page_html(text, md_path.parent, figures, arrays))

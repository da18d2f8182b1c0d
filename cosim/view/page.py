"""One self-contained HTML file: Plotly inlined, our CSS and JS, the data as JSON.

The page asks for nothing: no CDN, no font, no image from elsewhere. Its Content
Security Policy says so too (``default-src 'none'``), so a browser refuses any request
a future change might add; links to other pages (a study's cases) are navigations,
which the policy leaves alone.
"""
from __future__ import annotations

import base64
import html
import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import ResultError, writing

ASSETS = Path(__file__).with_name("assets")

#: plotly.js compiles some functions at run time, hence 'unsafe-eval'
_CSP = ("default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; "
        "style-src 'unsafe-inline'; img-src data: blob:; font-src data:")


@lru_cache(maxsize=1)
def plotly_js() -> str:
    """The minified plotly.js that the ``plotly`` package ships (inlined in every page)."""
    from importlib.util import find_spec

    spec = find_spec("plotly")  # located, not imported: only its file is needed
    if spec is None or spec.origin is None:
        raise ResultError("cosim view needs the plotly package (pip install plotly)")
    return (Path(spec.origin).parent / "package_data" / "plotly.min.js").read_text(
        encoding="utf-8")


def plotly_version() -> str:
    head = plotly_js()[:200]
    start = head.find("plotly.js v")
    return head[start + 10:].split()[0] if start >= 0 else "unknown"


def asset(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


def f64(array) -> str:
    """``array`` as base64 of little-endian float64 (a ``Float64Array`` in the page)."""
    return base64.b64encode(np.ascontiguousarray(array, dtype="<f8").tobytes()).decode("ascii")


def f32(array) -> str:
    """``array`` as base64 of little-endian float32 (a ``Float32Array`` in the page)."""
    return base64.b64encode(np.ascontiguousarray(array, dtype="<f4").tobytes()).decode("ascii")


def plain(value):
    """``value`` made JSON-safe: numpy scalars to Python, NaN and infinities to None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def script_json(data) -> str:
    """JSON for a ``<script type="application/json">``: no ``</`` can close it early."""
    text = json.dumps(plain(data), separators=(",", ":"), allow_nan=False)
    return (text.replace("</", "<\\/").replace("\u2028", "\\u2028")
            .replace("\u2029", "\\u2029"))


def esc(value) -> str:
    return html.escape(str(value), quote=True)


def html_page(title: str, body: str, data, scripts: tuple[str, ...]) -> str:
    """The whole page: ``body`` (HTML), ``data`` (JSON for the scripts), and the
    assets ``scripts`` after plotly.js and ``common.js``."""
    code = "\n".join(asset(s) for s in ("common.js", *scripts))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{esc(title)}</title>
<style>
{asset("view.css")}
</style>
</head>
<body>
{body}
<script type="application/json" id="cosim-data">{script_json(data)}</script>
<script>
{plotly_js()}
</script>
<script>
{code}
</script>
</body>
</html>
"""


def write_page(path, text: str) -> Path:
    """Write the page; an unwritable path is an :class:`~cosim.errors.OutputError`."""
    path = Path(path)
    with writing(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".part")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    return path

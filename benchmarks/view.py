"""What ``cosim view`` costs for a 64-car, 60 s run: page build, size, load, zoom.

The run is synthetic (building the page does not depend on what the numbers mean):
60,001 samples of 64 copies of the pneumatic quarter car's 26 signals, 1,664 columns,
each a sine and noise. The page is built from the arrays (``cosim.view.run.page``);
reading the CSV is measured on a tenth of the rows (a 60 s CSV is ~2 GB) and scaled.
The page is then opened in Debian's headless Chromium (tests/browser.py): the time to
the first panels drawn, and to a zoom redrawn.

    python -m benchmarks.view [--out out/bench]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

#: the pneumatic quarter car's components, signals per component, and their units
_UNITS = {"road": ["m", "m/s"], "tyre": ["N", "m", ""],
          "car": ["m", "m/s", "m/s2", "m", "m/s", "m/s2", "m", "m/s"], "lqr": ["N"],
          "controller": ["V", "Pa"], "actuator": ["Pa", "K", "N", "N", "kg/s", "kg/s"],
          "reservoir": ["Pa", "kg", "kg", ""]}


def synthetic_run(cars=64, stop=60.0, step=1e-3, seed=0):
    from cosim.view.run import RunData

    n = int(round(stop / step)) + 1
    t = np.arange(n) * step
    names, units = [], {}
    for i in range(1, cars + 1):
        for comp, us in _UNITS.items():
            for j, u in enumerate(us):
                name = f"{comp}_{i}.s{j}"
                names.append(name)
                units[name] = u
    rng = np.random.default_rng(seed)
    values = np.empty((n, len(names)), dtype=np.float32)
    for k in range(len(names)):
        values[:, k] = np.sin(2 * np.pi * (0.2 + 0.01 * k) * t) + 0.05 * rng.standard_normal(n)
    meta = {"system": {"name": f"synthetic_x{cars}"}, "step": step, "status": "completed"}
    return RunData(t, values, names, units, meta, f"synthetic_x{cars}.csv")


def _csv_read_rate(run, rows, tmp: Path):
    """Seconds to read a CSV of the first ``rows`` rows of ``run``, and its bytes."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from cosim.view.run import read_csv

    cols = {"time": run.time[:rows]}
    cols.update({n: run.values[:rows, j].astype(np.float64) for j, n in enumerate(run.names)})
    path = tmp / "slice.csv"
    pacsv.write_csv(pa.table(cols), path)
    t0 = time.perf_counter()
    read_csv(path)
    return time.perf_counter() - t0, path.stat().st_size


def measure(out="out/bench"):
    from cosim.view.page import write_page
    from cosim.view.run import page
    from tests.browser import Browser, available

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run = synthetic_run()
    n, m = run.values.shape
    res = {"samples": n, "signals": m}
    t0 = time.perf_counter()
    html = page(run)
    res["build_s"] = time.perf_counter() - t0
    path = write_page(out / "view_64cars.html", html)
    res["page_mb"] = path.stat().st_size / 1e6
    rows = n // 10
    secs, size = _csv_read_rate(run, rows, out)
    res["csv_slice"] = {"rows": rows, "mb": size / 1e6, "read_s": secs}
    res["csv_full_estimate"] = {"mb": size / 1e6 * n / rows, "read_s": secs * n / rows}
    if available():
        b = Browser()
        try:
            t0 = time.perf_counter()
            b.open(path, timeout=300)
            res["load_s"] = time.perf_counter() - t0
            res["drawn_at_load"] = b.js("return window.cosimView.panels.filter(p => p.drawn).length;")
            res["panels"] = b.js("return window.cosimView.panels.length;")
            b.js("window.__z = null; var t = performance.now();"
                 "window.cosimView.setRange([30, 31]).then(() => window.__z = performance.now() - t);")
            b.wait("window.__z !== null", 120)
            res["zoom_s"] = b.js("return window.__z;") / 1e3
            res["heap_mb"] = b.js("return performance.memory ? performance.memory.usedJSHeapSize / 1e6 : null;")
        finally:
            b.close()
    (out / "view.json").write_text(json.dumps(res, indent=1))
    return res


def section(res) -> str:
    """The markdown of the measurement (results.md)."""
    lines = ["## cosim view: a 64-car, 60 s run", "",
             f"{res['samples']:,} samples × {res['signals']:,} signals (synthetic). "
             f"Page built in {res['build_s']:.1f} s, {res['page_mb']:.1f} MB (4.8 MB of it "
             "plotly.js)."]
    c, e = res["csv_slice"], res["csv_full_estimate"]
    lines.append(f"Reading the CSV: {c['rows']:,} rows ({c['mb']:.0f} MB) in {c['read_s']:.1f} s, "
                 f"so the whole {e['mb'] / 1e3:.1f} GB in about {e['read_s']:.0f} s.")
    if "load_s" in res:
        lines.append(f"Chromium (headless): loaded and the first {res['drawn_at_load']} of "
                     f"{res['panels']} panels drawn in {res['load_s']:.1f} s; a zoom redrawn "
                     f"in {res['zoom_s']:.2f} s; JS heap {res['heap_mb'] or 0:.0f} MB.")
    else:
        lines.append("No Chromium here: load time not measured.")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.view", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/bench")
    args = ap.parse_args(argv)
    print(section(measure(args.out)))


if __name__ == "__main__":
    main()

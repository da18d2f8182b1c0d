"""Inputs of the page tests: example runs (in a fresh process: they load our FMUs), a
study table and a figure manifest written here with pyarrow and numpy."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def run_examples(tree: str, stops: dict, out_dir: str) -> list[str]:
    """Run every ``tree/examples/*.ssd`` for ``stops[prefix]`` s (the first prefix of
    its name); return the CSVs written."""
    import cosim

    out = []
    for ssd in sorted((Path(tree) / "examples").glob("*.ssd")):
        csv = Path(out_dir) / f"{ssd.stem}.csv"
        stop = next(v for k, v in stops.items() if ssd.stem.startswith(k))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cosim.simulate(ssd, stop=stop, out=csv)
        out.append(str(csv))
    return out


def write_traces(path: Path, time, columns: dict, units: dict, meta: dict) -> Path:
    """A case's traces file of the study contract: time and columns, the sidecar
    JSON in the metadata key ``pneusim.run``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({"time": np.asarray(time, float),
                      **{k: np.asarray(v, float) for k, v in columns.items()}})
    side = {"columns": {"time": "s", **units}, **meta}
    table = table.replace_schema_metadata({"pneusim.run": json.dumps(side)})
    pq.write_table(table, path)
    return path


def write_study(directory: Path, n: int = 24, seed: int = 1, kept=(0, 5)) -> Path:
    """A study of ``n`` cases over two parameters with two objectives (minimize
    ``rms_a``, maximize ``margin``) and one more KPI; case 3 failed; the cases in
    ``kept`` have traces."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(seed)
    directory = Path(directory)
    (directory / "traces").mkdir(parents=True, exist_ok=True)
    bs = rng.uniform(1e3, 8e3, n)
    rho = rng.choice([1e-4, 1e-3, 1e-2], n)
    rms = 1.0 / (1 + bs / 2e3) + rng.uniform(0, 0.3, n)
    margin = bs / 1e3 + rng.uniform(0, 2, n)
    travel = rng.uniform(0.01, 0.05, n)
    status = ["done"] * n
    status[3] = "failed"
    rms[3] = margin[3] = travel[3] = np.nan
    traces = [None] * n
    t = np.linspace(0, 1, 201)
    for c in kept:
        traces[c] = f"traces/case_{c}.parquet"
        write_traces(directory / traces[c], t,
                     {"car.z_s": np.sin(2 * np.pi * (c + 1) * t), "car.alpha": 0.1 * t},
                     {"car.z_s": "m", "car.alpha": "rad"},
                     {"system": {"name": "study_case"}, "status": "completed",
                      "parameters": {"car": {"bs": float(bs[c])}}})
    table = pa.table({
        "case": pa.array(np.arange(n), pa.int64()), "status": status,
        "error": [None if s == "done" else "car: step failed" for s in status],
        "wall_s": rng.uniform(1, 3, n), "worker": [f"w{i % 2}" for i in range(n)],
        "traces": pa.array(traces, pa.string()),
        "param.car.bs": bs, "param.lqr.rho": rho,
        "kpi.rms_a": rms, "kpi.margin": margin, "kpi.travel": travel})
    info = {"name": "demo study", "system": "examples/quarter_car_lqr.ssd",
            "system_sha256": "0" * 64,
            "objectives": [{"kpi": "rms_a", "direction": "minimize"},
                           {"kpi": "margin", "direction": "maximize"}],
            "kpis": {"rms_a": {"unit": "m/s2", "description": "body acceleration RMS"},
                     "margin": {"unit": "mm", "description": "travel margin"},
                     "travel": {"unit": "m", "description": "suspension travel"}},
            "params": {"car.bs": {"unit": "N.s/m"}, "lqr.rho": {"unit": ""}},
            "fmus": {"car": {"guid": "{x}", "path": "QuarterCar.fmu"}},
            "versions": {"cosim": "0.1.0"}}
    table = table.replace_schema_metadata({"pneusim.study": json.dumps(info)})
    path = directory / "study.parquet"
    pq.write_table(table, path)
    return path


REPORT_MD = """# Test report

Some *text* with a [link](#x) and `code`.

## Pressure

![Fig 8](fig08_pressure.png)

The pressure follows its demand.

| case | lag, ms | air, g |
|---|---|---|
| step | 12.5 | 0.31 |
| bump | 8.0 | 0.12 |

![Fig 3](fig03_frf.png)

![other](other.png)

- one item
- two items
"""


def write_report(directory: Path) -> Path:
    """A report.md with a manifest of two figures (a pressure figure of two time
    panels opening zoomed on its event, a log-log frequency response) and an image
    that no manifest figure names."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    t = np.arange(0, 2.0005, 1e-3)
    p_des = 100 + 50 * (t > 1.0)
    p = 100 + 50 * (1 - np.exp(-np.clip(t - 1.0, 0, None) / 0.01))
    f = np.geomspace(0.1, 30, 50)
    arrays = {"fig08/0/0/x": t, "fig08/0/0/y": p_des, "fig08/0/1/x": t, "fig08/0/1/y": p,
              "fig08/1/0/x": t, "fig08/1/0/y": p - p_des,
              "fig03/0/0/x": f, "fig03/0/0/y": 1 / (1 + f ** 2),
              "fig03/0/1/x": f, "fig03/0/1/y": 1.1 / (1 + f ** 2)}
    np.savez(directory / "figdata.npz", **arrays)
    manifest = {"figures": [
        {"id": "fig08", "png": "fig08_pressure.png", "title": "Fig 8: pressure",
         "caption": "desired and actual", "zoom": [0.98, 1.06], "panels": [
             {"title": "pressure", "xlabel": "time, s", "ylabel": "kPa", "xscale": "linear",
              "yscale": "linear", "xlim": None, "ylim": None, "series": [
                  {"label": "desired", "x": "fig08/0/0/x", "y": "fig08/0/0/y",
                   "color": "tab:blue", "linestyle": "--"},
                  {"label": "actual", "x": "fig08/0/1/x", "y": "fig08/0/1/y",
                   "color": "tab:blue", "linestyle": "-"}]},
             {"title": "error", "xlabel": "time, s", "ylabel": "kPa", "xscale": "linear",
              "yscale": "linear", "xlim": None, "ylim": [-60, 10], "series": [
                  {"label": "error", "x": "fig08/1/0/x", "y": "fig08/1/0/y",
                   "color": None, "linestyle": None}]}]},
        {"id": "fig03", "png": "fig03_frf.png", "title": "Fig 3: response", "caption": "",
         "zoom": None, "panels": [
             {"title": "", "xlabel": "frequency, Hz", "ylabel": "gain", "xscale": "log",
              "yscale": "log", "xlim": [0.1, 30], "ylim": None, "series": [
                  {"label": "model", "x": "fig03/0/0/x", "y": "fig03/0/0/y",
                   "color": "k", "linestyle": "-"},
                  {"label": "measured", "x": "fig03/0/1/x", "y": "fig03/0/1/y",
                   "color": "tab:red", "linestyle": "none"}]}]}]}
    (directory / "figures.json").write_text(json.dumps(manifest))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for name in ("fig08_pressure.png", "fig03_frf.png", "other.png"):
        fig, ax = plt.subplots(figsize=(2, 1))
        ax.plot([0, 1], [0, 1])
        fig.savefig(directory / name)
        plt.close(fig)
    path = directory / "report.md"
    path.write_text(REPORT_MD)
    return path


def run_system(ssd: str, stop: float, csv: str) -> str:
    """Run one system for ``stop`` s into ``csv``."""
    import cosim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cosim.simulate(ssd, stop=stop, out=csv)
    return csv

"""The paper report's figures, read back from its figure manifest (figures.json and
figdata.npz, the contract of docs/viewer.md): every figure of report.md is in it, and
each holds the panels and series issue 14 asks for.

The report is written from synthetic results of every run of the plan, signals of known
form (no co-simulation: the suite stays short), so that what the text and the figures
must say is known: a co-simulated frequency response equal to the state-space one but
at one excited frequency, desired pressures the actual ones follow 4 ms late, a lane
change whose demand leaves the chambers' range, a reservoir draining at a known rate.
"""
import json
import re

import numpy as np
import pytest

from examples.paper import freqresp, pipeline, report, scenarios
from models.pneumatic import PneumaticParams
from models.reservoir import ReservoirParams

PP, RES = PneumaticParams(), ReservoirParams()
MS = pipeline.MULTISINE
STEP = scenarios.STEP
#: the co-simulated |a_s / z_r| of the passive car is the model's times 1.04 at the
#: excited frequency nearest 20 Hz only
BUMP_HZ, BUMP = float(MS.freqs[np.argmin(np.abs(MS.freqs - 20.0))]), 1.04
LAG = 4e-3
DRAW = 0.03      # kg/s, the air-budget run's steady draw


def _frf_output(run, var, t):
    """A steady multisine response equal to the state-space model's, but BUMP at BUMP_HZ
    for the passive car's a_s."""
    out = "a_s" if var == "car.a_s" else "defl_tyre"
    H = freqresp.model_frf(MS.freqs, run.name == "fr_lqr")[out]
    if run.name == "fr_passive" and out == "a_s":
        H = H * np.where(MS.freqs == BUMP_HZ, BUMP, 1.0)
    w = 2 * np.pi * MS.freqs[:, None]
    arg = w * t[None, :] + MS.phases()[:, None] + np.angle(H)[:, None]
    return MS.amplitude * (np.abs(H)[:, None] * np.sin(arg)).sum(axis=0)


def _demand(run, t):
    """Force demand, N: a 10 ms ramp at 0.2 s; in the lane change beyond the range."""
    big = "hc_dlc" in run.name
    amp = 9e3 if big else 2e3
    return amp * np.clip((t - 0.2) / 0.01, 0.0, 1.0) * (np.sin(0.7 * t) if big else 1.0)


def _signal(run, var, t):
    if var == "road.z_r" and run.name.startswith("fr_"):
        return MS.road(t)[0]
    if var in ("car.a_s", "tyre.defl_tyre") and run.name.startswith("fr_"):
        return _frf_output(run, var, t)
    if var == "tyre.contact":
        return np.ones_like(t)
    if var == "manoeuvre.a_y":
        return 0.5 * np.sin(2 * np.pi * 0.3 * t)
    if var.startswith("car.alpha"):
        ring = 0.08 if run.name == "hc_dlc_passive" else 0.002
        return ring * np.exp(-0.17 * t) * np.sin(2 * np.pi * 0.27 * t)
    if var == "reservoir.m_used":
        return DRAW * t
    if var == "reservoir.p_supply":
        return RES.p0 - RES.R * RES.T0 * DRAW * t / RES.V
    side = var[var.index("_") : var.index(".")] if var.split(".")[0][-2:] in ("_r", "_l") else ""
    F = _demand(run, t) * (-1.0 if side == "_l" else 1.0)
    p_des = np.clip(PP.p_init + F / PP.Ab, PP.p_atm, RES.p0 - RES.R * RES.T0 * DRAW * t / RES.V)
    if var.startswith("lqr.F") or var.startswith("table.y[1]") or var.startswith("table.y[2]"):
        return F
    if var.startswith("controller") and var.endswith(".p_des"):
        return p_des
    if var.startswith("actuator") and var.endswith(".p"):
        return np.interp(t - LAG, t, p_des)
    if var.startswith("controller") and var.endswith(".v_reg"):
        return np.full_like(t, 5.0)
    rng = np.random.default_rng(abs(hash((run.name, var))) % 2**32)
    return 0.01 * rng.standard_normal(t.size)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    runs = pipeline.plan(out)
    results = {}
    for run in runs:
        t = np.arange(int(round(run.stop / STEP)) + 1) * STEP
        names = [run.rename.get(v, v) for v in run.record]
        results[run.name] = {"time": t, **{v: _signal(run, v, t) for v in names},
                             "_wall": 0.5, "_units": {}}
    path = report.write_report(out, results, MS, wall=12.0, runs=runs)
    manifest = json.loads((out / "figures.json").read_text())["figures"]
    with np.load(out / "figdata.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return path.read_text(), {f["id"]: f for f in manifest}, arrays, out


def _labels(panel):
    return [s["label"] for s in panel["series"]]


def test_every_figure_of_the_report_is_in_the_manifest_with_its_arrays(written):
    text, figs, arrays, out = written
    pngs = re.findall(r"!\[[^]]*\]\(([^)]+\.png)\)", text)
    assert len(pngs) == 11 and {f["png"] for f in figs.values()} == set(pngs)
    for f in figs.values():
        assert (out / f["png"]).is_file() and f["title"] and f["panels"]
        for p in f["panels"]:
            for s in p["series"]:
                assert arrays[s["x"]].shape == arrays[s["y"]].shape, (f["id"], s["label"])


@pytest.mark.parametrize("fid", ["fig08", "fig09", "fig10", "fig11", "fig12", "fig13"])
def test_pressure_figures_zoom_on_the_event_with_an_error_panel(written, fid):
    _, figs, arrays, _ = written
    f = figs[fid]
    assert len(f["panels"]) == 6                     # whole run, zoom, error; twice
    t0, t1 = f["zoom"]
    assert t0 < 0.2 + 0.005 < t1 and t1 - t0 <= 0.15  # the 10 ms ramp at 0.2 s
    # row by row, the paper's method (replay) beside the closed loop
    full, zoom, err = f["panels"][0], f["panels"][2], f["panels"][4]
    assert zoom["xlim"] == [t0, t1] and err["xlim"] == [t0, t1]
    assert f["panels"][3]["xlim"] == [t0, t1] and full["xlim"][1] > t1
    assert err["ylabel"] == "error, kPa"
    for a, b in ((0, 1), (2, 3), (4, 5)):             # replay and loop compared alike
        assert f["panels"][a]["ylim"] == f["panels"][b]["ylim"]
    styles = {(s["color"], s["linestyle"]) for s in zoom["series"]}
    desired = [s for s in zoom["series"] if s["label"].startswith("desired")]
    actual = [s for s in zoom["series"] if s["label"].startswith("actual")]
    assert desired and actual and len(styles) == len(zoom["series"])
    assert {s["linestyle"] for s in desired} == {"--"} and {s["linestyle"] for s in actual} == {"-"}
    assert not {s["color"] for s in desired} & {s["color"] for s in actual}
    # the error is desired minus actual, 4 ms late on a ramp of 2e3/Ab Pa per 10 ms
    e = arrays[err["series"][0]["y"]]
    if fid in ("fig08", "fig10", "fig11"):
        assert e.max() == pytest.approx(2e3 / PP.Ab / 1e3 * LAG / 0.01, rel=0.05)


def test_fig13_draws_the_unclipped_demand_and_says_how_long_it_was_beyond(written):
    text, figs, _, _ = written
    f = figs["fig13"]
    raw = [s for s in f["panels"][2]["series"] if "unclipped" in s["label"]]
    assert len(raw) == 2 and {s["linestyle"] for s in raw} == {":"}
    assert re.search(r"demand beyond the chamber's range for \d+\.\d\d s", f["caption"])
    assert "beyond the chamber's range for" in text.split("### Fig 13")[1]
    assert not any("unclipped" in s["label"] for s in figs["fig10"]["panels"][2]["series"])


def test_fig3_compares_the_whole_band_and_names_the_largest_difference(written):
    text, figs, arrays, _ = written
    mag, diff = figs["fig03"]["panels"]
    assert mag["xscale"] == mag["yscale"] == "log" and diff["xscale"] == "log"
    assert diff["xlim"][1] == pytest.approx(30.0)
    measured = [s for s in mag["series"] if "co-simulation" in s["label"]]
    assert len(measured) == 2 and {s["linestyle"] for s in measured} == {"none"}
    x = arrays[diff["series"][0]["x"]]
    assert x.min() <= 0.11 and x.max() >= 29.9      # every excited bin, 0.1-30 Hz
    assert (f"the largest difference is {100 * (BUMP - 1):+.1f} %, at {BUMP_HZ:.1f} Hz"
            in " ".join(text.split()))


def test_roll_figures_say_the_scale_and_the_text_says_whether_it_settled(written):
    text, figs, _, _ = written
    for fid in ("fig05", "fig06"):
        assert "×0.1" in figs[fid]["panels"][1]["ylabel"]
    flat = " ".join(text.split())
    assert "settles (within 5 % of its peak) by" in flat or "has NOT settled" in flat
    assert re.search(r"static roll gradient of 0\.13\d rad per m/s², 7\d°/g", flat)
    assert "A real truck's body rolls" in flat


def test_air_budget_figure_and_sentence(written):
    text, figs, arrays, _ = written
    ps, used, zs = figs["fig14"]["panels"]
    assert "chambers' bias pressure" in _labels(ps)
    bias = next(s for s in ps["series"] if s["label"] == "chambers' bias pressure")
    assert np.allclose(arrays[bias["y"]], PP.p_bias / 1e3)
    assert any(lab.startswith("a truck compressor, 8 g/s") for lab in _labels(used))
    # the reservoir falls below the bias pressure when (p0 - p_init) V / (R T0) is drawn
    t_low = (RES.p0 - PP.p_init) * RES.V / (RES.R * RES.T0 * DRAW)
    flat = " ".join(text.split())
    assert f"falls below the chambers' bias pressure at {t_low:.1f} s" in flat
    assert f"draws {1e3 * DRAW:.1f} g/s while it is supplied, {DRAW / 0.008:.1f} times" in flat
    assert "12 s wall time" in flat                  # the wall time the CLI printed


def test_the_viewer_reads_the_manifest_the_report_writes(written):
    """The writer (examples.paper.figures.Recorder) and the reader (cosim view's report
    page) keep the manifest contract of TEAM.md: each figure, panel and series has the
    fields of the kinds it names, every key is an array of the npz, every figure is
    drawn in place of its image; ``cosim view`` of the report's directory is the page."""
    from cosim.view import document, view

    text, manifest, _, out = written
    figures, arrays = document.read_manifest(out)
    assert [f["id"] for f in figures] == list(manifest)
    pngs = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))
    for f in figures:
        assert set(f) == {"id", "png", "title", "caption", "panels", "zoom"}
        assert f["png"] in pngs and (out / f["png"]).is_file()
        assert isinstance(f["title"], str) and isinstance(f["caption"], str)
        assert f["zoom"] is None or (len(f["zoom"]) == 2 and f["zoom"][0] < f["zoom"][1])
        assert f["panels"]
        for p in f["panels"]:
            assert set(p) == {"title", "xlabel", "ylabel", "xscale", "yscale", "xlim", "ylim",
                              "series"}
            assert p["xscale"] in ("linear", "log") and p["yscale"] in ("linear", "log")
            for lim in (p["xlim"], p["ylim"]):
                assert lim is None or (len(lim) == 2 and all(isinstance(v, float) for v in lim))
            for s in p["series"]:
                assert set(s) == {"label", "x", "y", "color", "linestyle"}
                assert arrays[s["x"]].shape == arrays[s["y"]].shape
                assert s["color"] is None or re.fullmatch(r"#[0-9a-f]{6}", s["color"])
                assert s["linestyle"] in (None, "-", "--", ":", "-.", "none")
        drawn = document.figure_data(f, arrays)
        assert [len(q["series"]) for q in drawn["panels"]] == [len(p["series"]) for p in f["panels"]]
    html = document.body_html(text, out, figures)
    assert html.count('class="figure"') == len(figures)
    page = view(out)
    assert page == out / "report.html"
    assert all(f'id="fig-{f["id"]}"' in page.read_text() for f in figures)

"""cosim view's pages in a real headless Chromium (Debian's, driven by Selenium).

Every page: loads from file:// with no request but for itself and no console error,
shows the panels and traces its result holds (read from Plotly's own state, ``gd.data``
and ``gd.layout``), follows a zoom of one panel in all others, hides a toggled signal;
a screenshot of each goes to out/view/. One browser for the module.

References: the CSVs as written by the master (values, units in the sidecar), a
brute-force Pareto front, numpy's sort, the markdown source's own words and cells.
"""
import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from cosim.view import view
from tests import browser as br
from tests import view_screenshot, view_tasks
from tests.fresh import ROOT, run_fresh

#: s of each example's run: the quarter cars' bump is at 0.5-0.75 s, the half cars'
#: lane change leaves its first lane at 1.6 s
STOPS = {"quarter": 1.0, "half": 2.5}


@pytest.fixture(scope="module")
def b():
    yield from br.session()


@pytest.fixture(scope="module")
def example_csvs(tmp_path_factory):
    """Every example system run for STOPS s in a fresh process (the third-party
    examples' FMUs built with gcc beside our FMUs)."""
    from examples.thirdparty import build as thirdparty

    if not (ROOT / "build" / "fmus" / "QuarterCar.fmu").is_file():
        pytest.skip("FMUs not built (make fmus)")
    tree = tmp_path_factory.mktemp("view_tree")
    (tree / "build").mkdir()
    (tree / "build" / "fmus").symlink_to(ROOT / "build" / "fmus")
    thirdparty.build_all(tree / "build" / "thirdparty")
    (tree / "examples").mkdir()
    for ssd in (ROOT / "examples").glob("*.ssd"):
        shutil.copy(ssd, tree / "examples" / ssd.name)
    out = tree / "out"
    out.mkdir()
    return [Path(p) for p in run_fresh("tests.view_tasks:run_examples", str(tree), STOPS,
                                       str(out))]


def _expected_panels(csv_path):
    """(component, unit shown, [variables]) in column order, from the CSV and sidecar."""
    with open(csv_path) as f:
        header = next(csv.reader(f))
    units = json.loads(csv_path.with_suffix(".json").read_text())["columns"]
    panels = {}
    for name in header[1:]:
        comp, _, var = name.partition(".")
        unit = {"rad": "deg", "rad/s": "deg/s"}.get(units[name], units[name])
        panels.setdefault((comp, unit), []).append(var)
    return [(c, u, v) for (c, u), v in panels.items()]


def _panels(b):
    return b.js("return window.cosimView.panels.map(p => [p.comp, p.unit, "
                "p.div.data.map(t => t.name)]);")


def _ranges(b):
    return b.js("return window.cosimView.panels.map(p => p.div.layout.xaxis.range.slice())"
                ".concat([document.getElementById('overview').layout.xaxis.range.slice()]);")


def _drawn_lines(b, pid):
    return b.js(f"return document.querySelectorAll('#{pid} .scatterlayer .trace').length;")


def test_quarter_car_pneumatic_page(b, tmp_path):
    csv_path = view_screenshot.run(tmp_path / "qc.csv", stop=1.5)
    page, (requests, console) = view_screenshot.take(b, csv_path, br.SHOTS / "readme.png")
    br.assert_offline(page, requests, console)
    for r in _ranges(b):  # the drag on one panel zoomed every panel and the overview
        assert r == pytest.approx([0.45, 1.05], abs=0.01)
    assert [(c, u, v) for c, u, v in _panels(b)] == [
        (c, u, v) for c, u, v in _expected_panels(csv_path)]
    # every sample on the page (1501 < one level), equal to the CSV's (as float32)
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    x, y, tmpl = b.js("var gd = document.querySelector('div.panel[data-comp=\"car\"]"
                      "[data-unit=\"m/s2\"]'), t = gd.data[0];"
                      "window.cosimView.setRange([0, 1.5]);"
                      "return [Array.from(t.x), Array.from(t.y), t.hovertemplate];")
    b.wait("window.cosimView.range[1] === 1.5")
    x, y = b.js("var t = document.querySelector('div.panel[data-comp=\"car\"]"
                "[data-unit=\"m/s2\"]').data[0]; return [Array.from(t.x), Array.from(t.y)];")
    np.testing.assert_array_equal(x, data["time"])
    np.testing.assert_array_equal(np.float32(y), np.float32(data["cara_s"]))
    assert "m/s2" in tmpl
    # provenance: the sidecar's system, step, FMUs and status
    side = json.loads(csv_path.with_suffix(".json").read_text())
    text = b.js("return document.getElementById('provenance').innerText;")
    for item in (side["system"]["name"], side["system"]["sha256"], "0.001", "completed",
                 "PneumaticActuator.fmu", side["fmus"]["actuator"]["guid"]):
        assert item in text


def test_every_example_page(b, example_csvs):
    assert len(example_csvs) == len(list((ROOT / "examples").glob("*.ssd"))) == 9
    for csv_path in example_csvs:
        page = view(csv_path)
        requests, console = b.open(page)
        br.assert_offline(page, requests, console)
        expected = _expected_panels(csv_path)
        assert _panels(b) == [list(e) for e in expected], csv_path.name
        stop = STOPS[csv_path.stem.partition("_")[0]]
        n = len(np.genfromtxt(csv_path, delimiter=",", skip_header=1))
        assert n == round(stop / 1e-3) + 1
        # zoom the last panel: every panel and the overview follow
        last = len(expected) - 1
        b.js(f"Plotly.relayout(window.cosimView.panels[{last}].div, "
             "{'xaxis.range': [0.2, 0.4]});")
        b.wait("window.cosimView.range[0] === 0.2")
        for r in _ranges(b):
            assert r == pytest.approx([0.2, 0.4], abs=1e-12), csv_path.name
        # the data follow the zoom: at least the visible samples, few outside
        xs = b.js("return window.cosimView.panels[0].div.data[0].x.length;")
        assert 201 <= xs <= 205
        # angles in degrees: the page holds 180/pi times the CSV's radians
        units = json.loads(csv_path.with_suffix(".json").read_text())["columns"]
        rad = [k for k, u in units.items() if u == "rad"]
        if rad:
            comp, _, var = rad[0].partition(".")
            i = next(i for i, (c, u, _v) in enumerate(expected) if c == comp and u == "deg")
            b.js(f"window.cosimView.setRange([0, {stop}]);")
            b.wait(f"window.cosimView.range[1] === {stop}")
            got = b.js(f"var t = window.cosimView.panels[{i}].div.data.filter("
                       f"t => t.name === '{var}')[0]; return Array.from(t.y);")
            col = np.genfromtxt(csv_path, delimiter=",", names=True)[rad[0].replace(".", "")]
            assert np.max(np.abs(col)) > 1e-3  # the car rolled: not a check of zeros
            np.testing.assert_allclose(got, np.degrees(col), rtol=1e-6, atol=1e-9)
        # toggling the first signal hides its line, again shows it
        before = _drawn_lines(b, "p0")
        box = b.driver.find_element("css selector", 'input[data-signal="0"]')
        box.click()
        b.wait("window.cosimView.panels[0].div.data[0].visible === 'legendonly'")
        assert _drawn_lines(b, "p0") == before - 1
        box.click()
        b.wait("window.cosimView.panels[0].div.data[0].visible === true")
        b.shot(f"example_{csv_path.stem}")


def test_large_run_is_drawn_from_its_envelope_and_refined_on_zoom(b, tmp_path):
    n = 120_001
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(2)
    v = np.column_stack([np.sin(2 * np.pi * 0.5 * t), rng.normal(size=n)])
    v[70_000, 0] = 9.0  # a one-sample spike
    path = tmp_path / "big.csv"
    np.savetxt(path, np.column_stack([t, v]), delimiter=",", header="time,u.a,u.b",
               comments="", fmt="%.17g")
    page = view(path)
    requests, console = b.open(page)
    br.assert_offline(page, requests, console)
    assert "min/max envelope" in b.js("return document.getElementById('decimation').innerText;")
    x, y = b.js("var t = window.cosimView.panels[0].div.data[0];"
                "return [t.x.length, Math.max.apply(null, Array.from(t.y))];")
    assert x <= 4000 and y == 9.0  # the spike survives the decimation
    b.js("window.cosimView.setRange([69.9, 70.1]);")
    b.wait("window.cosimView.range[0] === 69.9")
    x, y = b.js("var t = window.cosimView.panels[0].div.data[0];"
                "return [Array.from(t.x), Array.from(t.y)];")
    inside = (t >= 69.9) & (t <= 70.1)
    sel = (np.array(x) >= 69.9) & (np.array(x) <= 70.1)
    np.testing.assert_allclose(np.array(x)[sel], t[inside], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.array(y)[sel], np.float32(v[inside, 0]))
    b.shot("large_run_zoomed")


def _pareto_brute(kpis, done):
    """Cases no other done case beats: lower rms_a, higher margin."""
    front = []
    for i in range(len(done)):
        if not done[i]:
            continue
        a = kpis[i]
        beaten = any(done[j] and j != i and kpis[j][0] <= a[0] and kpis[j][1] >= a[1]
                     and (kpis[j][0] < a[0] or kpis[j][1] > a[1]) for j in range(len(done)))
        if not beaten:
            front.append(i)
    return front


def test_study_page(b, tmp_path):
    import pyarrow.parquet as pq

    table_path = view_tasks.write_study(tmp_path, n=24, kept=(0, 5))
    page = view(table_path)
    requests, console = b.open(page)
    br.assert_offline(page, requests, console)
    tab = pq.read_table(table_path).to_pydict()
    done = [s == "done" for s in tab["status"]]
    kpis = list(zip(tab["kpi.rms_a"], tab["kpi.margin"]))
    rows = b.js("return Array.from(document.querySelectorAll('#cases tbody tr'))"
                ".map(r => +r.dataset.case);")
    assert rows == tab["case"]
    # scatter: every done case once, the front exactly the brute-force one
    gd = "document.getElementById('scatter')"
    rest, front = b.js(f"return {gd}.data.map(t => Array.from(t.customdata));")
    assert sorted(rest + front) == [i for i in range(24) if done[i]]
    assert sorted(front) == _pareto_brute(kpis, done)
    xs = b.js(f"return Array.from({gd}.data[1].x);")
    assert xs == sorted(tab["kpi.rms_a"][i] for i in front)
    hover = b.js(f"return {gd}.data[0].text[0];")
    assert "car.bs = " in hover and "lqr.rho = " in hover and "N.s/m" in hover
    # sorting by a KPI: numbers as numbers, the failed case (NaN) last
    b.driver.find_element("css selector", 'th[data-key="kpi.travel"]').click()
    rows = b.js("return Array.from(document.querySelectorAll('#cases tbody tr'))"
                ".map(r => +r.dataset.case);")
    travel = np.array(tab["kpi.travel"], dtype=float)
    assert rows == list(np.argsort(travel, kind="stable"))
    assert rows[-1] == 3
    # another KPI on x: the scatter redraws with its values
    from selenium.webdriver.support.ui import Select

    Select(b.driver.find_element("id", "xsel")).select_by_visible_text("travel")
    b.wait(f"{gd}.layout.xaxis.title.text === 'travel, m'")
    pts = b.js(f"return [Array.from({gd}.data[0].x), Array.from({gd}.data[0].customdata)];")
    assert pts[0] == [tab["kpi.travel"][i] for i in pts[1]]
    b.shot("study")
    # clicking a case with traces opens its page (a real click on its marker)
    Select(b.driver.find_element("id", "xsel")).select_by_visible_text("rms_a")
    b.wait(f"{gd}.layout.xaxis.title.text === 'rms_a, m/s2'")
    kept = 0 if 0 in front + rest else 5
    trace = 1 if kept in front else 0
    from selenium.webdriver.common.action_chains import ActionChains

    drag = b.driver.find_element("css selector", "#scatter .nsewdrag")
    b.js("arguments[0].scrollIntoView({block: 'center'});", drag)
    px, py, w, h = b.js(
        f"var g = {gd}, t = g.data[{trace}], j = Array.from(t.customdata).indexOf({kept}),"
        "xa = g._fullLayout.xaxis, ya = g._fullLayout.yaxis,"
        "r = arguments[0].getBoundingClientRect();"
        "return [xa.l2p(t.x[j]), ya.l2p(t.y[j]), r.width, r.height];", drag)
    handles = set(b.driver.window_handles)
    ActionChains(b.driver).move_to_element_with_offset(
        drag, int(px - w / 2), int(py - h / 2)).click().perform()
    b.wait(f"window.cosimView.opened.length === 1")
    new = set(b.driver.window_handles) - handles
    assert len(new) == 1
    main = b.driver.current_window_handle
    b.driver.switch_to.window(new.pop())
    try:
        b.wait("window.cosimView && window.cosimView.ready")
        assert b.driver.current_url.endswith(f"study_cases/case_{kept}.html")
        assert _panels(b) == [["car", "m", ["z_s"]], ["car", "deg", ["alpha"]]]
        got = b.js("return Array.from(window.cosimView.panels[1].div.data[0].y);")
        np.testing.assert_allclose(got, np.degrees(0.1 * np.linspace(0, 1, 201)), rtol=1e-6)
        b.shot("study_case")
    finally:
        b.driver.close()
        b.driver.switch_to.window(main)
    # a case without traces says so
    none = next(i for i in front + rest if i not in (0, 5))
    b.js(f"window.cosimView.open({none});")
    assert "not kept" in b.js("return document.getElementById('clicked').innerText;")


def _plain(md_line):
    """A markdown line's words without its markup (links, emphasis, code)."""
    import re

    line = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", md_line)
    return re.sub(r"[*_`#]", "", line).strip(" -")


def test_report_page(b, tmp_path):
    md = view_tasks.write_report(tmp_path / "paper")
    page = view(md)
    requests, console = b.open(page)
    br.assert_offline(page, requests, console)
    text = b.js("return document.querySelector('.doc').innerText;")
    lines = [ln for ln in md.read_text().splitlines()
             if ln.strip() and not ln.startswith(("![", "|"))]
    for ln in lines:
        assert _plain(ln) in text, ln
    cells = b.js("return Array.from(document.querySelectorAll('.doc table tr'))"
                 ".map(r => Array.from(r.cells).map(c => c.innerText));")
    md_rows = [[c.strip() for c in ln.strip("|").split("|")]
               for ln in md.read_text().splitlines() if ln.startswith("|") and "---" not in ln]
    assert cells == md_rows
    # the manifest's figures, drawn from its arrays; the other image embedded
    manifest = json.loads((md.parent / "figures.json").read_text())["figures"]
    figs = b.js("return window.cosimView.figures.map(f => [f.id, f.div.data.map("
                "t => [t.name, t.mode, t.x.length, t.xaxis]), f.div.layout.xaxis.range,"
                "f.div.layout.xaxis.type, f.div.layout.xaxis2 && f.div.layout.xaxis2.matches])")
    arrays = np.load(md.parent / "figdata.npz")
    assert [f[0] for f in figs] == [m["id"] for m in manifest]
    for f, m in zip(figs, manifest):
        series = [(s, i) for i, p in enumerate(m["panels"]) for s in p["series"]]
        assert [t[0] for t in f[1]] == [s["label"] for s, _ in series]
        assert [t[2] for t in f[1]] == [len(arrays[s["x"]]) for s, _ in series]
        assert [t[3] for t in f[1]] == ["x" + (str(i + 1) if i else "") for _, i in series]
    assert figs[0][2] == [0.98, 1.06]  # opens zoomed on the event
    assert figs[0][4] == "x"  # both time panels share the axis
    assert figs[1][3] == "log" and figs[1][2] == pytest.approx([-1, math.log10(30)])
    assert [t[1] for t in figs[1][1]] == ["lines", "markers"]  # linestyle "none"
    # zooming the lower panel moves the upper one
    b.js("var d = window.cosimView.figures[0].div;"
         "Plotly.relayout(d, {'xaxis2.range': [1.0, 1.02]});")
    b.wait("window.cosimView.figures[0].div._fullLayout.xaxis.range[1] === 1.02")
    srcs = b.js("return Array.from(document.querySelectorAll('.doc img')).map(i => i.src);")
    assert len(srcs) == 1 and srcs[0].startswith("data:image/png;base64,")
    b.shot("report")


def test_many_panels_are_drawn_when_scrolled_near_at_the_current_zoom(b, tmp_path):
    """Past 40 panels a panel is drawn only when scrolled near; it opens on the zoom
    the others have."""
    t = np.arange(501) * 1e-3
    cols = {f"u{i}.x": np.sin(2 * np.pi * t + i) for i in range(50)}
    path = tmp_path / "many.csv"
    np.savetxt(path, np.column_stack([t, *cols.values()]), delimiter=",",
               header=",".join(["time", *cols]), comments="", fmt="%.17g")
    page = view(path)
    requests, console = b.open(page)
    br.assert_offline(page, requests, console)
    drawn = b.js("return window.cosimView.panels.map(p => p.drawn);")
    assert len(drawn) == 50 and drawn[0] and not drawn[-1]
    b.js("window.cosimView.setRange([0.1, 0.2]);")
    b.wait("window.cosimView.range[0] === 0.1")
    b.js("window.cosimView.panels[49].div.scrollIntoView();")
    b.wait("window.cosimView.panels[49].drawn && window.cosimView.panels[49].div.layout")
    assert b.js("return window.cosimView.panels[49].div.layout.xaxis.range;") == \
        pytest.approx([0.1, 0.2])
    y = b.js("return Array.from(window.cosimView.panels[49].div.data[0].y);")
    x = b.js("return Array.from(window.cosimView.panels[49].div.data[0].x);")
    np.testing.assert_allclose(y, np.float32(np.sin(2 * np.pi * np.array(x) + 49)), rtol=1e-6)

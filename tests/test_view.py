"""cosim view without a browser: the decimation, the Pareto front, reading results, the
command's errors. References: brute-force loops over the samples and the cases."""
import itertools
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cosim.view import decimate, study
from cosim.view.page import script_json
from cosim.view.run import panels_of, read_csv
from tests import view_tasks
from tests.fresh import ROOT


def test_envelope_keeps_each_buckets_min_and_max_in_order():
    rng = np.random.default_rng(0)
    n, pairs = 10_007, 100
    t = np.arange(n) * 1e-3
    v = rng.normal(size=(n, 3))
    v[5_000, 1] = 40.0  # a one-sample spike
    lv = decimate.envelope(t, v, pairs)
    m = -(-n // pairs)
    starts = list(range(0, n, m))
    assert lv.pairs == len(starts) and len(lv.time) == 2 * len(starts)
    for b, a in enumerate(starts):
        seg = v[a:a + m]
        for j in range(3):
            lo, hi = seg[:, j].argmin(), seg[:, j].argmax()
            first, second = (seg[lo, j], seg[hi, j]) if lo <= hi else (seg[hi, j], seg[lo, j])
            assert lv.values[2 * b, j] == np.float32(first)
            assert lv.values[2 * b + 1, j] == np.float32(second)
        assert lv.time[2 * b] == t[a] and lv.time[2 * b + 1] == t[min(a + m, n) - 1]
    assert lv.values[:, 1].max() == 40.0


def test_pyramid_levels_and_budget():
    n = 60_001
    assert decimate.pair_counts(n) == [1024, 4096, 16384, None]
    assert decimate.pair_counts(2000) == [None]
    t = np.linspace(0, 60, n)
    v = np.zeros((n, 10), dtype=np.float32)
    everything = decimate.pyramid(t, v, budget=10 * (2048 + 8192 + 32768 + n))
    # equal buckets of ceil(n / k) samples: at most k of them (1017 of 59 for 1024)
    got = [lv.pairs for lv in everything]
    assert got[-1] is None and everything[-1].values.shape == (n, 10)
    assert all(0.9 * k <= g <= k for g, k in zip(got[:-1], [1024, 4096, 16384])), got
    two = decimate.pyramid(t, v, budget=10 * (2048 + 8192 + 32768 + n) - 1)
    assert [lv.pairs for lv in two] == got[:-1]
    # 64 cars of 26 signals at the default budget: the coarse level only
    assert len(decimate.pyramid(t, np.zeros((n, 1664), np.float32))) == 1
    assert "every sample" in decimate.note(everything, n)
    assert "no finer" in decimate.note(two, n)


def test_pareto_front_against_brute_force():
    rng = np.random.default_rng(3)
    obj = rng.uniform(size=(60, 3))
    obj[7] = np.nan
    dirs = ["minimize", "maximize", "minimize"]
    front = study.pareto(obj, dirs)
    cost = obj * np.array([1, -1, 1])
    for i, j in itertools.product(range(60), repeat=2):
        if i != j and np.all(np.isfinite(cost[[i, j]])) and \
                np.all(cost[j] <= cost[i]) and np.any(cost[j] < cost[i]):
            assert not front[i]
    for i in np.flatnonzero(~front):
        if i == 7:
            continue
        assert any(np.all(cost[j] <= cost[i]) and np.any(cost[j] < cost[i])
                   for j in range(60) if j != 7)
    assert not front[7] and front.sum() >= 1


def test_panels_group_by_component_and_shown_unit():
    names = ["car.z_s", "car.a_s", "car.z_u", "car.alpha", "car.omega", "road.z_r"]
    units = {"car.z_s": "m", "car.a_s": "m/s2", "car.z_u": "m", "car.alpha": "rad",
             "car.omega": "rad/s", "road.z_r": "m"}
    got = [(p["comp"], p["unit"], p["signals"]) for p in panels_of(names, units)]
    assert got == [("car", "m", [0, 2]), ("car", "m/s2", [1]), ("car", "deg", [3]),
                   ("car", "deg/s", [4]), ("road", "m", [5])]


def test_read_csv_takes_units_and_provenance_from_the_sidecar(tmp_path):
    csv = tmp_path / "r.csv"
    csv.write_text("time,a.x,a.y\n0.0,1.0,2.0\n0.5,3.0,4.0\n")
    (tmp_path / "r.json").write_text(json.dumps({"columns": {"time": "s", "a.x": "m"},
                                                 "status": "completed", "step": 0.5}))
    run = read_csv(csv)
    assert run.names == ["a.x", "a.y"] and run.units == {"a.x": "m", "a.y": ""}
    assert run.meta == {"status": "completed", "step": 0.5}
    np.testing.assert_array_equal(run.values, [[1, 2], [3, 4]])


def test_script_json_cannot_close_its_script_element():
    text = script_json({"a": "</script><script>alert(1)</script>", "b": float("nan")})
    assert "</" not in text and json.loads(text) == {
        "a": "</script><script>alert(1)</script>", "b": None}


def _cosim(*args):
    return subprocess.run([sys.executable, "-m", "cosim", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


def test_view_writes_pages_beside_the_results(tmp_path):
    report = view_tasks.write_report(tmp_path / "rep")
    proc = _cosim("view", report)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "rep" / "report.html").stat().st_size > 4e6  # plotly.js inlined
    table = view_tasks.write_study(tmp_path / "st")
    proc = _cosim("view", table, "--out", tmp_path / "pages" / "s.html")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "pages" / "s_cases").iterdir()) == [
        "case_0.html", "case_5.html"]


def test_open_hands_the_page_to_the_browser_the_user_chose(tmp_path):
    """--open starts $BROWSER (webbrowser's rule) with the page's file:// URI; with no
    browser to start it says so, and the page is written all the same."""
    report = view_tasks.write_report(tmp_path / "rep")
    got = tmp_path / "opened.txt"
    browser = tmp_path / "browser.sh"
    browser.write_text(f'#!/bin/sh\nprintf "%s" "$1" > {got}\n')
    browser.chmod(0o755)
    env = {**os.environ, "BROWSER": f"{browser} %s"}
    proc = subprocess.run([sys.executable, "-m", "cosim", "view", str(report), "--open"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert got.read_text() == (tmp_path / "rep" / "report.html").resolve().as_uri()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(BROWSER=str(tmp_path / "no-such-browser"), PATH=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "cosim", "view", str(report), "--open"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "cosim: warning: no browser could be started" in proc.stderr
    assert (tmp_path / "rep" / "report.html").is_file()


@pytest.mark.parametrize("content, name, fragments", [
    (None, "missing.csv", ["missing.csv: no such result file"]),
    ("time,a.x\n0,zz\n", "bad.csv", ["bad.csv: column 'a.x' is not numeric"]),
    ("x,a.x\n0,1\n", "notime.csv", ["notime.csv: the first column must be 'time'"]),
    ("hello", "r.txt", ["r.txt: expected a result .csv"]),
    ("not parquet", "s.parquet", ["s.parquet: not a Parquet file"]),
])
def test_view_user_errors_are_one_line(tmp_path, content, name, fragments):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    proc = _cosim("view", path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cosim: error: "), proc.stderr
    for f in fragments:
        assert f in lines[0]

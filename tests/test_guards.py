"""A run says where it leaves what its FMUs declare (issue 14.2, 14.3): the step above
an FMU's largest (a warning, refused with --strict), the samples outside a variable's
declared range (counted per block, checked here against the CSV sample by sample), the
declared results (the air budget) in their display units.

The systems run in their own interpreters (``python -m cosim``): our FMUs never load
in the test process.
"""
import csv
import json
from fractions import Fraction
from types import SimpleNamespace

import numpy as np
import pytest

from cosim import api
from cosim.guards import Guards, step_limits
from cosim.modeldesc import Check
from cosim.text import number
from tests.fresh import ROOT
from tests.test_cli import assert_user_error, cosim

EX = ROOT / "examples"
P_MIN = 101356.0 + 450e3                  # the chambers' bias pressure (Table III, §4)


def step_warnings(proc):
    return [line for line in proc.stderr.splitlines()
            if line.startswith("cosim: warning: component ") and "largest step" in line]


def read_run(csv_path):
    with open(csv_path) as f:
        rows = list(csv.reader(f))
    data = {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}
    return data, json.loads(csv_path.with_suffix(".json").read_text())


def excursions(t, x, outside):
    """The reference: a plain loop over the samples, (count, first time, duration)."""
    count, first, duration, was = 0, None, 0.0, False
    for k in range(len(t)):
        bad = outside(x[k])
        if bad:
            count += not was
            first = t[k] if first is None else first
            duration += t[k] - t[k - 1] if k else 0.0
        was = bad
    return count, first, duration


def assert_warnings_match_the_samples(data, meta):
    """Every warning of the sidecar is what the CSV's samples show, and every range
    the CSV leaves is warned of."""
    for w in meta["warnings"]:
        name = f"{w['component']}.{w['variable']}"
        lim = w["limit"]
        outside = (lambda v: v < lim) if w["kind"] == "below min" else (lambda v: v > lim)
        count, first, duration = excursions(data["time"], data[name], outside)
        assert (w["count"], w["first_time"]) == (count, first), name
        assert w["duration"] == pytest.approx(duration, abs=1e-9), name


# -- the step: declared limit, warning, --strict -------------------------------------

def test_a_coarse_step_is_warned_of_naming_component_limit_and_step():
    proc = cosim("run", EX / "quarter_car_pneumatic.ssd", "--step", "0.01", "--stop", "0.05")
    assert proc.returncode == 0, proc.stderr
    lines = step_warnings(proc)
    assert len(lines) == 2, proc.stderr
    lqr, = [w for w in lines if "'lqr'" in w]
    ctrl, = [w for w in lines if "'controller'" in w]
    # the law's 2.7 ms (docs/physics.md §5); the LQR's 1/20 of 1/10.51 Hz = 4.76 ms
    assert "step 0.01 s exceeds its largest step 0.0027 s" in ctrl
    assert "step 0.01 s exceeds its largest step 0.00476 s" in lqr
    assert "actuator" not in " ".join(lines)            # 10 ms is its own limit: not above

    lqr_run = cosim("run", EX / "quarter_car_lqr.ssd", "--step", "0.3", "--stop", "0.6")
    assert lqr_run.returncode == 0, lqr_run.stderr
    (line,) = step_warnings(lqr_run)
    assert "component 'lqr' (LqrQuarterCar.fmu): step 0.3 s exceeds its largest step " \
           "0.00476 s" in line
    strict = cosim("run", EX / "quarter_car_lqr.ssd", "--step", "0.3", "--strict")
    assert_user_error(strict, "strict: component 'lqr'", "0.00476 s")


def test_check_warns_of_the_step_at_the_declared_limit_and_not_below():
    # models.lqr.emulation_step: 1 / (20 * 10.51 Hz) = 4.7589 ms with the defaults
    below = cosim("check", EX / "quarter_car_lqr.ssd", "--step", "0.0047")
    above = cosim("check", EX / "quarter_car_lqr.ssd", "--step", "0.0048")
    assert below.returncode == above.returncode == 0, above.stderr
    assert step_warnings(below) == [] and len(step_warnings(above)) == 1
    assert "warning: component 'lqr'" in above.stdout
    strict = cosim("check", EX / "quarter_car_lqr.ssd", "--step", "0.3", "--strict")
    assert_user_error(strict, "strict: component 'lqr'")
    assert strict.stdout.endswith("1 error(s)\n")


def test_a_component_rate_counts_in_its_step():
    system = api.load(EX / "quarter_car_lqr.ssd")
    report = api.check(system, step=0.003)
    assert step_limits(system, report.models, 0.003) == [] and report.warnings == []
    system.components["lqr"].rate = Fraction(2)        # 6 ms > 4.76 ms
    with pytest.warns(api.CosimWarning, match="'lqr'"):
        report = api.check(system, step=0.003)
    (text,) = step_limits(system, report.models, 0.003)
    assert text in report.warnings
    assert "step 0.006 s (rate 2 of the base step 0.003 s)" in text


# -- ranges during the run -----------------------------------------------------------

def _md(checks, summary=(), types=None):
    types = types or {}
    names = set(checks) | set(summary)
    variables = {n: SimpleNamespace(type=types.get(n, "Real"), unit="K", description="")
                 for n in names}
    return SimpleNamespace(checks=checks, summary=tuple(summary), variables=variables,
                           labels={}, display_units={})


def test_guards_count_an_excursion_across_blocks_once():
    rng = np.random.default_rng(3)
    t = np.arange(1000) * 1e-3
    x = 300 + 150 * np.sin(2 * np.pi * 3 * t) + rng.normal(0, 5, t.size)
    x[500] = np.nan                                     # not outside: no comparison holds
    md = _md({"T": Check(200.0, 400.0, "law")})
    g = Guards({"a": md})
    meta = {}
    g.start(["a.T"], {}, meta)
    g.observe(t[0], x[:1])
    for lo in range(1, t.size, 97):                    # blocks that cut excursions
        g.observe_block(t[lo:lo + 97], x[lo:lo + 97, None])
    g.finish(None)
    got = {w["kind"]: w for w in meta["warnings"]}
    for kind, outside in (("below min", lambda v: v < 200), ("above max", lambda v: v > 400)):
        count, first, duration = excursions(t, x, outside)
        assert count >= 3
        w = got[kind]
        assert (w["count"], w["first_time"]) == (count, first)
        assert w["duration"] == pytest.approx(duration, abs=1e-12)
    assert got["below min"]["extreme"] == pytest.approx(np.nanmin(x))


def test_the_examples_at_1_ms_warn_only_of_what_is_physically_there(tmp_path):
    """At their 1 ms step no step warning; the LQR and passive systems leave no range;
    the pneumatic ones saturate (the LQR asks for 14 kN, the chambers give 5.8 kN a
    side: docs/physics.md §3) and so vent a chamber to atmosphere, where the adiabatic
    law gives 184 K, below its 200 K: both real, both said."""
    expected = {
        "quarter_car_lqr": set(),
        "quarter_car_pneumatic": {("controller", "saturated", "above max"),
                                  ("actuator", "T", "below min")},
        "half_car_pneumatic": {(c, "saturated", "above max") for c in ("controller_r", "controller_l")}
        | {(a, "T", "below min") for a in ("actuator_r", "actuator_l")},
    }
    for name, kinds in expected.items():
        out = tmp_path / f"{name}.csv"
        proc = cosim("run", EX / f"{name}.ssd", "--out", out)
        assert proc.returncode == 0, proc.stderr
        assert step_warnings(proc) == []
        data, meta = read_run(out)
        assert {(w["component"], w["variable"], w["kind"]) for w in meta["warnings"]} == kinds
        assert_warnings_match_the_samples(data, meta)
        # each is one warning line, and the summary line names them
        assert len([ln for ln in proc.stderr.splitlines() if ln.startswith("cosim: warning:")]) \
            == len(kinds)
        for c, v, _ in kinds:
            assert f"{c}.{v} " in proc.stdout.splitlines()[0]


def test_tyre_lift_off_is_counted_and_timed(tmp_path):
    out = tmp_path / "lift.csv"
    proc = cosim("run", EX / "quarter_car_lqr.ssd", "--out", out, "--stop", "1.5",
                 "--param", "road.amplitude=0.15")
    assert proc.returncode == 0, proc.stderr
    data, meta = read_run(out)
    (w,) = [w for w in meta["warnings"] if w["variable"] == "contact"]
    assert w["component"] == "tyre" and w["kind"] == "below min" and w["count"] >= 1
    assert_warnings_match_the_samples(data, meta)
    assert "tyre.contact false from t = " in proc.stderr


# -- the declared results: the air budget --------------------------------------------

def test_the_air_budget_is_summarised_in_g_s_and_free_air(tmp_path):
    out = tmp_path / "air.csv"
    proc = cosim("run", EX / "quarter_car_pneumatic.ssd", "--out", out, "--stop", "1")
    assert proc.returncode == 0, proc.stderr
    data, meta = read_run(out)
    s = meta["summary"]
    mean = s["reservoir.m_dot_mean"]
    assert mean["value"] == data["reservoir.m_dot_mean"][-1] > 0
    # free air at 1.013 bar, 20 °C: rho = 101300 / (287 * 293.15) kg/m3, L/min = 60e3 / rho
    lpm = mean["value"] * 287.0 * 293.15 / 101300.0 * 60e3
    assert mean["display"] == {"g/s": pytest.approx(1e3 * mean["value"]),
                               "L/min": pytest.approx(lpm, rel=1e-12)}
    assert f"reservoir.m_dot_mean = {number(1e3 * mean['value'], 4)} g/s, " \
           f"{number(lpm, 4)} L/min" in proc.stdout
    assert s["reservoir.t_supply_low"]["text"] == "never"
    assert "reservoir.t_supply_low = never" in proc.stdout
    assert set(s) == {f"reservoir.{v}" for v in ("m_used", "m_dot_mean", "m_dot_peak",
                                                 "m_dot_needed", "t_supply_low")}


def test_a_supply_below_the_bias_is_warned_of_and_timed(tmp_path):
    """A 2 L reservoir holds 10.5 g of air above the bias (pV/RT from 1001 to 551 kPa),
    the bump draws 16 g: it runs low, and the CSV's supply pressure says when."""
    out, few = tmp_path / "low.csv", tmp_path / "few.csv"
    proc = cosim("run", EX / "quarter_car_pneumatic.ssd", "--out", out, "--stop", "1.5",
                 "--param", "reservoir.V=0.002")
    assert proc.returncode == 0, proc.stderr
    data, meta = read_run(out)
    t, p = data["time"], data["reservoir.p_supply"]
    first_below = t[np.argmax(p < P_MIN)]
    assert (p < P_MIN).any()
    t_low = meta["summary"]["reservoir.t_supply_low"]
    assert first_below - 1e-3 <= t_low["value"] <= first_below
    assert t_low["text"] == f"{number(t_low['value'], 6)} s"
    (w,) = [w for w in meta["warnings"] if w["variable"] == "supply_low"]
    assert w["first_time"] == first_below
    assert_warnings_match_the_samples(data, meta)
    assert "cosim: warning: reservoir.supply_low true from t = " in proc.stderr
    # recording one variable: the same warnings and results, the CSV as asked
    proc = cosim("run", EX / "quarter_car_pneumatic.ssd", "--out", few, "--stop", "1.5",
                 "--param", "reservoir.V=0.002", "--record", "car.a_s")
    assert proc.returncode == 0, proc.stderr
    few_data, few_meta = read_run(few)
    assert list(few_data) == ["time", "car.a_s"] and list(few_meta["columns"]) == list(few_data)
    np.testing.assert_array_equal(few_data["car.a_s"], data["car.a_s"])
    assert few_meta["warnings"] == meta["warnings"] and few_meta["summary"] == meta["summary"]

"""Study files, their cases, the results table and the optimiser, without a cluster.

The designs are checked against scipy.stats.qmc and scipy.stats themselves, the
optimiser on a closed-form two-objective problem (ZDT1) against random sampling.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats
from scipy.stats import qmc

from cosim.errors import StudyError
from cosim.studies import design, optimize, spec
from cosim.view.study import pareto
from cosim.studies.table import ResultsTable
from tests.fresh import ROOT

PASSIVE = ROOT / "examples" / "quarter_car_passive.ssd"


def _study(**keys):
    return spec.from_dict({"system": str(PASSIVE), "stop": 0.2, **keys}, source="s.toml")


# -- the file and its errors -----------------------------------------------------------

@pytest.mark.parametrize("keys, message", [
    ({"stops": 1}, "s.toml: stops: unknown key"),
    ({"stop": -1}, "s.toml: stop: expected a positive number"),
    ({"grid": {"car.Ms": []}}, 's.toml: grid."car.Ms": expected a non-empty list'),
    ({"grid": {"Ms": [1.0]}}, "s.toml: grid.Ms: expected COMPONENT.VARIABLE"),
    ({"sample": {"n": 4, "params": {"car.Ms": {"low": 3, "high": 2}}}},
     's.toml: sample.params."car.Ms": high (2) must be above low (3)'),
    ({"sample": {"n": 4, "params": {"car.Ms": {"low": 0, "high": 2, "log": True}}}},
     "log = true needs low > 0"),
    ({"sample": {"method": "sobol", "n": 6, "params": {"car.Ms": {"low": 1, "high": 2}}}},
     "s.toml: sample.n: 6: a Sobol sequence keeps its balance only for a power of 2"),
    ({"sample": {"method": "lhd", "n": 4, "params": {}}}, "s.toml: sample.method: 'lhd'"),
    ({"sample": {"n": 4, "params": {"car.Ms": {"dist": "nope"}}}},
     "dist 'nope': not a scipy.stats distribution"),
    ({"grid": {"car.Ms": [1.0]}, "params": {"car.Ms": 2.0}},
     's.toml: grid."car.Ms": also set in [params]'),
    ({"kpis": {"a": "models.metrics:kpi_rms"}, "objectives": {"b": "minimize"}},
     "s.toml: objectives.b: no such KPI (KPIs: a)"),
    ({"kpis": {"a": "models.metrics:kpi_rms"}, "objectives": {"a": "smallest"}},
     "s.toml: objectives.a: 'smallest': expected minimize or maximize"),
    ({"kpis": {"a": {"function": "kpi_rms"}}}, "s.toml: kpis.a.function: 'kpi_rms': expected 'module:function'"),
    ({"optimize": {"trials": 4, "params": {"car.Ms": {"low": 1, "high": 2}}}},
     "s.toml: objectives: an optimisation needs at least one objective"),
    ({"optimize": {"trials": 4, "params": {"car.Ms": {"dist": "norm"}}}},
     "an optimisation searches ranges"),
])
def test_a_wrong_study_is_one_line_naming_the_file_and_key(keys, message):
    with pytest.raises(StudyError) as err:
        _study(**keys)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_the_study_file_is_toml_read_relative_to_itself(tmp_path):
    f = tmp_path / "a.toml"
    f.write_text('system = "sys/q.ssd"\nstop = 1\n[grid]\n"car.Ms" = [1.0, 2.0]\n')
    s = spec.read(f)
    assert s.name == "a" and s.system == tmp_path / "sys" / "q.ssd" and s.varied == ["car.Ms"]
    f.write_text("system = \n")
    with pytest.raises(StudyError, match=r"a\.toml: not valid TOML"):
        spec.read(f)


def test_the_command_line_says_which_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(f'system = "{PASSIVE}"\nstop = 0.1\n[grid]\n"car.Mss" = [1.0]\n')
    p = subprocess.run([sys.executable, "-m", "cosim", "study", str(f), "--out",
                        str(tmp_path / "t.parquet")], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr
    assert lines[0].startswith(f"cosim: error: {f}: grid.\"car.Mss\": ")
    assert "Mss" in lines[0] and "'Ms'" in lines[0]  # the closest name


def test_prepare_types_the_cases_as_their_fmu_variables():
    from cosim.studies.prepare import prepare

    p = prepare(_study(grid={"car.Ms": [2000, 2100]},
                       sample={"method": "random", "n": 2, "seed": 3,
                               "params": {"road.seed": {"low": 0, "high": 9, "int": True}}}))
    assert p.types == {"car.Ms": "Real", "road.seed": "Integer"}
    assert [type(c["car.Ms"]) for c in p.cases] == [float] * 4  # an int grid value on a Real
    assert all(type(c["road.seed"]) is int for c in p.cases)
    assert p.info["params"]["car.Ms"]["unit"] == "kg"
    assert p.archive[:2] == b"PK"  # the .ssp the workers get
    with pytest.raises(StudyError, match=r"s\.toml: grid\.\"road\.seed\": parameter 'road\.seed': 0\.5 is not a valid Integer"):
        prepare(_study(grid={"road.seed": [0.5]}))
    with pytest.raises(StudyError, match=r"s\.toml: kpis\.a\.function: cannot import 'models\.metrics:nope'"):
        prepare(_study(kpis={"a": "models.metrics:nope"}))


# -- the designs, against scipy ------------------------------------------------------

@pytest.mark.parametrize("method, engine", [("lhs", qmc.LatinHypercube), ("sobol", qmc.Sobol),
                                            ("halton", qmc.Halton)])
def test_a_qmc_design_is_scipys_points(method, engine):
    got = design.unit_points(method, 8, 3, seed=7)
    assert np.array_equal(got, engine(d=3, rng=7).random(8))


def test_a_monte_carlo_design_is_numpys_generator():
    assert np.array_equal(design.unit_points("random", 5, 2, seed=4),
                          np.random.default_rng(4).random((5, 2)))


def test_a_latin_hypercube_has_one_point_in_each_stratum_of_each_axis():
    u = design.unit_points("lhs", 20, 4, seed=0)
    for j in range(4):
        assert sorted((u[:, j] * 20).astype(int)) == list(range(20))


def test_factors_map_the_unit_points_through_their_inverse_cdf():
    s = _study(sample={"method": "sobol", "n": 16, "seed": 2, "params": {
        "car.Ms": {"low": 2000.0, "high": 2600.0},
        "car.ks": {"low": 1e4, "high": 1e6, "log": True},
        "road.seed": {"low": 3, "high": 7, "int": True},
        "road.iso_class": {"values": ["A", "B", "C"]},
        "car.Mu": {"dist": "norm", "loc": 325.0, "scale": 10.0}}})
    u = qmc.Sobol(d=5, rng=2).random(16)
    rows = design.sample_rows(s.sample)
    assert [r["car.Ms"] for r in rows] == list(2000.0 + u[:, 0] * 600.0)
    assert np.allclose([r["car.ks"] for r in rows], 1e4 * 100.0 ** u[:, 1], rtol=1e-13)
    assert [r["road.seed"] for r in rows] == list(3 + np.floor(u[:, 2] * 5).astype(int))
    assert [r["road.iso_class"] for r in rows] == [["A", "B", "C"][int(x * 3)] for x in u[:, 3]]
    assert [r["car.Mu"] for r in rows] == list(stats.norm(loc=325.0, scale=10.0).ppf(u[:, 4]))


def test_the_grid_is_crossed_with_the_same_sample_points_first_key_slowest():
    s = _study(grid={"car.Ms": [1.0, 2.0], "car.Mu": [3.0, 4.0, 5.0]},
               sample={"method": "random", "n": 2, "seed": 0,
                       "params": {"road.seed": {"low": 0, "high": 10 ** 6, "int": True}}})
    cases = design.cases(s)
    assert len(cases) == 12
    assert [(c["car.Ms"], c["car.Mu"]) for c in cases[:4]] == [(1.0, 3.0)] * 2 + [(1.0, 4.0)] * 2
    seeds = [c["road.seed"] for c in cases]
    assert seeds == seeds[:2] * 6 and seeds[0] != seeds[1]  # common random numbers


def test_a_study_digest_changes_with_its_cases_not_its_name():
    a = _study(grid={"car.Ms": [1.0]})
    assert a.digest("x") == spec.from_dict({"system": str(PASSIVE), "stop": 0.2, "name": "b",
                                            "grid": {"car.Ms": [1.0]}}).digest("x")
    assert a.digest("x") != _study(grid={"car.Ms": [2.0]}).digest("x")
    assert a.digest("x") != a.digest("y")  # another system


# -- the table ---------------------------------------------------------------------

def _table(path, digest="d1"):
    info = {"name": "t", "study_sha256": digest, "objectives": [], "kpis": {"k": {}}}
    return ResultsTable(path, info, {"car.Ms": "Real", "road.seed": "Integer",
                                     "road.kind": "String", "reservoir.compressor": "Boolean"},
                        ["k"], flush_interval=3600)


def _row(case, status="done", k=1.5):
    return {"case": case, "status": status, "error": None if status == "done" else "boom",
            "wall_s": 0.25, "worker": "tcp://w:1", "param.car.Ms": 2000.0 + case,
            "param.road.seed": case, "param.road.kind": "iso8608",
            "param.reservoir.compressor": bool(case % 2),
            "kpi.k": k if status == "done" else None}


def test_the_table_has_the_contracts_columns_types_and_metadata(tmp_path):
    t = _table(tmp_path / "s.parquet")
    t.open()
    t.add(_row(1))
    t.add(_row(0, "failed"))
    t.close()
    table = pq.read_table(tmp_path / "s.parquet")
    assert table.column_names == ["case", "status", "error", "wall_s", "worker", "traces",
                                  "param.car.Ms", "param.road.seed", "param.road.kind",
                                  "param.reservoir.compressor", "kpi.k"]
    assert [str(f.type) for f in table.schema] == ["int64", "string", "string", "double",
                                                   "string", "string", "double", "int64",
                                                   "string", "bool", "double"]
    rows = table.to_pylist()
    assert [r["case"] for r in rows] == [0, 1]  # by case
    assert math.isnan(rows[0]["kpi.k"]) and rows[0]["error"] == "boom"
    assert json.loads(table.schema.metadata[b"pneusim.study"])["study_sha256"] == "d1"
    assert not (tmp_path / "s.parquet.journal").exists()


def test_rows_not_yet_in_the_table_survive_in_the_journal(tmp_path):
    t = _table(tmp_path / "s.parquet")
    t.open()
    t.add(_row(0))
    t.add(_row(1, k=2.0))  # never flushed (interval 1 h): a study killed here
    t._file.write('{"case": 2, "sta')  # and a line cut in the middle
    t._file.flush()
    assert pq.read_table(tmp_path / "s.parquet").num_rows == 0
    again = _table(tmp_path / "s.parquet").open()
    assert sorted(again) == [0, 1] and again[1]["kpi.k"] == 2.0
    assert pq.read_table(tmp_path / "s.parquet").num_rows == 2  # merged at once


def test_a_table_of_another_study_is_refused_not_mixed(tmp_path):
    t = _table(tmp_path / "s.parquet")
    t.open()
    t.add(_row(0))
    t.close()
    with pytest.raises(StudyError, match=r"s\.parquet: written by another study .*--fresh"):
        _table(tmp_path / "s.parquet", digest="d2").open()
    assert _table(tmp_path / "s.parquet", digest="d2").open(fresh=True) == {}


# -- the optimiser, on a closed form -------------------------------------------------

def zdt1(x):
    """ZDT1 (Zitzler, Deb & Thiele 2000): Pareto front f2 = 1 - sqrt(f1) at x[1:] = 0."""
    f1 = x[0]
    g = 1.0 + 9.0 * np.mean(x[1:])
    return f1, g * (1.0 - math.sqrt(f1 / g))


def hypervolume(points, ref=(1.1, 11.0)):
    """Area dominated by ``points`` (both minimised) inside ``ref``, exact in 2-D."""
    pts = sorted(p for p in map(tuple, points) if p[0] < ref[0] and p[1] < ref[1])
    area, best = 0.0, ref[1]
    for i, (f1, f2) in enumerate(pts):
        best = min(best, f2)
        nxt = pts[i + 1][0] if i + 1 < len(pts) else ref[0]
        area += (nxt - f1) * (ref[1] - best)
    return area


def _run(sampler):
    factors = tuple(spec.Factor(f"u.x{i}", low=0.0, high=1.0) for i in range(6))
    opt = spec.Optimize(sampler=sampler, trials=300, seed=1, factors=factors, population=20)

    def evaluate(params):
        f1, f2 = zdt1(np.array([params[f"u.x{i}"] for i in range(6)]))
        return {"f1": f1, "f2": f2}

    st = optimize.optimize_function(opt, {"f1": "minimize", "f2": "minimize"}, evaluate,
                                    parallel=2)
    return np.array([t.values for t in st.trials])


def test_nsga2_finds_a_front_that_dominates_random_sampling():
    nsga, rand = _run("nsga2"), _run("random")
    hv_n = hypervolume(nsga[pareto(nsga, ["minimize"] * 2)])
    hv_r = hypervolume(rand[pareto(rand, ["minimize"] * 2)])
    exact = hypervolume(np.column_stack([np.linspace(0, 1, 2001), 1 - np.sqrt(np.linspace(0, 1, 2001))]))
    assert hv_n > hv_r + 0.1 * (exact - hv_r), (hv_n, hv_r, exact)
    # most of random sampling's front is dominated by NSGA-II's cases
    both = np.vstack([nsga, rand])
    front = pareto(both, ["minimize"] * 2)
    on_r = front[len(nsga):][pareto(rand, ["minimize"] * 2)]
    assert on_r.mean() < 0.5

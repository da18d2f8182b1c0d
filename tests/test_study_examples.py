"""The example studies (examples/studies/): each is checked against its system and
run shrunk (a few cases, short runs) on one local cluster, its figure drawn."""
import tomllib

import numpy as np
import pytest

import cosim
from cosim.studies import from_dict
from cosim.studies.prepare import prepare
from examples.studies.figures import TABLE_I, smallest_delivery
from tests.fresh import ROOT

STUDIES = ROOT / "examples" / "studies"
NAMES = ["lqr_tradeoff", "road_classes", "reservoir_sizing"]


def _shrunk(name):
    data = tomllib.loads((STUDIES / f"{name}.toml").read_text())
    data["stop"] = 1.5
    data["system"] = str((STUDIES / data["system"]).resolve())
    data["grid"] = {k: v[-2:] for k, v in data.get("grid", {}).items()}
    if "sample" in data:
        data["sample"]["n"] = 1
    if "optimize" in data:
        data["optimize"].update(trials=3, population=2)
    for kpi in data["kpis"].values():
        if "t0" in kpi.get("args", {}):
            kpi["args"]["t0"] = 0.5
    return data


@pytest.mark.parametrize("name", NAMES)
def test_an_example_study_is_valid_for_its_system(name):
    p = prepare(cosim.studies.read(STUDIES / f"{name}.toml"))
    expected = {"lqr_tradeoff": 96, "road_classes": 200, "reservoir_sizing": 24}[name]
    assert p.info["design"]["cases"] == expected


@pytest.mark.parametrize("name", NAMES)
def test_an_example_study_runs_and_draws_its_figure(client, tmp_path, name):
    data = _shrunk(name)
    png = tmp_path / f"{name}.png"
    res = cosim.study(from_dict(data, source=name), tmp_path / f"{name}.parquet",
                      scheduler=client, plot=png)
    assert res.failed == 0 and res.done == res.table.num_rows > 0
    assert png.stat().st_size > 20_000
    if name == "lqr_tradeoff":  # the paper's point is the first trial
        first = res.table.to_pylist()[0]
        assert {k: first[f"param.{k}"] for k in TABLE_I} == TABLE_I


def test_the_smallest_delivery_is_read_off_between_grid_points():
    m = np.array([0.01, 0.02, 0.03])
    assert smallest_delivery(m, np.array([4.0, 6.0, 9.0]), 5.0) == pytest.approx(0.015)
    assert smallest_delivery(m, np.array([6.0, 7.0, 9.0]), 5.0) == 0.01
    assert np.isnan(smallest_delivery(m, np.array([1.0, 2.0, 3.0]), 5.0))

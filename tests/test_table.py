"""Table interpolation against numpy.interp; malformed files name themselves."""
import copy

import numpy as np
import pytest

from models.table import Table, TableError


def _write(tmp_path, text, name="data.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_interpolation_matches_numpy_interp(tmp_path):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.01, 0.2, 40))
    y = rng.normal(size=(40, 3))
    lines = ["time,z_r,a_y,F_des"] + [",".join(f"{v:.17g}" for v in (ti, *yi))
                                      for ti, yi in zip(t, y)]
    table = Table.from_csv(_write(tmp_path, "\n".join(lines) + "\n"))
    assert table.columns == ("z_r", "a_y", "F_des") and table.time_name == "time"
    # Inside, at the rows themselves, and beyond both ends (held).
    query = np.concatenate([rng.uniform(t[0] - 1, t[-1] + 1, 500), t])
    got = np.array([table.value(q) for q in query])
    for j in range(3):
        np.testing.assert_allclose(got[:, j], np.interp(query, t, y[:, j]), rtol=1e-12,
                                   atol=1e-12)


def test_value_returns_a_copy_and_table_deep_copies(tmp_path):
    table = Table.from_csv(_write(tmp_path, "t, x\n0, 1\n1, 3\n"))
    assert table.columns == ("x",)
    v = table.value(-5.0)
    v[0] = 99.0
    assert table.value(-5.0)[0] == 1.0
    assert copy.deepcopy(table).value(0.25)[0] == pytest.approx(1.5)


def test_single_row_is_held():
    table = Table([2.0], [[4.0, 5.0]], ["a", "b"])
    np.testing.assert_array_equal(table.value(0.0), [4.0, 5.0])
    np.testing.assert_array_equal(table.value(9.0), [4.0, 5.0])


@pytest.mark.parametrize("text, why", [
    ("", "empty"),
    ("time\n0\n", "header"),
    ("time,x\n", "no data"),
    ("time,x\n0,1\n1\n", "line 3"),
    ("time,x\n0,1\n1,abc\n", "line 3"),
    ("time,x\n0,1\n1,2\n1,3\n", "strictly increasing"),
    ("time,x\n0,1\n1,nan\n", "finite"),
])
def test_malformed_csv_names_the_file(tmp_path, text, why):
    path = _write(tmp_path, text, name="bad_input.csv")
    with pytest.raises(TableError, match=why) as info:
        Table.from_csv(path)
    message = str(info.value)
    assert "bad_input.csv" in message and "\n" not in message


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(TableError, match="nowhere.csv"):
        Table.from_csv(tmp_path / "nowhere.csv")

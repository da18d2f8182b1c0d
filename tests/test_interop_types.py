"""All four FMI 2.0 types (issue 12.3), with the kit's Labeller (String and Enumeration
variables of every causality: text = prefix + count, echo = u_text, length =
strlen(u_text), mode = 1 + count % 3 of the type Mode {off 1, low 2, high 3}, y = u_int
+ 10 u_mode), as Modelica tools and Simulink export them.

- Strings are recorded when named (``--record``), CSV-quoted; left out of the default
  recording with a note; exchanged over String connections (fmi2GetString/
  fmi2SetString, in the Python loop: a plan without Strings keeps the C loop); set by
  bindings and ``--param``.
- An Enumeration is an fmi2Integer on the wire: Integer <-> Enumeration connections
  run, and a value that is no item of the end's type stops the run naming it.
- ``cosim export`` and ``cosim.save`` write Enumeration connectors as SSP 1.0 wants
  them (``ssc:Enumeration name=``, the type in ``ssd:Enumerations``), validated.
- ``cosim check`` and ``cosim run`` agree on every system of a set.

References: closed forms of the Labeller's equations.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import warnings

import numpy as np
import pytest

import cosim
from cosim import algorithm, ssp
from cosim.cli import main
from cosim.errors import SimulationError
from cosim.system import Connector, EnumerationItem, System
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")

MODE = {"off": 1, "low": 2, "high": 3}


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    d = tmp_path_factory.mktemp("types")
    return {"Labeller": cfmu.build("Labeller", d), "Block": cfmu.build("Block", d),
            "windows": cfmu.build("Block", d / "win", platforms=("win64",))}


def cosim_main(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def labellers(kit, u_text="ab", prefix="n="):
    """a.text -> b.u_text (String), a.length -> b.u_mode (Integer -> Enumeration),
    a.mode -> b.u_int (Enumeration -> Integer)."""
    s = System("labels", stop_time=0.5, step=0.1)
    s.add_component("a", str(kit["Labeller"]), parameters={
        "prefix": prefix, "u_text": u_text, "u_int": 0, "u_mode": EnumerationItem("off")})
    s.add_component("b", str(kit["Labeller"]))
    s.connect("a.text", "b.u_text")
    s.connect("a.length", "b.u_mode")
    s.connect("a.mode", "b.u_int")
    return s


def executor_kinds(fn):
    """``fn()`` and the kinds of the executors it ran ("C" or "Python")."""
    made, original = [], algorithm.executor_for

    def spy(plan, fast=True):
        made.append(original(plan, fast))
        return made[-1]
    algorithm.executor_for = spy
    try:
        result = fn()
    finally:
        algorithm.executor_for = original
    return result, [e.kind for e in made]


def test_strings_are_exchanged_recorded_when_named_and_csv_quoted(kit, tmp_path):
    prefix = 'say "hi", n='                        # a quote and a comma: CSV must quote
    ssd = cosim.save(labellers(kit, prefix=prefix), tmp_path / "labels.ssd")
    code, out, err = cosim_main("run", ssd, "--out", tmp_path / "r.csv", "--record", "a.text",
                                "--record", "b.echo", "--record", "b.length",
                                "--record", "b.y", "--record", "a.count")
    assert (code, err) == (0, "")
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "a.text", "b.echo", "b.length", "b.y", "a.count"]
    count = [int(float(r[5])) for r in rows[1:]]
    assert count == list(range(6))                                  # a step each 0.1 s
    assert [r[1] for r in rows[1:]] == [f"{prefix}{n}" for n in count]
    assert [r[2] for r in rows[1:]] == [r[1] for r in rows[1:]]     # echo = u_text = a.text
    assert [float(r[3]) for r in rows[1:]] == [len(f"{prefix}{n}") for n in count]
    # b.y = u_int + 10 u_mode = a.mode + 10 a.length, a.mode = 1 + count % 3
    assert [float(r[4]) for r in rows[1:]] == [1 + n % 3 + 10 * 2 for n in count]
    assert '"say ""hi"", n=0"' in (tmp_path / "r.csv").read_text().splitlines()[1]
    sidecar = json.loads((tmp_path / "r.json").read_text())
    assert sidecar["strings"] == ["a.text", "b.echo"] and sidecar["status"] == "completed"
    res = cosim.simulate(ssd, record=["a.text", "b.y"])
    assert res["a.text"].tolist() == [f"{prefix}{n}" for n in range(6)]
    assert res["b.y"].dtype == np.float64
    from cosim.view.run import read_csv   # cosim view draws the numbers, not the texts

    assert read_csv(tmp_path / "r.csv").names == ["b.length", "b.y", "a.count"]


def test_the_default_recording_leaves_strings_out_with_a_note(kit, tmp_path):
    ssd = cosim.save(labellers(kit), tmp_path / "labels.ssd")
    code, out, err = cosim_main("run", ssd, "--out", tmp_path / "d.csv")
    assert code == 0
    assert err.splitlines() == [
        "cosim: warning: String outputs are not recorded unless named: a.text, a.echo, "
        "b.text, b.echo; record them with --record COMPONENT.VARIABLE (record=[...])"]
    header = (tmp_path / "d.csv").read_text().splitlines()[0].split(",")
    assert header == ["time", "a.count", "a.mode", "a.length", "a.y", "b.count", "b.mode",
                      "b.length", "b.y"]
    assert "strings" not in json.loads((tmp_path / "d.json").read_text())


def test_strings_are_set_by_bindings_and_param(kit, tmp_path):
    ssd = cosim.save(labellers(kit, prefix="bound:"), tmp_path / "labels.ssd")
    res = cosim.simulate(ssd, record=["a.text"])
    assert res["a.text"][-1] == "bound:5"
    assert res.meta["parameters"]["a"]["prefix"] == "bound:"            # read back
    code, out, err = cosim_main("run", ssd, "--param", "a.prefix=over, ride",
                                "--record", "a.text", "--out", tmp_path / "p.csv")
    assert code == 0
    assert (tmp_path / "p.csv").read_text().splitlines()[-1].split(",", 1)[1] == '"over, ride5"'
    sidecar = json.loads((tmp_path / "p.json").read_text())
    assert sidecar["parameters"]["a"]["prefix"] == "over, ride"
    assert sidecar["overrides"] == {"a.prefix": "over, ride"}


def test_a_plan_without_strings_keeps_the_c_loop(kit):
    s = System("plain", stop_time=0.3, step=0.1)
    s.add_component("a", str(kit["Labeller"]), parameters={"u_int": 4})
    s.add_component("blk", str(kit["Block"]))
    s.connect("a.y", "blk.u")                          # Reals; Integers got, not set
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                # the note, unconnected inputs
        res, kinds = executor_kinds(lambda: cosim.simulate(s))
        assert kinds == ["C"]                          # a.text exists, but is not read
        np.testing.assert_allclose(res["blk.y"], 4 + 10 * 1)     # y = u_int + 10 u_mode
        res, kinds = executor_kinds(lambda: cosim.simulate(s, record=["a.text", "blk.y"]))
    assert kinds == ["Python"] and res["a.text"][-1] == "n=3"


def test_an_enumeration_input_given_no_item_stops_the_run(kit, tmp_path):
    s = labellers(kit, u_text="hello")                 # a.length = 5: no item of Mode
    with pytest.raises(SimulationError) as exc:
        cosim.simulate(s, out=tmp_path / "e.csv")
    assert str(exc.value) == ("component 'b': input u_mode is given 5 by a.length at "
                              "t = 0 s, which is no item of its enumeration (off=1, low=2, "
                              "high=3)")
    assert json.loads((tmp_path / "e.json").read_text())["status"] == "failed"


def test_export_and_save_write_enumeration_connectors_the_schema_takes(kit, tmp_path):
    ssd = cosim.save(labellers(kit), tmp_path / "labels.ssd")
    code, out, err = cosim_main("export", ssd, "--out", tmp_path / "labels.ssp")
    assert code == 0, err                               # ssp.write validates against the XSD
    back = cosim.load(tmp_path / "labels.ssp")
    assert back.enumerations == {"Mode": MODE}
    assert back.components["b"].connectors["u_mode"] == Connector("u_mode", "input",
                                                                  "Enumeration", None, "Mode")
    assert back.components["a"].connectors["length"].type == "Integer"
    again = cosim.save(back, tmp_path / "again.ssp")    # read and written again: still valid
    assert cosim.load(again).enumerations == {"Mode": MODE}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = cosim.simulate(ssd, record=["b.y", "b.mode"])
        exported = cosim.simulate(tmp_path / "labels.ssp", record=["b.y", "b.mode"])
    np.testing.assert_array_equal(ours.data["b.y"], exported.data["b.y"])
    # a connector declared in code as an Enumeration, without its type's name: save
    # takes the name and the items from the FMU
    s = labellers(kit)
    s.components["b"].connectors["u_mode"] = Connector("u_mode", "input", "Enumeration")
    saved = cosim.save(s, tmp_path / "code.ssd")
    assert 'ssc:Enumeration name="Mode"' in saved.read_text()
    assert cosim.load(saved).enumerations == {"Mode": MODE}


def agreement_systems(kit, tmp_path):
    """(name, system, whether it runs): the cases check and run must agree on."""
    def one(name, connect=(), **parameters):
        s = System(name, stop_time=0.3, step=0.1)
        s.add_component("a", str(kit["Labeller"]), parameters=parameters)
        s.add_component("blk", str(kit["Block"]))
        for start, end in connect:
            s.connect(start, end)
        return s

    cases = [
        ("types", labellers(kit), True),
        ("enum_to_int", one("e2i", [("a.mode", "a.u_int")]), True),
        ("int_to_enum", one("i2e", [("a.length", "a.u_mode")], u_text="abc"), True),
        ("string_param", one("sp", prefix="x,y=", u_text="q"), True),
        ("enum_item_binding", one("eib", u_mode=EnumerationItem("high")), True),
        ("enum_no_item", one("eni", u_mode=EnumerationItem("max")), False),
        ("enum_value_no_item", one("evi", u_mode=7), False),
        ("string_to_real", one("s2r", [("a.text", "blk.u")]), False),
        ("int_to_real", one("i2r", [("a.count", "blk.u")]), False),
        ("real_to_enum", one("r2e", [("blk.y", "a.u_mode")]), False),
        ("string_to_int", one("s2i", [("a.echo", "a.u_int")]), False),
        ("real_to_string", one("r2s", [("blk.y", "a.u_text")]), False),
    ]
    win = System("win", stop_time=0.3, step=0.1)
    win.add_component("w", str(kit["windows"]))
    cases.append(("windows_only", win, False))
    proxy = System("proxy", stop_time=0.3, step=0.1)
    proxy.add_component("p", f"proxyfmu://localhost?file={kit['Block']}")
    cases.append(("proxyfmu", proxy, False))
    out = []
    for name, system, runs in cases:
        out.append((name, ssp.write(system, tmp_path / f"{name}.ssd"), runs))
    return out


def test_check_and_run_agree_on_every_system(kit, tmp_path):
    for name, ssd, runs in agreement_systems(kit, tmp_path):
        check_code, _, check_err = cosim_main("check", ssd)
        run_code, _, run_err = cosim_main("run", ssd, "--out", tmp_path / f"{name}.csv")
        assert (check_code == 0, run_code == 0) == (runs, runs), (name, check_err, run_err)
        if not runs:   # the same one line
            assert len(run_err.splitlines()) == 1, (name, run_err)
            assert run_err.splitlines()[0] in check_err.splitlines(), (name, check_err, run_err)

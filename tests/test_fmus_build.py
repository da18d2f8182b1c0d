"""The FMU build: standards-clean model descriptions, the interface contract, and
reproducibility. Nothing here loads an FMU's binary, so it runs in-process."""
import re
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tests import fmu_tasks
from tests.fresh import ROOT, run_fresh

def _contract():
    """docs/interfaces.md's table of units, the contract: ``{unit: {variable:
    (causality, unit)}}``, unit ``None`` where the table gives none, ``"Boolean"`` for a
    Boolean. Notes in parentheses are not variables."""
    text = (ROOT / "docs" / "interfaces.md").read_text(encoding="utf-8")
    section = text.split("## Units and their variables", 1)[1].split("\n## ", 1)[0]
    out = {}
    for row in (line for line in section.splitlines() if line.startswith("| `")):
        fmu, inputs, outputs = [c.strip() for c in row.strip("|").split("|")]
        variables = {}
        for causality, cell in (("input", inputs), ("output", outputs)):
            while re.search(r"\([^()]*\)", cell):
                cell = re.sub(r"\([^()]*\)", "", cell)
            for name, unit in re.findall(r"`([^`]+)`(?:\s+([A-Za-z][^\s,;:]*))?", cell):
                unit = unit.replace("²", "2").replace("³", "3") if unit else None
                variables[name] = (causality, unit)
        out[fmu.strip("`")] = variables
    return out


CONTRACT = _contract()
#: Exponents (kg, m, s, A, K, rad) of the symbols the contract's units are made of.
_SYMBOLS = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1},
            "rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2},
            "Pa": {"kg": 1, "m": -1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
            "V": {"kg": 1, "m": 2, "s": -3, "A": -1}}


def si(unit):
    """SI base exponents of a unit string such as ``m/s2`` or ``N.s/m`` (FMI's
    spelling): symbols with optional integer powers, joined by ``.``, one ``/``."""
    out = {}
    for sign, part in zip((1, -1), unit.split("/", 1)):
        for factor in part.split("."):
            symbol, power = re.fullmatch(r"([A-Za-z]+)(-?\d*)", factor).groups()
            for base, e in _SYMBOLS[symbol].items():
                out[base] = out.get(base, 0) + sign * e * int(power or 1)
    return {k: v for k, v in out.items() if v}


def test_the_contract_has_a_row_for_every_unit_of_the_registry():
    """docs/interfaces.md and fmus/registry.py list the same units (docs/extending.md)."""
    from fmus.registry import UNITS
    assert sorted(CONTRACT) == sorted(UNITS)
    assert all(CONTRACT.values())


def test_the_si_check_reads_units_right():
    assert si("m/s2") == {"m": 1, "s": -2} and si("N.s/m") == {"kg": 1, "s": -1}
    assert si("W") == {"kg": 1, "m": 2, "s": -3} and si("kg/s") == {"kg": 1, "s": -1}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return fmu_tasks.build_once(tmp_path_factory.getbasetemp())


def _md(fmu_dir, unit):
    return read_model_description(str(fmu_dir / f"{unit}.fmu"), validate=False)


@pytest.mark.parametrize("unit", sorted(CONTRACT))
def test_fmpy_validate_finds_no_problem(fmu_dir, unit):
    assert validate_fmu(str(fmu_dir / f"{unit}.fmu")) == []


@pytest.mark.parametrize("unit", sorted(CONTRACT))
def test_contract_names_causality_and_si_units(fmu_dir, unit):
    md = _md(fmu_dir, unit)
    by_name = {v.name: v for v in md.modelVariables}
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    for name, (causality, unit_name) in CONTRACT[unit].items():
        v = by_name[name]
        assert v.causality == causality, name
        if unit_name == "Boolean":
            assert v.type == "Boolean" and v.unit is None, name
            continue
        assert v.unit == unit_name, name
        if unit_name is not None:
            base = units[unit_name]
            got = {k: getattr(base, k) for k in ("kg", "m", "s", "A", "K", "rad")
                   if getattr(base, k)}
            assert got == si(unit_name), name
            assert base.factor == 1.0 and base.offset == 0.0


@pytest.mark.parametrize("unit", sorted(CONTRACT))
def test_every_variable_described_every_real_has_a_unit(fmu_dir, unit):
    md = _md(fmu_dir, unit)
    for v in md.modelVariables:
        assert v.description, v.name
        # A Table column has the unit of the user's file, unknown at build time.
        if v.type == "Real" and not (unit == "Table" and v.name.startswith("y[")):
            assert v.unit, f"{unit}.{v.name} has no unit"


def test_physical_ranges_declared(fmu_dir):
    md = {u: {v.name: v for v in _md(fmu_dir, u).modelVariables} for u in CONTRACT}
    for unit, name in [("QuarterCar", "Ms"), ("Tyre", "kt"), ("PneumaticActuator", "Ab"),
                       ("Reservoir", "V"), ("PneumaticActuator", "p"),
                       ("Reservoir", "p_supply"), ("PressureController", "v_reg")]:
        assert md[unit][name].min == "0.0", (unit, name)
    assert md["PneumaticActuator"]["Cd"].max == "1.0"


def test_feedthrough_declared_as_the_interface_says(fmu_dir):
    def deps(unit):
        md = _md(fmu_dir, unit)
        return {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    tyre = deps("Tyre")
    assert tyre["F_tyre"] == ["v_r", "v_u", "z_r", "z_u"]
    qc = deps("QuarterCar")
    # eq (1): the tyre force acts on the wheel only, so z̈s does not feel it at once
    assert qc["a_s"] == ["F_act"] and qc["a_u"] == ["F_act", "F_tyre"]
    assert all(qc[n] == [] for n in ("z_s", "v_s", "z_u", "v_u", "defl", "defl_rate"))
    assert all(d == [] for d in deps("HalfCarRoll").values())
    assert all(d == [] for d in deps("PneumaticActuator").values())
    assert all(d == [] for d in deps("Reservoir").values())
    assert deps("LqrQuarterCar")["F_des"] == ["defl", "defl_tyre", "v_s", "v_u"]
    assert len(deps("PressureController")["v_reg"]) == 5


def test_capability_flags_and_default_experiment(fmu_dir):
    for unit in CONTRACT:
        md = _md(fmu_dir, unit)
        cs = md.coSimulation
        assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
        assert cs.canSerializeFMUstate and cs.needsExecutionTool
        assert float(md.defaultExperiment.stopTime) == 10.0
        assert float(md.defaultExperiment.stepSize) == 1e-3


def test_bundle_has_no_top_level_models_or_fmus(fmu_dir):
    for unit in CONTRACT:
        with zipfile.ZipFile(fmu_dir / f"{unit}.fmu") as zf:
            names = zf.namelist()
            tops = {n.split("/")[1] for n in names if n.startswith("resources/")}
            assert tops <= {"pythonfmu", "requirements.txt", "slavemodule.txt",
                            "__pycache__"} | {
                t for t in tops if re.fullmatch(r"pneusim_[0-9a-f]{10}_[a-z_]+(_fmu\.py)?", t)}
            assert not {"models", "fmus"} & tops
            # the top-level bytecode is the entry module's, nothing importable as models
            cached = [n.split("/")[2] for n in names if n.startswith("resources/__pycache__/")]
            assert len(cached) == 1
            assert re.fullmatch(r"pneusim_[0-9a-f]{10}_[a-z_]+_fmu\.[\w-]+\.pyc", cached[0])
            for n in names:
                if n.endswith(".py") and "/fmus/" in n:
                    text = zf.read(n).decode()
                    assert not re.search(r"^\s*(from|import) (models|fmus)\b", text, re.M), n
            assert zf.read("resources/requirements.txt").split() == [b"numpy>=1.24",
                                                                     b"scipy>=1.10"]


def test_two_builds_are_byte_identical(fmu_dir, tmp_path):
    again = fmu_tasks.build(tmp_path / "again")
    assert sorted(p.name for p in again) == sorted(p.name for p in fmu_dir.glob("*.fmu"))
    for p in again:
        assert p.read_bytes() == (fmu_dir / p.name).read_bytes(), p.name
    guids = {_md(fmu_dir, u).guid for u in CONTRACT}
    assert len(guids) == len(CONTRACT)


def test_every_bundled_module_travels_with_its_checked_hash_bytecode(fmu_dir):
    """PEP 552: flags 0b11 (hash-based, checked), then the source's hash, for this
    interpreter's cache tag, beside every .py of the bundle."""
    import importlib.util
    import sys

    tag = sys.implementation.cache_tag
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as zf:
            names = set(zf.namelist())
            sources = [n for n in names if n.endswith(".py")]
            assert any(n.endswith("/fmus/base.py") for n in sources), fmu.name
            for n in sources:
                folder, _, file = n.rpartition("/")
                pyc = zf.read(f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc")
                assert pyc[:4] == importlib.util.MAGIC_NUMBER, n
                assert int.from_bytes(pyc[4:8], "little") == 0b11, n
                assert pyc[8:16] == importlib.util.source_hash(zf.read(n)), n


def test_an_instantiated_fmu_compiles_none_of_its_modules(fmu_dir):
    compiled = run_fresh("tests.fmu_tasks:compiled_on_instantiate",
                         str(fmu_dir / "QuarterCar.fmu"))
    assert compiled["imported"] > 10        # its models and runtime came from the bundle
    assert compiled["compiled"] == []


def test_sources_hash_and_import_rewrite():
    from fmus import build
    files = {"models/a.py": b"x = 1\n", "fmus/b.py": b"from models.a import x\n"}
    h = build.sources_hash(files)
    assert re.fullmatch(r"[0-9a-f]{10}", h)
    assert build.sources_hash(dict(reversed(list(files.items())))) == h
    assert build.sources_hash({**files, "models/a.py": b"x = 2\n"}) != h
    text = "from models.a import x\nfrom fmus.base import Y\nimport models.a as a\n"
    assert build.rewrite_imports(text, "pkg") == (
        "from pkg.models.a import x\nfrom pkg.fmus.base import Y\nimport pkg.models.a as a\n")
    with pytest.raises(build.BuildError, match="import models"):
        build.rewrite_imports("import models.a\n", "pkg")


def test_unknown_unit_is_a_one_line_error(tmp_path):
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(tmp_path),
                           "NoSuchUnit"], cwd=str(fmu_tasks.ROOT), capture_output=True,
                          text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "NoSuchUnit" in proc.stderr


def test_largest_steps_declared_where_a_units_model_has_one(fmu_dir):
    """The pneusim MaxStep annotation (docs/interfaces.md), read as any tool would:
    the pressure law's 2.7 ms (docs/physics.md §5), the actuator's tested 10 ms, and
    the LQRs' 1/(20 f_max) from the closed-loop poles of python-control's design."""
    import numpy as np

    from cosim import modeldesc
    from tests.reference import half_car, quarter_car, quarter_car_lqr_gain

    def max_step(unit):
        ms = modeldesc.read(fmu_dir / f"{unit}.fmu").max_step
        return None if ms is None else ms.value

    assert max_step("PressureController") == 2.7e-3
    assert max_step("PneumaticActuator") == 0.01
    A, B = quarter_car()
    poles = np.linalg.eigvals(A - B @ quarter_car_lqr_gain())
    assert max_step("LqrQuarterCar") == pytest.approx(
        2 * np.pi / (20 * np.abs(poles).max()), rel=1e-6)             # 4.76 ms: 10.5 Hz
    # index (8), Table I weights, no cross term; python-control's design
    import control
    A, B, _ = half_car()
    K, _, _ = control.lqr(A, B, np.diag([16.0, 16.0, 4e4, 16.0]), np.diag([1e-9, 1e-9]))
    poles = np.linalg.eigvals(A - B @ np.asarray(K))
    assert max_step("LqrHalfCar") == pytest.approx(
        2 * np.pi / (20 * np.abs(poles).max()), rel=1e-6)             # 7.4 ms: 6.7 Hz
    for unit in ("Road", "Tyre", "QuarterCar", "HalfCarRoll", "Reservoir", "Table"):
        assert max_step(unit) is None, unit


def test_ranges_where_the_models_hold_and_run_results_declared(fmu_dir):
    from cosim import modeldesc

    def md(unit):
        return modeldesc.read(fmu_dir / f"{unit}.fmu")
    act = md("PneumaticActuator").checks
    assert (act["T"].min, act["T"].max) == (200.0, 400.0)
    assert (act["p_gauge"].min, act["p_gauge"].max) == (-1000.0, None)
    assert (act["p_over_supply"].min, act["p_over_supply"].max) == (None, 1000.0)
    assert md("Tyre").checks["contact"].min == 1.0
    assert md("PressureController").checks["saturated"].max == 0.0
    assert md("Reservoir").checks["supply_low"].max == 0.0
    assert set(md("Reservoir").summary) >= {"m_dot_mean", "m_dot_peak", "m_dot_needed",
                                           "t_supply_low"}
    assert all(c.reason for u in CONTRACT for c in md(u).checks.values())

"""The client's side of a study before anything runs: the system checked against its
FMUs, every case's parameters typed as their FMU variables, the KPIs imported, the
system packed for the workers, and the table's metadata.

Every user error here is a :class:`~cosim.errors.StudyError` naming the study file
and the key (``lqr.toml: grid."lqr.rho9": no variable 'rho9' in component 'lqr'``);
no FMU is loaded in the client.
"""
from __future__ import annotations

import copy
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CosimError, StudyError
from . import design
from .worker import load_callable


@dataclass
class Prepared:
    study: object
    system: object
    types: dict            # varied name -> FMI type
    units: dict            # varied name -> unit
    variables: dict        # varied name -> modeldesc.Variable
    archive: bytes         # the system as .ssp
    modules: dict          # shipped KPI module files
    info: dict             # the table's pneusim.study metadata
    stop: float = 0.0
    step: float = 0.0
    cases: list = field(default_factory=list)  # grid/sample: every case's params

    def typed(self, params: dict, where: str = "") -> dict:
        """``params`` typed as their FMU variables (an int grid value on a Real is a
        float; a float from a distribution on an Integer must be whole)."""
        from ..api import _typed

        try:
            return {n: _typed(self.variables[n], v, n) for n, v in params.items()}
        except CosimError as exc:
            raise StudyError(f"{self.study.source}: {where}{exc}") from None


def _section(study, name) -> str:
    from .spec import _q

    if name in study.params:
        return f"params.{_q(name)}"
    if name in study.grid:
        return f"grid.{_q(name)}"
    part = "sample" if study.sample is not None else "optimize"
    return f"{part}.params.{_q(name)}"


def prepare(study) -> Prepared:
    """Check ``study`` (a :class:`~cosim.studies.spec.Study`) and prepare its run."""
    from .. import api
    from ..resolve import resolve

    src = study.source
    if not study.system.is_file():
        raise StudyError(f"{src}: system: {study.system}: no such file")
    try:
        system = api.load(study.system)
        report = resolve(system, study.algorithm)
        report.raise_if_errors()
    except CosimError as exc:
        raise StudyError(f"{src}: system: {exc}") from None
    models = report.models
    # every name once, with a value of its own, checked as simulate checks an override
    names = {**study.params}
    for name, values in study.grid.items():
        names[name] = values[0]
    cases = design.cases(study) if study.optimize is None else []
    if cases:
        names.update({n: v for n, v in cases[0].items() if n not in names})
    for f in (study.optimize.factors if study.optimize else ()):
        names[f.name] = f.values[0] if f.values else f.low
    variables = {}
    for name, value in names.items():
        try:
            api._apply_params(copy.deepcopy(system), {name: value})
        except CosimError as exc:
            raise StudyError(f"{src}: {_section(study, name)}: {exc}") from None
        comp, var = name.split(".", 1)
        variables[name] = models[comp].variable(var, comp)
    try:
        stop = api._times(system, None, study.stop, study.step)
        if study.record is not None:
            api._record_list(study.record, models)
    except CosimError as exc:
        raise StudyError(f"{src}: {exc}") from None
    varied = study.varied
    prepared = Prepared(
        study=study, system=system,
        types={n: variables[n].type for n in varied},
        units={n: variables[n].unit or "" for n in varied},
        variables=variables, archive=_archive(study.system, system),
        modules=_kpi_modules(study), info={}, stop=stop[1], step=stop[2])
    prepared.typed(study.params, "params: ")
    prepared.cases = [prepared.typed(c, f"case {i}: ") for i, c in enumerate(cases)]
    prepared.info = _info(study, system, models, prepared)
    return prepared


def _archive(path: Path, system) -> bytes:
    """The system as an ``.ssp`` (its FMUs inside): what the workers get."""
    from .. import api

    if path.suffix.lower() == ".ssp":
        return path.read_bytes()
    with tempfile.TemporaryDirectory(prefix="cosim-study-") as tmp:
        target = Path(tmp) / f"{system.name or 'system'}.ssp"
        try:
            api.save(system, target)
        except CosimError as exc:
            raise StudyError(f"{path}: cannot pack the system for the workers: {exc}") from None
        return target.read_bytes()


def _kpi_modules(study) -> dict:
    """Import every KPI (and the plot) by name; a module beside the study file
    (``<study dir>/NAME.py``) is shipped to the workers with it, any other must be
    importable on the workers (installed, as models.metrics is)."""
    shipped = {}
    names = [(f"kpis.{n}.function", k.function) for n, k in study.kpis.items()]
    if study.plot:
        names.append(("plot", study.plot))
    for key, spec in names:
        top = spec.partition(":")[0].split(".")[0]
        local = study.base / f"{top}.py"
        if local.is_file():
            if str(study.base) not in sys.path:
                sys.path.insert(0, str(study.base))
            if key != "plot":
                shipped[local.name] = local.read_bytes()
        try:
            load_callable(spec)
        except (ImportError, AttributeError, TypeError) as exc:
            raise StudyError(f"{study.source}: {key}: cannot import {spec!r}: "
                             f"{type(exc).__name__}: {exc}") from None
    return shipped


def _info(study, system, models, prepared) -> dict:
    """The table's ``pneusim.study`` metadata (TEAM.md's contract, and more keys)."""
    from .. import api

    identity = api._identity(study.system, system)
    sha = identity.get("sha256")
    design_info = {"kind": "optimize" if study.optimize else
                   ("grid" if study.grid else "") + ("+" if study.grid and study.sample else "")
                   + (study.sample.method if study.sample else "") or "single",
                   "cases": len(prepared.cases) if study.optimize is None
                   else study.optimize.trials}
    return {
        "name": study.name,
        "description": study.description,
        "system": str(study.system),
        "system_sha256": sha,
        "study_sha256": study.digest(sha),
        "study_file": study.source,
        "objectives": [{"kpi": k, "direction": d} for k, d in study.objectives.items()],
        "kpis": {n: {"unit": k.unit, "description": k.description, "function": k.function,
                     "args": k.args} for n, k in study.kpis.items()},
        "params": {n: {"unit": prepared.units[n], "type": prepared.types[n]}
                   for n in study.varied},
        "fixed": study.params,
        "design": design_info,
        "run": {"start": system.start_time, "stop": prepared.stop, "step": prepared.step,
                "algorithm": study.algorithm},
        "fmus": {n: {"guid": md.guid, "path": str(md.path)} for n, md in models.items()},
        "versions": api.versions("dask", "distributed", "pyarrow", "optuna"),
    }

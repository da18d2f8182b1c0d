"""Helpers for the interop tests: build small FMUs, compile C hosts, run in-process tasks.

Functions that load an FMU into Python run through ``tests.fresh.run_fresh`` (a new
interpreter each), so that PythonFMU FMUs never share ``sys.modules`` with pytest.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy

from examples.thirdparty import build as thirdparty
from examples.thirdparty.hosts import ecos_command, ecos_executable

NATIVE = Path(__file__).resolve().parent / "native"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"

PROBE_SLAVE = '''
import os
import numpy as np
import scipy.special
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Probe(Fmi2Slave):
    """y' = u; g = gamma(5) from scipy; where numpy and a probe module were found."""
    author = "pneusim tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.g = 0.0
        self.probe = -1.0
        self.numpy_in_expected = -1.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("g", causality=Fmi2Causality.output))
        self.register_variable(Real("probe", causality=Fmi2Causality.output))
        self.register_variable(Real("numpy_in_expected", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = float(np.float64(self.y) + self.u * step_size)
        self.g = float(scipy.special.gamma(5.0))
        try:
            import pneusim_probe
        except ImportError:
            return True
        self.probe = float(pneusim_probe.VALUE)
        where = os.path.dirname(os.path.dirname(os.path.realpath(np.__file__)))
        self.numpy_in_expected = float(where == os.path.realpath(pneusim_probe.NUMPY_SITE))
        return True
'''


def gcc() -> str | None:
    """Path of gcc, or None."""
    return thirdparty.gcc()


def build_probe_fmu(out_dir: Path) -> Path:
    """Build the PythonFMU FMU ``Probe.fmu`` (no shim) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    script = out_dir / "probe.py"
    script.write_text(PROBE_SLAVE)
    exe = Path(sys.executable).with_name("pythonfmu")
    subprocess.run([str(exe), "build", "-f", str(script), "-d", str(out_dir)],
                   check=True, capture_output=True, text=True, cwd=out_dir)
    return out_dir / "Probe.fmu"


def compile_c(sources: list[Path], out: Path, *, shared: bool) -> Path:
    """Compile C sources (e.g. ``tests/native/host.c``) with fmpy's FMI headers."""
    return thirdparty.compile_c(sources, out, shared=shared, include=(NATIVE,))


def extract(fmu: Path, dest: Path) -> Path:
    """Unzip an FMU into ``dest`` and return ``dest``."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def run_c_host(host: Path, fmu_dir: Path, ident: str, guid: str, h: float, n: int,
               in_vr: int, in_value: float, out_vrs: list[int],
               env: dict | None = None) -> dict[str, float]:
    """Run ``tests/native/host.c`` on an extracted FMU; return {vr or flag: value}."""
    so = fmu_dir / "binaries" / "linux64" / f"{ident}.so"
    uri = (fmu_dir / "resources").as_uri()
    cmd = [str(host), str(so), uri, guid, repr(h), str(n), str(in_vr), repr(in_value),
           *map(str, out_vrs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"host failed ({proc.returncode}): {proc.stderr.strip()}")
    pairs = (line.split("=", 1) for line in proc.stdout.split())
    return {k: float(v) for k, v in pairs}


def fmpy_probe_in_process(fmu: str, h: float, t_end: float, u: float) -> dict:
    """Simulate ``Probe.fmu`` with fmpy here; report outputs and the libpythons mapped."""
    result = fmpy.simulate_fmu(fmu, stop_time=t_end, step_size=h, output_interval=h,
                               start_values={"u": u}, output=["y", "g"])
    maps = Path("/proc/self/maps").read_text().splitlines()
    libs = {line.split()[-1] for line in maps
            if "libpython" in line.rsplit("/", 1)[-1]}
    return {"y": float(result["y"][-1]), "g": float(result["g"][-1]),
            "libpythons": sorted(libs)}


NATIVE_FMUS = thirdparty.FMUS
"""Third-party example FMUs: directory under examples/thirdparty/ → modelIdentifier."""


def build_native_fmu(name: str, out_dir: Path) -> Path:
    """Build ``examples/thirdparty/<name>`` into ``out_dir/<modelIdentifier>.fmu``."""
    return thirdparty.build_fmu(name, out_dir)


# -- Part B: whole systems in our master, libcosim and ecos ----------------------------

ROOT = Path(__file__).resolve().parent.parent


def has_shim(fmu: Path) -> bool:
    """True if the FMU already carries the libpython shim (the packer may add it)."""
    from fmus.shim import REAL_LIBRARY
    with zipfile.ZipFile(fmu) as z:
        return f"binaries/linux64/{REAL_LIBRARY}" in z.namelist()


def build_tree(tmp: Path, units=None) -> Path:
    """A copy of the repository's system layout with freshly built FMUs, under ``tmp``.

    ``tmp/build/fmus`` holds our FMUs (built in a fresh interpreter, shimmed unless the
    packer did it), ``tmp/build/thirdparty`` the third-party example FMUs, ``tmp/examples``
    the system files, so their relative sources resolve as in the
    repository.
    """
    from fmus.shim import shim_fmu
    from tests.fresh import run_fresh
    fmus = [Path(p) for p in run_fresh("fmus.build:build_all", str(tmp / "build" / "fmus"),
                                       units)]
    for fmu in fmus:
        if not has_shim(fmu):
            shim_fmu(fmu)
    thirdparty.build_all(tmp / "build" / "thirdparty")
    dst = tmp / "examples"
    dst.mkdir(parents=True, exist_ok=True)
    for ssd in (ROOT / "examples").glob("*.ssd"):
        shutil.copy(ssd, dst / ssd.name)
    return tmp


def simulate(path, columns: list[str], algorithm: str = "gauss-seidel",
             stop: float | None = None) -> dict:
    """Run a system (path or System) with our master; return ``{column: ndarray}``."""
    import cosim
    res = cosim.simulate(path, stop=stop, record=[c for c in columns if c != "time"],
                         algorithm=algorithm)
    return {c: res[c].copy() for c in ["time", *columns] if c in res.columns}


def libcosim_step_fmu(fmu: str, step: float, n: int, start: dict | None = None) -> dict:
    """Load one FMU in libcosim, set ``start`` values by name, step it ``n`` times.

    Returns whether the steps succeeded, the time reached and every Real output.
    """
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(round(step * 1e9))
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="unit"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    variables = {v.name.decode(): v for v in ex.slave_variables(index)}
    setters = {CosimVariableType.REAL.value: ex.real_initial_value,
               CosimVariableType.INTEGER.value: ex.integer_initial_value,
               CosimVariableType.BOOLEAN.value: ex.boolean_initial_value,
               CosimVariableType.STRING.value: ex.string_initial_value}
    for name, value in (start or {}).items():
        v = variables[name]
        setters[v.type](index, v.reference, value)
    outputs = [v for v in variables.values()
               if v.causality == CosimVariableCausality.OUTPUT.value
               and v.type == CosimVariableType.REAL.value]
    ok = ex.step(n)
    values = obs.last_real_values(index, [v.reference for v in outputs])
    return {"ok": bool(ok), "time": ex.status().current_time / 1e9,
            "outputs": {v.name.decode(): x for v, x in zip(outputs, values)}}


def libcosim_run_ssp(ssp: str, step: float, stop: float, columns: list[str]) -> dict:
    """Run an .ssp in libcosim; return the final values of ``component.variable`` columns."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(ssp, step_size=round(step * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ok = ex.simulate_until(round(stop * 1e9))
    out = {}
    for info in ex.slave_infos():
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(info.index)}
        comp = info.name.decode()
        wanted = [c.split(".", 1)[1] for c in columns if c.split(".", 1)[0] == comp]
        values = obs.last_real_values(info.index, [refs[w] for w in wanted])
        out.update({f"{comp}.{w}": x for w, x in zip(wanted, values)})
    return {"ok": bool(ok), "values": out}


def ecos_runs() -> str | None:
    """None if ``ecos`` starts, else why not (missing libtbb12, say)."""
    exe = ecos_executable()
    if exe is None:
        return "ecospy is not installed"
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True)
    if proc.returncode != 0:
        return f"ecos does not start: {proc.stderr.strip()[:200]} (needs libtbb12)"
    return None


def run_ecos(ssp: Path, step: float, stop: float, parameter_set: str | None = None) -> Path:
    """Run ``ecos simulate`` on an .ssp with only PATH set; return the CSV it wrote.

    ecos applies a component's inline parameter binding only when its ParameterSet is
    named with ``--parameterSet``.
    """
    cmd = ecos_command(ssp, step=step, stop=stop, parameter_set=parameter_set)
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ssp.parent,
                          env={"PATH": "/usr/bin:/bin"}, timeout=600)
    csv = ssp.with_suffix(".csv")
    if proc.returncode != 0 or not csv.exists():
        raise RuntimeError(f"ecos failed ({proc.returncode}): {proc.stdout[-2000:]}"
                           f"{proc.stderr[-2000:]}")
    return csv


def read_ecos_csv(csv: Path) -> dict:
    """ecos's CSV as ``{"time": ..., "component.variable": ...}`` arrays (Real columns)."""
    import numpy as np
    with open(csv) as f:
        header = [h.strip() for h in f.readline().split(",")]
    keep = [i for i, h in enumerate(header) if h == "time" or h.endswith("[REAL]")]
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2, usecols=keep)
    names = [header[i].removesuffix("[REAL]").replace("::", ".", 1) for i in keep]
    return {n: data[:, k] for k, n in enumerate(names)}


def parameter_set_names(ssp: Path) -> set[str]:
    """Names of the inline ``ssv:ParameterSet``s of an .ssp's SystemStructure.ssd."""
    from lxml import etree
    with zipfile.ZipFile(ssp) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    return {p.get("name") for p in root.iterfind(".//ssv:ParameterSet", ns)}


def export_ssp(ssd: str, out: str) -> str:
    """``cosim export`` in this process (run it fresh: it loads the FMUs' descriptions)."""
    from cosim.resolve import export_ssp as export
    return str(export(ssd, out).path)

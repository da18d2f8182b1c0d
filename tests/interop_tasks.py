"""Helpers for the interop tests: build small FMUs, compile C hosts, run in-process tasks.

Functions that load an FMU into Python run through ``tests.fresh.run_fresh`` (a new
interpreter each), so that PythonFMU FMUs never share ``sys.modules`` with pytest.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy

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
    return shutil.which(os.environ.get("CC", "gcc"))


def build_probe_fmu(out_dir: Path) -> Path:
    """Build the PythonFMU FMU ``Probe.fmu`` (no shim) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    script = out_dir / "probe.py"
    script.write_text(PROBE_SLAVE)
    exe = Path(sys.executable).with_name("pythonfmu")
    subprocess.run([str(exe), "build", "-f", str(script), "-d", str(out_dir)],
                   check=True, capture_output=True, text=True, cwd=out_dir)
    return out_dir / "Probe.fmu"


def compile_c(sources: list[Path], out: Path, *, shared: bool, extra=()) -> Path:
    """Compile C sources with gcc and fmpy's FMI headers; raise with gcc's message."""
    cmd = [gcc(), "-O2", "-Wall", "-Werror", f"-I{FMI_HEADERS}", f"-I{NATIVE}",
           *map(str, sources), "-o", str(out), *extra, "-lm", "-ldl"]
    if shared:
        cmd[1:1] = ["-shared", "-fPIC"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"gcc failed for {out.name}:\n{proc.stderr}")
    return out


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


NATIVE_FMUS = {"tyre": "ThirdPartyTyre", "quarter_car": "ThirdPartyQuarterCar"}
"""Native test FMUs: directory under tests/native/ → modelIdentifier."""


def build_native_fmu(name: str, out_dir: Path) -> Path:
    """Compile ``tests/native/<name>/<name>.c`` and zip it with its modelDescription.

    Returns the path of ``<modelIdentifier>.fmu`` in ``out_dir``. The C sources go into
    the FMU's ``sources/`` too, as an FMU from another tool would ship them.
    """
    ident = NATIVE_FMUS[name]
    src_dir = NATIVE / name
    out_dir.mkdir(parents=True, exist_ok=True)
    so = compile_c([src_dir / f"{name}.c"], out_dir / f"{ident}.so", shared=True)
    fmu = out_dir / f"{ident}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(src_dir / "modelDescription.xml", "modelDescription.xml")
        z.write(so, f"binaries/linux64/{ident}.so")
        for source in (src_dir / f"{name}.c", NATIVE / "fmi2_cs.h"):
            z.write(source, f"sources/{source.name}")
    return fmu

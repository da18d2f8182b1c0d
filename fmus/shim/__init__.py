"""Build the libpython shim that lets C/C++ hosts run our PythonFMU FMUs.

PythonFMU's Linux binary leaves the Python C-API undefined and relies on the host
having Python loaded. ``shim.c`` (next to this file) becomes the FMU's
``binaries/linux64/<modelIdentifier>.so``: it loads libpython when the host has none,
points the interpreter at this venv's site-packages, and forwards the FMI 2.0 CS API to
PythonFMU's real library, shipped beside it as ``binaries/linux64/pythonfmu-export.so``.
See ``docs/interop.md``.

Build time only: this module is not copied into the FMUs.
"""
from __future__ import annotations

import functools
import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

import fmpy

SOURCE = Path(__file__).with_name("shim.c")
REAL_LIBRARY = "pythonfmu-export.so"
"""File name of PythonFMU's library inside the FMU, next to the shim."""
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"


class ShimError(RuntimeError):
    """The shim cannot be built (no compiler, no shared libpython, bad FMU)."""


def find_python_library() -> Path:
    """Return the shared libpython of the running interpreter.

    Looks in ``LIBDIR`` (pyenv, python.org builds) and the multiarch directory
    (Debian), by soname first, since the unversioned ``.so`` link is a dev file.
    """
    cv = sysconfig.get_config_var
    version = cv("LDVERSION") or f"{sys.version_info.major}.{sys.version_info.minor}"
    names = [cv("INSTSONAME"), cv("LDLIBRARY"), f"libpython{version}.so.1.0",
             f"libpython{version}.so"]
    dirs = [cv("LIBDIR"), cv("LIBPL"), Path(sys.base_prefix) / "lib"]
    if cv("LIBDIR") and cv("MULTIARCH"):
        dirs.insert(1, Path(cv("LIBDIR")) / cv("MULTIARCH"))
    for d in filter(None, dirs):
        for n in filter(None, names):
            if n.endswith(".a"):
                continue
            candidate = Path(d) / n
            if candidate.is_file():
                return candidate.resolve()
    raise ShimError(f"no shared libpython for {sys.executable} "
                    f"(looked for {names} in {[str(d) for d in dirs if d]})")


def find_site_packages() -> list[Path]:
    """Return the site-packages directories of the running interpreter (the venv)."""
    return [Path(p) for p in site.getsitepackages() if Path(p).is_dir()]


def _c_string(text: str) -> str:
    # JSON string escapes (\\, \", \uXXXX for controls) are valid C for ASCII paths.
    if not text.isascii():
        raise ShimError(f"non-ASCII path not supported in the shim: {text!r}")
    return json.dumps(text)


def build_shim(dest_so: Path, *, python_lib: Path | None = None,
               site_packages: list[Path] | Path | None = None,
               python_home: Path | None = None) -> Path:
    """Compile ``shim.c`` into ``dest_so`` with gcc and return its path.

    Parameters
    ----------
    dest_so : Path
        Output shared library, normally ``binaries/linux64/<modelIdentifier>.so``.
    python_lib : Path, optional
        libpython to load in hosts without Python; default: this interpreter's.
    site_packages : list of Path, optional
        Directories put on ``sys.path`` (with their ``.pth`` files); default: this
        interpreter's site-packages (the venv's).
    python_home : Path, optional
        ``PYTHONHOME`` for the embedded interpreter; default ``sys.base_prefix``.
    """
    dest_so = Path(dest_so)
    lib = Path(python_lib) if python_lib else find_python_library()
    if isinstance(site_packages, (str, Path)):
        site_packages = [site_packages]
    sp = [Path(p) for p in site_packages] if site_packages is not None \
        else find_site_packages()
    home = Path(python_home) if python_home else Path(sys.base_prefix)
    gcc = shutil.which(os.environ.get("CC", "gcc"))
    if gcc is None:
        raise ShimError("no C compiler: install gcc (or set CC) to build the FMU shim")
    config = (f"#define PNEUSIM_PYTHON_LIB {_c_string(str(lib))}\n"
              f"#define PNEUSIM_PYTHON_HOME {_c_string(str(home))}\n"
              f"#define PNEUSIM_SITE_PACKAGES {_c_string(os.pathsep.join(map(str, sp)))}\n")
    dest_so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pneusim_shim_") as tmp:
        (Path(tmp) / "shim_config.h").write_text(config)
        cmd = [gcc, "-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=default",
               f"-I{tmp}", f"-I{FMI_HEADERS}", str(SOURCE), "-o", str(dest_so),
               "-ldl", "-lpthread"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ShimError(f"gcc failed building {dest_so.name}: {proc.stderr.strip()}")
    return dest_so


def model_identifier(fmu: Path) -> str:
    """Return the co-simulation modelIdentifier of an FMU file."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    if md.coSimulation is None:
        raise ShimError(f"{fmu}: not a co-simulation FMU")
    return md.coSimulation.modelIdentifier


def shim_fmu(fmu_in: Path, fmu_out: Path | None = None, **build_options) -> Path:
    """Put the shim into a built PythonFMU FMU (in place unless ``fmu_out`` is given).

    The FMU's ``binaries/linux64/<id>.so`` becomes ``pythonfmu-export.so`` and the shim
    takes its name. Applying it twice is refused, since the real library would be lost.
    ``build_options`` go to :func:`build_shim`.
    """
    fmu_in = Path(fmu_in)
    fmu_out = Path(fmu_out) if fmu_out else fmu_in
    ident = model_identifier(fmu_in)
    binary, real = f"binaries/linux64/{ident}.so", f"binaries/linux64/{REAL_LIBRARY}"
    with zipfile.ZipFile(fmu_in) as z:
        names = z.namelist()
        if binary not in names:
            raise ShimError(f"{fmu_in}: has no {binary}")
        if real in names:
            raise ShimError(f"{fmu_in}: already has the shim ({real} exists)")
        entries = [(info, z.read(info)) for info in z.infolist()]
    shim = _shim_bytes(_options_key(build_options))
    with tempfile.TemporaryDirectory(prefix="pneusim_shim_") as tmp:
        partial = Path(tmp) / "out.fmu"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            for info, data in entries:
                if info.filename == binary:
                    z.writestr(_renamed(info, real), data)
                    z.writestr(_renamed(info, binary), shim)
                else:
                    z.writestr(info, data)
        fmu_out.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(partial), fmu_out)
    return fmu_out


def _options_key(options: dict) -> tuple:
    """Hashable form of :func:`build_shim`'s keyword options."""
    def text(v):
        if isinstance(v, (list, tuple)):
            return json.dumps([str(p) for p in v])
        return None if v is None else str(v)
    options = dict(options)
    if isinstance(options.get("site_packages"), (str, Path)):
        options["site_packages"] = [options["site_packages"]]
    return tuple(sorted((k, text(v)) for k, v in options.items()))


@functools.lru_cache(maxsize=8)
def _shim_bytes(options: tuple) -> bytes:
    """The compiled shim for these build options: one gcc run for all FMUs of a build."""
    kw = dict(options)
    if kw.get("site_packages") is not None:
        kw["site_packages"] = [Path(p) for p in json.loads(kw["site_packages"])]
    with tempfile.TemporaryDirectory(prefix="pneusim_shim_") as tmp:
        return build_shim(Path(tmp) / "shim.so", **kw).read_bytes()


def _renamed(info: zipfile.ZipInfo, name: str) -> zipfile.ZipInfo:
    new = zipfile.ZipInfo(name, date_time=info.date_time)
    new.compress_type = zipfile.ZIP_DEFLATED
    new.external_attr = info.external_attr
    return new

"""Build time: the reproducible build of every unit FMU.

Each FMU bundles the modules of ``models/`` and ``fmus/`` its unit imports under a package
``pneusim_<hash>_<unit>`` (hash: first 10 hex of a sha256 over the bundled sources,
sorted by path; unit: the FMU name in snake case), with the ``from models``/``from fmus``
import lines rewritten to it, and an entry module ``pneusim_<hash>_<unit>_fmu`` for the
PythonFMU loader. All PythonFMU FMUs of a process share one interpreter and
``sys.modules``, so no FMU of ours ever puts a top-level ``models`` or ``fmus`` there,
two builds of different sources never mix, and no FMU imports from the directory of
another (a host may delete an FMU's directory once it has unloaded it).

Same sources, same bytes: the modelDescription.xml is written from the declarations
(``fmus.modeldescription``), the GUID is a uuid5 of the sources hash, the unit name and
the description, and the zip has sorted entries with fixed timestamps.

Usage: ``python -m fmus.build --out DIR`` or :func:`build_all`.
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

import pythonfmu

from .modeldescription import model_description
from .registry import UNITS, unit_class

ROOT = Path(__file__).resolve().parent.parent
PYTHONFMU_DIR = Path(pythonfmu.__file__).resolve().parent

#: Runtime modules of ``fmus`` bundled besides the units'.
RUNTIME = ("__init__", "base")
#: Default platform binaries: PythonFMU's C++ loader. ``fmus/shim`` may replace one.
DEFAULT_BINARIES = {
    "linux64": PYTHONFMU_DIR / "resources/binaries/linux64/libpythonfmu-export.so",
    "win64": PYTHONFMU_DIR / "resources/binaries/win64/pythonfmu-export.dll",
}
REQUIREMENTS = b"numpy>=1.24\nscipy>=1.10\n"
_GUID_NAMESPACE = uuid.UUID("6f1d7c0e-3b52-4a8e-9a57-0d6c2f1e8b41")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_FROM = re.compile(r"^(\s*)from (models|fmus)([.\s])", re.M)
_IMPORT = re.compile(r"^(\s*)import (models|fmus)\b(.*)$", re.M)


class BuildError(RuntimeError):
    """The sources cannot be bundled (one-line message)."""


def bundled_sources():
    """Return ``{relative path: bytes}`` of the sources every FMU bundles, sorted."""
    files = {p.relative_to(ROOT).as_posix(): p.read_bytes()
             for p in sorted((ROOT / "models").rglob("*.py"))
             if "__pycache__" not in p.parts}
    for mod in RUNTIME + tuple(sorted(set(UNITS.values()))):
        path = ROOT / "fmus" / f"{mod}.py"
        if path.exists():  # a missing unit module fails when that unit is built
            files[f"fmus/{mod}.py"] = path.read_bytes()
    return dict(sorted(files.items()))


def sources_hash(files):
    """First 10 hex of a sha256 over ``{path: bytes}``, by sorted path."""
    h = hashlib.sha256()
    for path in sorted(files):
        data = files[path]
        h.update(path.encode() + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()[:10]


def rewrite_imports(text, package, path="<source>"):
    """Point the ``from models``/``from fmus`` lines of ``text`` at ``package``."""
    text = _FROM.sub(lambda m: f"{m[1]}from {package}.{m[2]}{m[3]}", text)

    def _import(m):
        if " as " not in m[3]:
            raise BuildError(f"{path}: write 'import {m[2]}...' as 'from {m[2]} import ...'"
                             f" or with 'as', so the bundle can rename the package")
        return f"{m[1]}import {package}.{m[2]}{m[3]}"
    return _IMPORT.sub(_import, text)


def imported_closure(files, start):
    """The paths of ``files`` that module ``start`` imports, transitively.

    Read from the sources (``ast``): relative imports within ``models/``, and
    ``from models``/``from fmus`` (and ``import models.x as y``) anywhere, also inside
    functions; ``from models import half_car`` names the module ``models/half_car.py``.
    The two package ``__init__`` files always come along. An FMU bundles only these:
    every file is extracted, and later removed, in every process that loads the FMU.
    """
    todo, seen = [start], set()
    while todo:
        path = todo.pop()
        if path in seen or path not in files:
            continue
        seen.add(path)
        package = path.split("/")[0]
        for node in ast.walk(ast.parse(files[path], filename=path)):
            if isinstance(node, ast.ImportFrom):
                if node.level == 1:
                    parts = [package] + ([node.module] if node.module else [])
                elif node.level == 0 and (node.module or "").split(".")[0] in ("models",
                                                                              "fmus"):
                    parts = node.module.split(".")
                else:
                    continue
                base = "/".join(parts)
                todo.append(f"{base}.py")
                todo += [f"{base}/{a.name}.py" for a in node.names]
            elif isinstance(node, ast.Import):
                todo += [a.name.replace(".", "/") + ".py" for a in node.names
                         if a.name.split(".")[0] in ("models", "fmus")]
    return seen | ({"models/__init__.py", "fmus/__init__.py"} & set(files))


def bundle(files, package):
    """Return the ``resources/`` entries of the bundle ``package`` (``{arcname: bytes}``)."""
    out = {f"resources/{package}/__init__.py":
           b'"""pneusim models and FMU runtime, bundled by fmus.build (generated)."""\n'}
    for path, data in files.items():
        text = data.decode("utf-8")
        if path.startswith("fmus/"):
            text = rewrite_imports(text, package, path)
        elif _IMPORT.search(text) or _FROM.search(text):
            raise BuildError(f"{path}: models/ must import its siblings relatively")
        out[f"resources/{package}/{path}"] = text.encode("utf-8")
    for p in sorted(PYTHONFMU_DIR.glob("*.py")):
        out[f"resources/pythonfmu/{p.name}"] = p.read_bytes()
    out["resources/requirements.txt"] = REQUIREMENTS
    return out


def entry_module(package, module, cls_name):
    """Source of the entry module: the loader finds ``class <Name>(Fmi2Slave):``.

    PythonFMU 0.7.0's loader re-executes this file at every fmi2Instantiate (globals:
    this module's dict) and then releases a reference to the module dict that it never
    owned. A module without functions has few references to its dict, so the second
    instance in a process would find a freed dict. Taking one reference per execution
    balances the loader's release.
    """
    return (f'"""Entry of the {cls_name} FMU for the PythonFMU loader (generated)."""\n'
            "import ctypes as _ctypes\n\n"
            f"from {package}.fmus.{module} import {cls_name} as Fmi2Slave\n\n"
            "# Balance the loader's release of this dict (see fmus/build.py).\n"
            "_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))\n\n\n"
            f"class {cls_name}(Fmi2Slave):\n"
            f'    """The unit {cls_name} of {package}."""\n').encode("utf-8")


def pack_fmu(dest, model_identifier, entries, binaries=None):
    """Write an FMU zip with sorted entries and fixed timestamps.

    Parameters
    ----------
    dest : Path
        The ``.fmu`` to write.
    model_identifier : str
        Names the binaries ``binaries/<platform>/<model_identifier>.<ext>``.
    entries : dict
        ``{arcname: bytes}``: modelDescription.xml and resources.
    binaries : dict, optional
        ``{platform: path}`` of the FMI binaries; default :data:`DEFAULT_BINARIES`
        (drop a different loader in here, e.g. a C shim).
    """
    entries = dict(entries)
    for platform, path in (DEFAULT_BINARIES if binaries is None else binaries).items():
        path = Path(path)
        entries[f"binaries/{platform}/{model_identifier}{path.suffix}"] = path.read_bytes()
    dest = Path(dest)
    tmp = dest.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            info.create_system = 3
            zf.writestr(info, entries[name])
    tmp.replace(dest)
    return dest


def snake(name):
    """``LqrQuarterCar`` -> ``lqr_quarter_car``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


_COMPILE = r"""
import json, pathlib, py_compile, sys
root = pathlib.Path(sys.argv[1])
for name in json.loads(sys.stdin.read()):
    src = root / name
    py_compile.compile(str(src), cfile=str(root / (name + "c")), dfile=name, doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
"""


def bytecode(entries):
    """``{arcname of .pyc: bytes}`` for every ``.py`` of ``entries``, checked-hash pycs.

    Without them every process compiles the bundled modules again when it instantiates
    an FMU (its extracted directory is new): about 0.1 s for the pneumatic quarter car's
    seven FMUs. A checked-hash pyc (PEP 552) carries a hash of its source instead of a
    timestamp, so it is used only while it matches the source beside it, whatever the
    extraction did to the files' times, and an interpreter of another version ignores
    it (its cache tag is in the name). Compiled in a child with ``PYTHONHASHSEED=0``:
    set constants are marshalled in hash order, and the FMU must be the same bytes on
    every build.
    """
    sources = {n: d for n, d in entries.items() if n.endswith(".py")}
    tag = sys.implementation.cache_tag
    if not sources or tag is None:
        return {}
    with tempfile.TemporaryDirectory(prefix="pneusim_pyc_") as tmp:
        root = Path(tmp)
        for name, data in sources.items():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_bytes(data)
        env = dict(os.environ, PYTHONHASHSEED="0", PYTHONDONTWRITEBYTECODE="1")
        proc = subprocess.run([sys.executable, "-c", _COMPILE, str(root)], env=env,
                              input=json.dumps(sorted(sources)), capture_output=True,
                              text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling the bundled sources failed: "
                             f"{proc.stderr.strip().splitlines()[-1:]}")
        out = {}
        for name in sources:
            folder, _, file = name.rpartition("/")
            out[f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc"] = \
                (root / (name + "c")).read_bytes()
        return out


def build_unit(name, out_dir, files, h, binaries=None):
    """Build the FMU of unit ``name`` into ``out_dir``; return its path.

    ``h`` is the sources hash. The package is ``pneusim_<h>_<unit>``: one per FMU, so an
    FMU never imports a module from another FMU's directory (which its host may have
    deleted after unloading it). Its modules travel with their bytecode
    (:func:`bytecode`).
    """
    if f"fmus/{UNITS[name]}.py" not in files:
        raise BuildError(f"fmus/{UNITS[name]}.py is missing (unit {name})")
    cls = unit_class(name)
    package = f"pneusim_{h}_{snake(name)}"
    probe = model_description(cls, name, guid="{}")
    guid = "{%s}" % uuid.uuid5(_GUID_NAMESPACE, f"{h}:{name}:" +
                               hashlib.sha256(probe).hexdigest())
    needed = imported_closure(files, f"fmus/{UNITS[name]}.py")
    entries = bundle({p: d for p, d in files.items() if p in needed}, package)
    entry = f"{package}_fmu"
    entries[f"resources/{entry}.py"] = entry_module(package, UNITS[name], name)
    entries["resources/slavemodule.txt"] = entry.encode()
    entries["modelDescription.xml"] = model_description(cls, name, guid)
    entries.update(bytecode(entries))
    return pack_fmu(Path(out_dir) / f"{name}.fmu", name, entries, binaries)


def build_all(out_dir="build/fmus", units=None, binaries=None, shim=True):
    """Build the FMUs of ``units`` (default: all of :data:`UNITS`) into ``out_dir``.

    With ``shim`` (the default, on Linux) each FMU's ``binaries/linux64/<id>.so`` is the
    libpython shim of ``fmus.shim``, so that a host that has never heard of Python can
    instantiate it on this machine; PythonFMU's own library travels beside it. Without a
    C compiler the build warns and ships PythonFMU's library alone.

    Returns
    -------
    list of Path
        The FMUs written, in the order of :data:`UNITS`.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    files = bundled_sources()
    h = sources_hash(files)
    names = list(UNITS) if units is None else list(units)
    unknown = [n for n in names if n not in UNITS]
    if unknown:
        raise BuildError(f"unknown unit(s) {unknown}; known: {', '.join(UNITS)}")
    paths = [build_unit(n, out_dir, files, h, binaries) for n in names]
    if shim and sys.platform.startswith("linux"):
        _add_shim(paths)
    return paths


def _add_shim(paths):
    """Swap the libpython shim into each FMU (one gcc run for the whole build)."""
    from .shim import ShimError, shim_fmu

    try:
        for path in paths:
            shim_fmu(path)
    except (ShimError, OSError) as exc:
        print(f"fmus.build: warning: FMUs built without the libpython shim ({exc}); "
              "C/C++ hosts will need LD_PRELOAD=<libpython>", file=sys.stderr)


def main(argv=None):
    """Command line: ``python -m fmus.build [--out DIR] [UNIT ...]``."""
    ap = argparse.ArgumentParser(prog="python -m fmus.build", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/fmus", help="output directory (build/fmus)")
    ap.add_argument("--no-shim", action="store_true",
                    help="ship PythonFMU's binary alone (C/C++ hosts then need LD_PRELOAD)")
    ap.add_argument("units", nargs="*", help="units to build (default: all)")
    args = ap.parse_args(argv)
    try:
        paths = build_all(args.out, args.units or None, shim=not args.no_shim)
    except BuildError as e:
        print(f"fmus.build: {e}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())

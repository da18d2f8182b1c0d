"""The same system for every tool: an exported .ssp that libcosim and ecos can run.

``cosim export`` writes the .ssp; this module makes the copy that all four contenders
of the comparison run (our master, the minimal loop, libcosim, ecos), so they load
the very same files:

- FMUs without the libpython shim get it (``fmus.shim.shim_fmu``): ecos embeds no
  Python. Under a Python host the shim finds the interpreter and only forwards calls.
- libcosim 0.0.6's SSP parser reads the attribute node of ``osp:Algorithm`` (its
  ``xmlns:osp`` declaration) as the algorithm's name and fails with "Unknown
  algorithm: <xmlattr>"; declaring the namespace once on the root element instead is
  the same XML and avoids it (proposed for ``cosim/sspwrite.py``, see
  docs/performance.md).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from benchmarks.timing import ROOT

OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_OSP_DECL = f' xmlns:osp="{OSP_NS}"'


def ecos_executable() -> Path | None:
    """ecospy's ``ecos`` command line, made executable (the wheel drops the bit), or None."""
    try:
        import ecospy
    except ImportError:
        return None
    binaries = Path(ecospy.__file__).parent / "binaries"
    for name in ("ecos", "proxyfmu"):
        exe = binaries / name
        if exe.exists() and not os.access(exe, os.X_OK):
            exe.chmod(exe.stat().st_mode | 0o100)
    exe = binaries / "ecos"
    return exe if exe.exists() else None


def osp_namespace_on_root(ssd_text: str) -> str:
    """The SSD with every ``xmlns:osp`` declaration moved to the root element."""
    if _OSP_DECL not in ssd_text:
        return ssd_text
    body = ssd_text.replace(_OSP_DECL, "")
    return re.sub(r"<ssd:SystemStructureDescription\b",
                  lambda m: m.group(0) + _OSP_DECL, body, count=1)


def osp_base_step(ssd_text: str) -> float | None:
    """The ``osp:FixedStepAlgorithm baseStepSize`` of an SSD, s (None if absent).

    libcosim and ecos step a component at a multiple of the base step only (its
    ``osp:StepSizeHint`` rounded to one), so the exported SSD gives the fastest rate as
    the base step; a tool told a coarser step would run the pneumatic units too slowly.
    """
    m = re.search(r'FixedStepAlgorithm[^>]*baseStepSize="([^"]+)"', ssd_text)
    return float(m.group(1)) if m else None


def _has_shim(fmu: Path) -> bool:
    from fmus.shim import REAL_LIBRARY

    with zipfile.ZipFile(fmu) as z:
        return f"binaries/linux64/{REAL_LIBRARY}" in z.namelist()


def export(ssd: Path, out_dir: Path) -> Path:
    """Export ``ssd`` and make the shared copy: ``out_dir/<name>/`` and ``<name>.ssp``.

    Returns the .ssp; its extracted directory (``SystemStructure.ssd`` and
    ``resources/``) sits next to it, for libcosim.
    """
    from fmus.shim import shim_fmu

    out_dir.mkdir(parents=True, exist_ok=True)
    raw = out_dir / f"{ssd.stem}.export.ssp"
    subprocess.run([sys.executable, "-m", "cosim", "export", str(ssd), "--out", str(raw)],
                   cwd=ROOT, check=True, capture_output=True, text=True)
    tree = out_dir / ssd.stem
    shutil.rmtree(tree, ignore_errors=True)
    with zipfile.ZipFile(raw) as z:
        z.extractall(tree)
    doc = tree / "SystemStructure.ssd"
    doc.write_text(osp_namespace_on_root(doc.read_text(encoding="utf-8")), encoding="utf-8")
    for fmu in sorted((tree / "resources").glob("*.fmu")):
        if not _has_shim(fmu):
            shim_fmu(fmu)
    ssp = out_dir / f"{ssd.stem}.ssp"
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(tree.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(tree).as_posix())
    raw.unlink()
    return ssp


def ecos_cmd(ssp: Path, stop: float, step: float) -> list[str]:
    """``ecos simulate`` of the .ssp: single-threaded, no CSV, warnings only."""
    return [str(ecos_executable()), "simulate", "--path", str(ssp), "--stepSize", repr(step),
            "--stopTime", repr(stop), "--noParallel", "--noCsv", "-l", "warn"]

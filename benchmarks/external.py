"""The same system for every tool: an exported .ssp that libcosim and ecos can run.

``cosim export`` writes the .ssp; this module makes the copy that all four contenders
of the comparison run (our master, the minimal loop, libcosim, ecos), so they load
the very same files:

- FMUs without the libpython shim get it (``fmus.shim.shim_fmu``): ecos embeds no
  Python. Under a Python host the shim finds the interpreter and only forwards calls.
- ``cosim/sspwrite.py`` declares the ``osp`` namespace once, on the root element:
  libcosim 0.0.6's SSP parser would read a declaration on ``osp:Algorithm`` as the
  algorithm's name ("Unknown algorithm: <xmlattr>"), so the export is run as written.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from benchmarks.timing import ROOT
from examples.thirdparty.hosts import ecos_command

OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"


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


def ecos_cmd(ssp: Path, stop: float, step: float, parameter_set: str = "road") -> list[str]:
    """``ecos simulate`` of the .ssp: single-threaded, no CSV, warnings only.

    ecos applies the inline bindings of the one ``ssv:ParameterSet`` named on its command
    line (docs/interop.md): the road's, so it runs the same bump as the other masters.
    The reservoir's set (``m_dot_2 = 0``) is its input's default anyway.
    """
    return ecos_command(ssp, step=step, stop=stop, parameter_set=parameter_set, csv=False)

"""Tiny PythonFMU test FMUs, built by the tests into a temporary directory.

The build runs in a subprocess (PythonFMU imports the script to write its model
description, and an FMU must not later run in a process that imported its source).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = {"CosimTestBlock": HERE / "cosimtest_block.py"}


def build(out_dir: str | Path) -> dict[str, Path]:
    """Build every test FMU into ``out_dir``; return ``{model name: FMU path}``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = {}
    for name, script in SCRIPTS.items():
        fmu = out_dir / f"{name}.fmu"
        if not fmu.exists():
            code = ("import sys; from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])")
            subprocess.run([sys.executable, "-c", code, str(script), str(out_dir)],
                           check=True, capture_output=True, cwd=str(out_dir))
        result[name] = fmu
    return result

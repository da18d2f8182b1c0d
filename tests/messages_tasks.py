"""Runs of our PythonFMU units for tests/test_messages.py, in a fresh interpreter."""
from __future__ import annotations


def table_error(fmu_dir: str, file: str, tmp: str) -> str:
    """The error of a run of our Table unit told to read ``file`` (missing)."""
    import cosim
    from cosim.errors import CosimError

    s = cosim.System("table", stop_time=0.01, step=1e-3)
    s.add_component("table", f"{fmu_dir}/Table.fmu", parameters={"file": file})
    try:
        cosim.simulate(s, out=f"{tmp}/table.csv")
    except CosimError as exc:
        return str(exc)
    return "no error"

"""N independent copies of a system in one system, built in code with the System API.

``replicate(system, n)`` copies every component of ``system`` as ``<name>_<i>`` with
its parameters and rate, and every connection between them, for i = 1..n; the copies
share nothing, so a master's cost should grow linearly with n. :func:`write_scaled`
writes the result as an .ssd for ``cosim.simulate`` and any other SSP tool.
"""
from __future__ import annotations

from pathlib import Path

from cosim import ssp
from cosim.system import System


def replicate(system: System, n: int) -> System:
    """A system of ``n`` independent copies of ``system`` (components ``name_i``)."""
    if n < 1:
        raise ValueError(f"replicate: n must be >= 1, got {n}")
    out = System(f"{system.name}_x{n}", start_time=system.start_time,
                 stop_time=system.stop_time, step=system.step,
                 description=f"{n} independent copies of {system.name}")
    out.units = dict(system.units)
    for i in range(1, n + 1):
        for comp in system.components.values():
            copy = out.add_component(f"{comp.name}_{i}", comp.path or comp.source,
                                     parameters=comp.parameters, rate=comp.rate)
            copy.connectors = dict(comp.connectors)
            copy.parameter_units = dict(comp.parameter_units)
        for c in system.connections:
            out.connect(f"{c.start[0]}_{i}.{c.start[1]}", f"{c.end[0]}_{i}.{c.end[1]}",
                        factor=c.transformation.factor if c.transformation else None,
                        offset=c.transformation.offset if c.transformation else None,
                        suppress_unit_conversion=c.suppress_unit_conversion)
    return out


def write_scaled(ssd: Path, n: int, out_dir: Path) -> Path:
    """Write ``n`` copies of the system in ``ssd`` as ``out_dir/<name>_x<n>.ssd``."""
    system = replicate(ssp.read(ssd), n)
    return ssp.write(system, Path(out_dir) / f"{system.name}.ssd")

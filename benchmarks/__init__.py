"""Performance benchmarks of the co-simulation workbench (``make bench``).

``python -m benchmarks.run --out out/bench`` measures, in one run and side by side:
the example systems in our master (with the master's own share of the wall time), the
exported quarter-car pneumatic system in our master, libcosim, ecos and a minimal fmpy
loop (whole processes), the monolithic ODE of the same physics, and the scaling of the
master with N independent quarter cars. See ``docs/performance.md``.

Every measurement that loads FMUs runs in a fresh interpreter (``benchmarks.worker``),
so PythonFMU FMUs never share ``sys.modules`` with the harness or with each other's runs.
"""

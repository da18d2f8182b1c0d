"""The clock loop (libcosim's ``execution``): an algorithm, a clock, observers.

The execution initializes the algorithm, samples it at every communication point for
its observers, and always terminates and frees the slaves, also when a step fails; the
observers are told how the run ended before the error goes on to the caller.
"""
from __future__ import annotations

import numpy as np

from .errors import OutputError, SimulationError


class Execution:
    """Run ``algorithm`` from ``start`` to ``stop`` and show every sample to ``observers``.

    Parameters
    ----------
    algorithm : cosim.algorithm.FixedStepAlgorithm
    observers : list of cosim.observers.Observer
    meta : dict
        Provenance handed to the observers (the CSV sidecar writes it).
    """

    def __init__(self, algorithm, observers=(), meta=None):
        self.algorithm = algorithm
        self.observers = list(observers)
        self.meta = dict(meta or {})

    def run(self, start: float, stop: float, parameters=None) -> None:
        alg = self.algorithm
        values = np.empty(len(alg.columns))
        error = None
        started = []
        try:
            for obs in self.observers:
                obs.start(alg.columns, alg.units, self.meta)
                started.append(obs)
            alg.initialize(start, stop, parameters)
            self._notify(alg.time, alg.sample(values))
            while not alg.done:
                t = alg.step()
                self._notify(t, alg.sample(values))
            alg.terminate()
        except BaseException as exc:
            error = exc
            raise
        finally:
            self._close(started, error)

    def _notify(self, t, values):
        for obs in self.observers:
            obs.observe(t, values)

    def _close(self, started, error):
        """Tell the observers, then free every slave even if one of these fails."""
        problems = []
        for obs in started:
            try:
                obs.finish(error)
            except Exception as exc:  # keep freeing the rest
                problems.append(exc)
        for slave in self.algorithm.slaves.values():
            try:
                slave.free()
            except Exception as exc:
                problems.append(exc)
        if problems and error is None:
            if isinstance(problems[0], OutputError):  # the last rows or the sidecar
                raise problems[0]
            raise SimulationError(f"while closing the run: {problems[0]}")

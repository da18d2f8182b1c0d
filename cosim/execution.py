"""The clock loop (libcosim's ``execution``): an algorithm, a clock, observers.

The execution initializes the algorithm, samples it at every communication point for
its observers, terminates the slaves and frees them, also when a step fails; the
observers are told how the run ended before the error goes on to the caller. A model
that ends the run (:class:`~cosim.errors.ModelTerminated`) ends it without an error:
the provenance then holds ``terminated_by`` (component, time). With
``free_slaves=False`` the slaves are left to the caller, to be reset
(:meth:`cosim.algorithm.FixedStepAlgorithm.reset`) and run again, or freed.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from . import interrupts
from .errors import CosimWarning, ModelTerminated, OutputError, SimulationError


class Execution:
    """Run ``algorithm`` from ``start`` to ``stop`` and show every sample to ``observers``.

    Parameters
    ----------
    algorithm : cosim.algorithm.FixedStepAlgorithm
    observers : list of cosim.observers.Observer
    meta : dict
        Provenance handed to the observers (the CSV sidecar writes it).
    free_slaves : bool
        Free every slave when the run ends (else the caller owns them).
    """

    #: communication points per call of the algorithm's advance() (and per block of
    #: samples the observers see at once)
    BLOCK = 256
    #: wall time after which a block ends early (s): the observers (the CSV) see the
    #: samples at least this often, and a signal is handled at least this soon after
    #: the block's last step
    BLOCK_SECONDS = 0.05

    def __init__(self, algorithm, observers=(), meta=None, *, free_slaves=True,
                 strict=False):
        self.algorithm = algorithm
        self.observers = list(observers)
        self.meta = dict(meta or {})
        self.free_slaves = free_slaves
        #: a value an FMU did not take (read back after initialization) is an error
        self.strict = strict

    def run(self, start: float, stop: float, parameters=None) -> None:
        """Run and observe; raise what ended the run early. A signal (SIGINT, SIGTERM)
        raises :class:`~cosim.interrupts.Interrupted`, also when it made an FMU call
        fail; the samples made before it are observed first, and the clean-up (the
        observers told, the slaves freed) is not cut short by another signal."""
        alg = self.algorithm
        values = np.empty(len(alg.columns))
        error, reached = None, None
        started = []
        self._decode = _text_decoder(alg)
        if self._decode is not None:   # the observers write these columns as text
            self.meta["strings"] = list(alg.plan.string_columns)
        try:
            for obs in self.observers:
                obs.start(alg.columns, alg.units, self.meta)
                started.append(obs)
            alg.initialize(start, stop, parameters)
            self._parameters_read_back(alg)
            self._notify(alg.time, alg.sample(values))
            reached = alg.time
            # blocks of steps: the C loop of the algorithm runs a block in one call, and
            # observers may take a block at once (Observer.observe_block)
            times = np.empty(self.BLOCK)
            rows = np.empty((self.BLOCK, len(values)))
            clock = time.monotonic
            while not alg.done:
                interrupts.check()  # a signal whose exception an FMU's wrapper swallowed
                k, step_error = alg.advance(times, rows, clock() + self.BLOCK_SECONDS)
                if k:
                    self._notify_block(times[:k], rows[:k])
                    reached = float(times[k - 1])
                if isinstance(step_error, ModelTerminated):   # the model is done: so are we
                    self.update_meta({"terminated_by": step_error.record()})
                    break
                if step_error is not None:
                    raise step_error
            alg.terminate()
            interrupts.check()
        except BaseException as exc:
            error = interrupts.attribute(exc)
            if isinstance(error, interrupts.Interrupted) and error.time is None:
                error.time = reached  # the last communication point observed
        with interrupts.deferred():
            self._close(started, error)
        if error is not None:
            raise error

    def _parameters_read_back(self, alg):
        """What the FMUs hold of the values set, read back after initialization: into
        the provenance (``parameters`` then lists what is held, ``parameters_checked``
        says so, ``parameters_not_taken`` what was not), and a warning per value not
        taken; with :attr:`strict`, the first is an error (the provenance says what
        was held all the same, so a failed run's sidecar too names only values read
        back)."""
        fields = {"parameters": alg.read_back, "parameters_checked": True}
        if alg.not_taken:
            not_taken = {}
            for m in alg.not_taken:
                not_taken.setdefault(m.component, {})[m.variable] = {"wanted": m.wanted,
                                                                     "actual": m.actual}
            fields["parameters_not_taken"] = not_taken
        self.update_meta(fields)
        if alg.not_taken and self.strict:
            more = f" (and {len(alg.not_taken) - 1} more)" if len(alg.not_taken) > 1 else ""
            raise SimulationError(f"{alg.not_taken[0]}{more}; --strict refuses it")
        for miss in alg.not_taken:
            warnings.warn(f"{miss}; --strict makes this an error", CosimWarning,
                          stacklevel=3)

    def update_meta(self, fields: dict) -> None:
        """Add ``fields`` to the run's provenance, and tell the observers that keep it
        (``Observer.update_meta``: the CSV sidecar)."""
        self.meta.update(fields)
        for obs in self.observers:
            update = getattr(obs, "update_meta", None)
            if update is not None:
                update(fields)

    def _notify(self, t, values):
        if self._decode is not None:
            values = self._decode(values[None, :])[0]
        for obs in self.observers:
            obs.observe(t, values)

    def _notify_block(self, times, rows):
        if self._decode is not None:
            rows = self._decode(rows)
        for obs in self.observers:
            block = getattr(obs, "observe_block", None)
            if block is not None:
                block(times, rows)
            else:  # an observer of its own with observe() only
                for t, values in zip(times, rows):
                    obs.observe(t, values)

    def _close(self, started, error):
        """Tell the observers, then free every slave even if one of these fails."""
        problems = []
        for obs in started:
            try:
                obs.finish(error)
            except Exception as exc:  # keep freeing the rest
                problems.append(exc)
        for slave in self.algorithm.slaves.values() if self.free_slaves else ():
            try:
                slave.free()
            except Exception as exc:
                problems.append(exc)
        if problems and error is None:
            if isinstance(problems[0], OutputError):  # the last rows or the sidecar
                raise problems[0]
            raise SimulationError(f"while closing the run: {problems[0]}")


def _text_decoder(alg):
    """None if no String is recorded; else ``decode(rows)``: the rows as objects, the
    String columns' codes (:class:`cosim.plan.Texts`) turned into their texts."""
    plan = alg.plan
    if not plan.string_columns:
        return None
    wanted = set(plan.string_columns)
    cols = np.array([k for k, name in enumerate(alg.columns) if name in wanted])
    texts = plan.texts.values

    def decode(rows):
        out = rows.astype(object)
        for k in cols:
            out[:, k] = [texts[int(c)] for c in rows[:, k]]
        return out
    return decode

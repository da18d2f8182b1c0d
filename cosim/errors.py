"""User-facing errors. The command line prints their message on one line, exits 2."""
from __future__ import annotations

import errno
import os
from contextlib import contextmanager
from pathlib import Path


class CosimError(Exception):
    """Base of every error a user can cause; its message names the file, component or variable."""

    #: the exit status of the command line for this error
    exit_status = 2


class SystemDescriptionError(CosimError):
    """A malformed or inconsistent system description (SSD/SSP/SSV, or one built in code)."""


class FmuLoadError(CosimError):
    """An FMU that is missing, unreadable or not an FMI 2.0 co-simulation FMU."""


class IncompatibleConnectionError(CosimError):
    """A connection that cannot be made: output to output, type mismatch, incompatible units."""


class SimulationError(CosimError):
    """A failure during a run: an FMU returned error/discard, a loop did not converge."""


class SlaveLostError(SimulationError):
    """An FMU in a process of its own (``--isolate``) that crashed, exited or did not
    answer in time (``--step-timeout``): the message names the component, the signal
    or the timeout, the call and the time. The command line exits 3."""

    exit_status = 3


class ModelTerminated(SimulationError):
    """A model ended the run, as FMI 2.0 (§4.2.3) lets a co-simulation slave do:
    ``fmi2DoStep`` returned fmi2Discard and ``fmi2GetBooleanStatus(fmi2Terminated)``
    says true. Not a failure: the run stops there with every sample made so far.

    ``component`` ended it; ``time`` is its last completed communication point (the
    step from there was not made); ``last_successful_time`` is how far the FMU says it
    got within that step (``fmi2LastSuccessfulTime``), or None.
    """

    def __init__(self, component: str, time: float, last_successful_time: float | None = None):
        super().__init__(component, time, last_successful_time)  # pickles (worker processes)
        self.component, self.time = component, time
        self.last_successful_time = last_successful_time

    def __str__(self) -> str:
        got = "" if self.last_successful_time is None else \
            f", having got to t = {self.last_successful_time:.9g} s within its step"
        return (f"component {self.component!r} ended the run at t = {self.time:.9g} s "
                f"(fmi2Terminated{got})")

    def record(self) -> dict:
        """The sidecar's ``terminated_by``."""
        return {"component": self.component, "time": self.time,
                "last_successful_time": self.last_successful_time}


class NonFiniteOutput(SimulationError):
    """An output the master read is NaN or infinite: the run stops there (the samples
    made so far are kept), since a value that is no number handed on to other FMUs
    only turns up later as someone else's error, or as silently wrong results.
    ``allow_nonfinite=True`` (``--allow-nonfinite``) lets the run go on."""

    def __init__(self, component: str, variable: str, value: float, time: float):
        super().__init__(component, variable, value, time)  # pickles (worker processes)
        self.component, self.variable, self.value, self.time = component, variable, value, time

    def __str__(self) -> str:
        return (f"component {self.component!r}: output {self.variable} = {self.value!r} at "
                f"t = {self.time:.9g} s is not a finite number; the run stops there "
                "(--allow-nonfinite lets it go on)")


class OutputError(CosimError):
    """An output file or directory (``--out``, ``--plot``, ``out=``, ``save``) that
    cannot be written: ``cannot write PATH: REASON``, the path as the user gave it and
    the operating system's reason (after the part of the path it is about, if that is
    a parent directory: ``cannot write README.md/x.csv: README.md: Not a directory``).

    Raised by the writers themselves, which know which file they write; an OSError
    anywhere else is not the user's output path and keeps its traceback.
    """

    def __init__(self, path, reason: str):
        super().__init__(path, reason)  # both in args: the error pickles (worker processes)
        self.path, self.reason = path, reason

    def __str__(self) -> str:
        return f"cannot write {self.path}: {self.reason}"

    @classmethod
    def of(cls, path, exc: OSError) -> "OutputError":
        """The error for ``exc``, met while writing ``path``: its reason, after the
        file it names if that is a parent directory of ``path`` (a temporary file
        next to ``path`` is not named: the user never gave it)."""
        reason = exc.strerror or str(exc)
        name = exc.filename
        if name is not None and _is_parent(os.fsdecode(name), path):
            if isinstance(exc, FileExistsError):  # mkdir where a file is
                reason = os.strerror(errno.ENOTDIR)
            reason = f"{os.fsdecode(name)}: {reason}"
        return cls(path, reason)


class ResultError(CosimError):
    """A result file (a run's CSV or sidecar, a study's Parquet table, a report's
    figure manifest) that is missing or cannot be read as one."""


class StudyError(CosimError):
    """A study file (or study given in code) that cannot run, or a results table that
    belongs to another study; the message names the file and the key."""


class CosimWarning(UserWarning):
    """A questionable but runnable system (an unconnected input, a value an FMU did
    not take); the command line prints it as ``cosim: warning: ...``."""


class UsageError(CosimError, TypeError):
    """A Python API call with an argument of the wrong kind (also a TypeError)."""


# -- output paths -------------------------------------------------------------------

def _is_parent(name, path) -> bool:
    """Whether ``name`` is a directory above ``path`` (both as absolute paths)."""
    if not isinstance(name, (str, bytes, os.PathLike)):
        return False
    name = Path(os.path.abspath(os.fsdecode(name)))
    return name in Path(os.path.abspath(path)).parents


@contextmanager
def writing(path):
    """Write ``path`` in the block: an OSError there is :class:`OutputError` naming it.

    Wrap only the writes of ``path`` (mkdir, open, write, replace), not the reading of
    inputs, which would then be taken for the output."""
    try:
        yield
    except OSError as exc:
        raise OutputError.of(path, exc) from None


@contextmanager
def filling(directory):
    """For writers of an output ``directory`` that do not raise :class:`OutputError`
    themselves (the FMU build, the paper pipeline): an OSError about ``directory``, a
    parent of it or a file inside it becomes one, naming the file as under the
    directory given; any other OSError keeps its traceback."""
    try:
        yield
    except OSError as exc:
        top = Path(os.path.abspath(directory))
        for name in (exc.filename, exc.filename2):
            if not isinstance(name, (str, bytes, os.PathLike)):
                continue
            name = Path(os.path.abspath(os.fsdecode(name)))
            if name == top or name in top.parents:
                raise OutputError.of(directory, exc) from None
            if top in name.parents:
                inside = Path(directory) / name.relative_to(top)
                raise OutputError(directory, f"{inside}: {exc.strerror or exc}") from None
        raise


def check_writable(path, directory: bool = False) -> None:
    """Raise the :class:`OutputError` that writing ``path`` (a file, or a ``directory``
    to fill) is certain to meet, before any work is done: an existing parent that is
    not a directory, a file where the directory is to be, a directory where the file
    is to be, or a nearest existing directory that cannot be written. Creates nothing;
    the write itself may still fail (a read-only or virtual file system, a full disk),
    which the writer reports the same way (:func:`writing`)."""
    given, path = path, Path(path)
    if path.exists():
        if directory and not path.is_dir():
            raise OutputError(given, os.strerror(errno.ENOTDIR))
        if not directory and path.is_dir():
            raise OutputError(given, os.strerror(errno.EISDIR))
        target = path if directory else path.parent
    else:
        target = path.parent
        while not target.exists():
            target = target.parent
    where = "" if target == path else f"{target}: "
    if not target.is_dir():
        raise OutputError(given, where + os.strerror(errno.ENOTDIR))
    if not os.access(target, os.W_OK | os.X_OK):
        raise OutputError(given, where + os.strerror(_why_not_writable(target)))


def _why_not_writable(directory: Path) -> int:
    """EROFS for a directory on a read-only file system (``os.access`` says only that
    it cannot be written), else EACCES."""
    try:
        if os.statvfs(directory).f_flag & os.ST_RDONLY:
            return errno.EROFS
    except OSError:
        pass
    return errno.EACCES

"""User-facing errors. The command line prints their message on one line, exits 2."""
from __future__ import annotations

import errno
import os
from pathlib import Path


class CosimError(Exception):
    """Base of every error a user can cause; its message names the file, component or variable."""


class SystemDescriptionError(CosimError):
    """A malformed or inconsistent system description (SSD/SSP/SSV, or one built in code)."""


class FmuLoadError(CosimError):
    """An FMU that is missing, unreadable or not an FMI 2.0 co-simulation FMU."""


class IncompatibleConnectionError(CosimError):
    """A connection that cannot be made: output to output, type mismatch, incompatible units."""


class SimulationError(CosimError):
    """A failure during a run: an FMU returned error/discard, a loop did not converge."""


class OutputError(CosimError):
    """An output file or directory (``--out``, ``--plot``, ``out=``, ``save``) that
    cannot be written: the message names the path and the operating system's reason."""


class UsageError(CosimError, TypeError):
    """A Python API call with an argument of the wrong kind (also a TypeError)."""


# -- output paths -------------------------------------------------------------------

def _within(name, path: Path) -> bool:
    """Whether ``name`` (an OSError's filename) is ``path``, one of its parents or
    something inside it."""
    if name is None:
        return False
    try:
        name = Path(os.path.abspath(os.fsdecode(name)))
    except (TypeError, ValueError):
        return False
    return name == path or name in path.parents or path in name.parents


def output_error(exc: OSError, paths) -> OutputError | None:
    """The :class:`OutputError` for ``exc`` if it is about one of the output ``paths``
    (the path, a parent directory of it or a file inside it), else None: an OSError
    elsewhere is not the user's output path and must not be disguised as one.

    ``cannot write README.md/x.csv: README.md: Not a directory``
    """
    for given in paths:
        if given is None:
            continue
        path = Path(os.path.abspath(given))
        culprit = next((n for n in (exc.filename, exc.filename2) if _within(n, path)), None)
        if culprit is None:
            continue
        culprit = _as_given(os.fsdecode(culprit), given)
        reason = exc.strerror or str(exc)
        if isinstance(exc, FileExistsError) and not Path(culprit).is_dir():
            reason = os.strerror(errno.ENOTDIR)  # mkdir of a directory that is a file
        same = Path(os.path.abspath(culprit)) == path
        return OutputError(f"cannot write {given}: {reason}" if same else
                           f"cannot write {given}: {culprit}: {reason}")
    return None


def _as_given(name: str, given) -> str:
    """``name`` relative to the working directory when the user gave a relative path."""
    if Path(given).is_absolute():
        return name
    try:
        return str(Path(os.path.abspath(name)).relative_to(Path.cwd()))
    except ValueError:
        return name


def check_writable(path, directory: bool = False) -> None:
    """Raise the OSError that writing ``path`` (a file, or a ``directory`` to fill) is
    certain to meet, before any work is done: an existing parent that is not a
    directory, a file where the directory is to be, a directory where the file is to
    be, or a nearest existing directory that cannot be written. Creates nothing; the
    write itself may still fail (a read-only or virtual file system), which
    :func:`output_error` then words the same way."""
    path = Path(path)
    if path.exists():
        if directory and not path.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(path))
        if not directory and path.is_dir():
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        target = path if directory else path.parent
    else:
        target = path.parent
        while not target.exists():
            target = target.parent
    if not target.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(target))
    if not os.access(target, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(target))

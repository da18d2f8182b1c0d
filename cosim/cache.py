"""The master's caches, and the one rule for trusting them.

Two caches hold what gets loaded as code: the compiled C loop (:mod:`cosim.fastloop`)
and the extracted ``.ssp`` archives, whose FMUs' binaries a run loads
(:mod:`cosim.ssp`). Both live under one directory, :func:`root` (``$COSIM_CACHE``,
else ``<tmp>/cosim-<uid>``), and both are used only where the directory and what is
in it are this user's and writable by nobody else: at a predictable path in ``/tmp``
anything else is code anyone may have put there. Where that does not hold, the work is
done afresh in a new private temporary directory instead (:func:`temporary`), which
the caller removes once it is no longer needed or which goes at exit.

:func:`file` gives a cached file (made once by the caller's ``make``), :func:`directory`
a cached directory (filled once by the caller's ``fill``, moved into place whole, so
a concurrent process sees all of it or nothing).
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable


def root() -> Path:
    """The cache directory: ``$COSIM_CACHE``, else ``<tmp>/cosim-<uid>``."""
    return Path(os.environ.get("COSIM_CACHE",
                               Path(tempfile.gettempdir()) / f"cosim-{os.getuid()}"))


def owned_privately(path: Path) -> bool:
    """Owned by this user and writable by nobody else (raises OSError if absent)."""
    st = path.stat()
    return st.st_uid == os.getuid() and not st.st_mode & 0o022


def trusted(path: Path) -> bool:
    """``path`` exists and it and its directory are this user's alone. Inside a
    directory only its owner can write to, nobody else can have put anything either.
    A cache that cannot even be looked into (an unreadable ``$COSIM_CACHE``) is not
    trusted."""
    try:
        return owned_privately(path.parent) and owned_privately(path)
    except OSError:
        return False


def private_dir(*parts: str) -> Path | None:
    """``root()/parts...``, made (mode 0700) where missing, if it and every directory
    on the way from the root are this user's alone; else None."""
    dirs = [root()]
    for part in parts:
        dirs.append(dirs[-1] / part)
    try:
        for path in dirs:
            path.mkdir(mode=0o700, parents=True, exist_ok=True)
            if not owned_privately(path):
                return None
    except OSError:
        return None
    return dirs[-1]


def temporary(prefix: str, *, remove_at_exit: bool = False) -> Path:
    """A new directory of this process alone (``mkdtemp``: mode 0700)."""
    path = Path(tempfile.mkdtemp(prefix=prefix))
    if remove_at_exit:
        atexit.register(shutil.rmtree, path, True)
    return path


def file(name: str, make: Callable[[Path], bool]) -> tuple[Path, bool] | None:
    """The cached file ``name``: ``(path, private)``, or None if it cannot be made.

    A trusted ``root()/name`` is used as it is. Else ``make(tmp)`` writes it to a
    temporary name beside where it goes (returning False if it could not), it gets
    mode 0755 whatever the umask, and is moved into place atomically: into the cache
    if that is private, else into a new private temporary directory (``private``
    True: the caller removes that directory once it has loaded the file).
    """
    path = root() / name
    if path.is_file() and trusted(path):
        return path, False
    where = private_dir()
    private = where is None
    if private:
        where = temporary("cosim-")
    path = where / name
    tmp = path.with_name(f"{name}.{os.getpid()}.tmp")

    def discard():
        if private:
            shutil.rmtree(where, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
    try:
        made = make(tmp)
    except BaseException:  # a signal while making it: nothing of it stays
        discard()
        raise
    if not made:
        discard()
        return None
    os.chmod(tmp, 0o755)  # writable by this user only
    os.replace(tmp, path)
    return path, private


def directory(kind: str, name: str, fill: Callable[[Path], None],
              complete: Callable[[Path], bool]) -> Path:
    """The cached directory ``root()/kind/name``, filled once.

    A trusted one for which ``complete(path)`` holds is used as it is. Else
    ``fill(tmp)`` fills a new private directory beside it (an exception from ``fill``
    goes on, the directory removed), which is then renamed into place. Where the
    cache is not this user's alone, all of it happens in a new private temporary
    directory, removed at exit. If another process has put a complete copy in place
    meanwhile, that one is used; if that copy cannot be trusted, this one.
    """
    base = private_dir(kind)
    if base is None:
        base = temporary(f"cosim-{kind}-", remove_at_exit=True)
    elif complete(base / name) and trusted(base / name):
        return base / name
    target = base / name
    tmp = Path(tempfile.mkdtemp(prefix=".fill-", dir=base))
    try:
        fill(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        tmp.rename(target)
    except OSError:
        if not (complete(target) and trusted(target)):
            return tmp            # the copy in place cannot be trusted: use this one
        shutil.rmtree(tmp, ignore_errors=True)  # another process won the race: its copy
    return target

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
a concurrent process sees all of it or nothing). The cached directories of a kind are
kept within ``$COSIM_CACHE_MAX`` bytes (default 2 GiB): when a new one is added, the
least recently used go first (a use touches a directory's time).

:func:`extract` is the one way the master unpacks a zip archive (an ``.ssp``, an
FMU): an entry that is a symbolic link, an absolute path or one that climbs out of
the target is refused, and so is an archive whose declared or actual uncompressed size
is above ``$COSIM_MAX_EXTRACT`` bytes (default 1 GiB), each in one line naming the
archive; what a failed extraction wrote is removed by whoever made the target (the
cache's fill directory, a run's temporary one).
"""
from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile
import time
import zipfile
from pathlib import Path, PurePosixPath
from typing import Callable

from .errors import CosimError

GIB = 1 << 30
#: the uncompressed size an archive may have, bytes (``$COSIM_MAX_EXTRACT``)
MAX_EXTRACT = GIB
#: the size the cached directories of one kind may take, bytes (``$COSIM_CACHE_MAX``)
CACHE_MAX = 2 * GIB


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
        _touch(base / name)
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
    evict(base, keep=target)
    return target


# -- sizes: the limits, the eviction -------------------------------------------------

def limit(name: str, default: int) -> int:
    """The byte count of the environment variable ``name`` (``1073741824``, ``512M``,
    ``2G``; K, M, G, T are powers of 1024), else ``default``; a value that is none is
    refused in one line naming the variable."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    scale = 1
    if text[-1].upper() in "KMGT":
        scale = 1024 ** ("KMGT".index(text[-1].upper()) + 1)
        text = text[:-1]
    try:
        value = int(float(text) * scale)
    except ValueError:
        value = -1
    if value <= 0:
        raise CosimError(f"${name}={os.environ[name]!r}: expected a size in bytes "
                         "(e.g. 1073741824, 512M, 2G)")
    return value


def size(nbytes: int) -> str:
    """``2.0 GiB``, ``512 MiB``, ``700 bytes``: a size for a message."""
    for unit, scale in (("GiB", GIB), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes} bytes"


def _touch(path: Path) -> None:
    """Note a use of a cached directory (its time is what eviction orders by)."""
    try:
        os.utime(path)
    except OSError:
        pass


def _bytes_in(path: Path) -> int:
    total = 0
    for where, _dirs, files in os.walk(path):
        for f in files:
            try:
                total += os.lstat(os.path.join(where, f)).st_size
            except OSError:
                pass
    return total


def evict(base: Path, keep: Path | None = None, most: int | None = None) -> list[Path]:
    """Remove the least recently used directories in ``base`` until the rest take at
    most ``most`` bytes (default ``$COSIM_CACHE_MAX``); ``keep`` (the one just added)
    stays. Returns what was removed. Directories being filled (``.fill-*``) are left."""
    most = limit("COSIM_CACHE_MAX", CACHE_MAX) if most is None else most
    try:
        entries = [p for p in base.iterdir() if p.is_dir() and not p.name.startswith(".")]
    except OSError:
        return []
    sizes = {p: _bytes_in(p) for p in entries}
    total = sum(sizes.values())
    removed = []
    for p in sorted(entries, key=lambda p: _used(p)):
        if total <= most:
            break
        if keep is not None and p == keep:
            continue
        shutil.rmtree(p, ignore_errors=True)
        total -= sizes[p]
        removed.append(p)
    return removed


def _used(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return time.time()


# -- extraction -----------------------------------------------------------------------

def extract(archive: Path, target: Path, *, include: Callable[[str], bool] | None = None,
            error=CosimError, most: int | None = None) -> None:
    """Unpack the zip ``archive`` into the directory ``target`` (``include(name)``:
    the entries to unpack, default all), refusing in one line (an ``error``, naming the
    archive) an entry that is a symbolic link, an absolute path or climbs out of
    ``target``, an archive whose entries declare more than ``most`` bytes (default
    ``$COSIM_MAX_EXTRACT``) or that turns out to hold more, and one the disk cannot
    take. What was written stays for the caller to remove with ``target``."""
    most = limit("COSIM_MAX_EXTRACT", MAX_EXTRACT) if most is None else most
    try:
        with zipfile.ZipFile(archive) as zf:
            entries = [i for i in zf.infolist() if include is None or include(i.filename)]
            for info in entries:
                _check_entry(archive, info, error)
            declared = sum(i.file_size for i in entries)
            if declared > most:
                raise error(f"{archive}: expands to {size(declared)}, more than the limit of "
                            f"{size(most)} ($COSIM_MAX_EXTRACT): refused")
            written = 0
            for info in entries:
                written = _write_entry(zf, info, target, archive, written, most, error)
    except zipfile.BadZipFile as exc:
        raise error(f"{archive}: not a zip archive ({exc})") from None
    except OSError as exc:
        if isinstance(exc, FileNotFoundError) and exc.filename == str(archive):
            raise error(f"{archive}: not found") from None
        raise error(f"{archive}: cannot extract into {target}: "
                    f"{exc.strerror or exc}") from None


def _check_entry(archive, info: zipfile.ZipInfo, error) -> None:
    name = info.filename
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise error(f"{archive}: entry {name!r} is a symbolic link: refused")
    if stat.S_IFMT(mode) and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise error(f"{archive}: entry {name!r} is not a file or a directory: refused")
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or (path.parts and ":" in path.parts[0]):
        raise error(f"{archive}: entry {name!r} is an absolute path: refused")
    if ".." in path.parts:
        raise error(f"{archive}: entry {name!r} climbs out of the archive: refused")


def _write_entry(zf, info, target: Path, archive, written: int, most: int, error) -> int:
    """Write one entry (checked) under ``target``, counting the bytes against ``most``."""
    dest = target.joinpath(*PurePosixPath(info.filename.replace("\\", "/")).parts)
    if info.is_dir():
        dest.mkdir(parents=True, exist_ok=True)
        return written
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zf.open(info) as src, open(dest, "wb") as out:
        while True:
            chunk = src.read(1 << 20)
            if not chunk:
                break
            written += len(chunk)
            if written > most:
                raise error(f"{archive}: expands to more than {size(most)} "
                            f"($COSIM_MAX_EXTRACT), though its entries declare less: refused")
            out.write(chunk)
    return written

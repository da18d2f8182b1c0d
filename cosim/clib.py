"""The master's own C libraries (the C loop, ``fastloop.c``; the FMUs' logger and crash
note, ``native.c``): compiled on first use, kept in the cache, loaded with ctypes.

A library is built with the system's C compiler (``$CC`` or gcc) into the cache
(:func:`cosim.cache.file`), named by the hash of its source, the flags and this
interpreter's ABI, so it is built once per machine, and loaded from there only where
the cache is this user's alone (else built into a private temporary directory, removed
once the library is mapped). Without a compiler, or on a system other than Linux,
there is none: the callers then do without (the Python executor, fmpy's logger).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from . import cache

#: No contraction of a*b + c into one fused multiply-add (gcc's default where the CPU
#: has one, e.g. aarch64): the C loop's times t0 + (m + 1 - p)·delta must round as
#: Python's do.
CFLAGS = ("-shared", "-fPIC", "-O2", "-ffp-contract=off")


def compiled(source: Path, dll=ctypes.CDLL):
    """``source`` compiled and loaded (``dll``: ctypes.CDLL, or PyDLL to keep the GIL
    in its calls); None where it cannot be had."""
    if not sys.platform.startswith("linux"):
        return None
    key = hashlib.sha256(source.read_bytes() + " ".join(CFLAGS).encode()
                         + sys.implementation.cache_tag.encode()
                         + os.uname().machine.encode()).hexdigest()[:16]
    made = cache.file(f"{source.stem}-{key}.so", lambda so: _compile(so, source))
    if made is None:
        return None
    so, private = made
    try:
        return dll(str(so))
    except OSError:
        return None
    finally:
        if private:  # a directory of this process alone: the library is mapped, not needed
            shutil.rmtree(so.parent, ignore_errors=True)


def _compile(so: Path, source: Path) -> bool:
    """Compile ``source`` into ``so``; False if it cannot be compiled.

    The compiler runs in a process group of its own with a temporary directory of its
    own (``TMPDIR``), removed afterwards: interrupted (a signal), the whole group is
    terminated (the driver and its cc1, as, collect2), and what any of them left in
    that directory goes with it (a terminated driver alone left collect2's
    ``*.cdtor.c`` files in the user's ``TMPDIR``)."""
    import signal
    import tempfile

    cc = shutil.which(os.environ.get("CC", "gcc"))
    if cc is None:
        return False
    scratch = tempfile.mkdtemp(prefix="cosim-cc-")
    try:
        proc = subprocess.Popen([cc, *CFLAGS, "-o", str(so), str(source)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env={**os.environ, "TMPDIR": scratch},
                                start_new_session=True)
        try:
            proc.wait()
        except BaseException:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            proc.wait()
            raise
        return proc.returncode == 0
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

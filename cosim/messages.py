"""What the FMUs of a run logged, as they meant it: formatted, bounded, repeats counted.

An FMU logs through the host's ``fmi2CallbackLogger``, a printf-style function: the
message is a format and its arguments. :mod:`cosim.native` formats them in C (a ctypes
callback cannot take variadic arguments); a message comes here with its full length,
cut at :data:`MESSAGE_MAX` bytes (``… [cut: 16777229 bytes]``), so that neither a
flooding FMU nor one message of megabytes fills the memory, the terminal or the
sidecar. Each component keeps its last :data:`KEEP` messages; a message the same as the
one before it (status, category, text) is counted, not kept twice. The sidecar of a
run (:class:`cosim.observers.CsvRecorder`) writes :meth:`MessageLog.summary`.
"""
from __future__ import annotations

import threading
from collections import deque

#: the longest message kept, bytes (the C logger's buffer, less its final NUL)
MESSAGE_MAX = 4096
#: messages kept per component
KEEP = 20
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


def cut(text: str, length: int | None = None) -> str:
    """``text`` (``length`` bytes in full, if it was cut before) within
    :data:`MESSAGE_MAX` bytes, with a note of the full length where it was cut."""
    data = text.encode("utf-8", "replace")
    length = len(data) if length is None else max(length, len(data))
    if length < MESSAGE_MAX and len(data) < MESSAGE_MAX:
        return text
    note = f" … [cut: {length} bytes]"
    keep = MESSAGE_MAX - 1 - len(note.encode())
    return data[:keep].decode("utf-8", "ignore") + note


class MessageLog:
    """The messages of a run's components (thread-safe: an FMU may log from any thread).

    ``add(component, status, category, text, length)`` from the logger;
    :meth:`last` the component's newest message of at least ``status``;
    :meth:`summary` all of them for the sidecar.
    """

    def __init__(self, keep: int = KEEP):
        self.keep = keep
        self._by = {}
        self._lock = threading.Lock()

    def add(self, component: str, status: int, category: str, text: str,
            length: int | None = None) -> None:
        text = cut(text, length)
        with self._lock:
            kept = self._by.setdefault(component, deque(maxlen=self.keep))
            if kept and kept[-1][:3] == (status, category, text):
                s, c, t, n = kept[-1]
                kept[-1] = (s, c, t, n + 1)
            else:
                kept.append((status, category, text, 1))

    def last(self, component: str, status: int = 1) -> str | None:
        """The text of ``component``'s newest message of ``status`` (fmi2Warning) or
        worse; None if there is none."""
        with self._lock:
            for s, _, text, _ in reversed(self._by.get(component, ())):
                if s >= status:
                    return text
        return None

    def clear(self, component: str) -> None:
        with self._lock:
            self._by.pop(component, None)

    def records(self, component: str) -> list[tuple]:
        """``(status, category, text, count)`` of ``component``, oldest first."""
        with self._lock:
            return list(self._by.get(component, ()))

    def summary(self) -> dict:
        """``{component: [{"status", "category", "text", "count"}, ...]}``, oldest
        first, the status as FMI names it (``"warning"``)."""
        with self._lock:
            return {c: [{"status": _STATUS[s] if 0 <= s < len(_STATUS) else str(s),
                         "category": cat, "text": text, "count": n}
                        for s, cat, text, n in kept]
                    for c, kept in self._by.items() if kept}

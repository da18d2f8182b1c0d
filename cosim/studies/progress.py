"""The study's progress bar: cases finished of all, done / failed / running, time left.

A tqdm bar on stderr when it is a terminal; elsewhere (a log file, CI) one line every
10 % of the cases, so a long study's log shows it is alive without a line per case.
"""
from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, already: int, enabled: bool = True, stream=None):
        self.total, self.already = total, already
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self.running = 0
        self.enabled = enabled
        self._t0 = time.monotonic()
        self._bar = None
        self._next_line = 0.1
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=already, unit="case", file=self.stream,
                             dynamic_ncols=True, smoothing=0.1)
            self._postfix()

    def _postfix(self):
        self._bar.set_postfix_str(f"done {self.done}, failed {self.failed}, "
                                  f"running {self.running}", refresh=False)

    def update(self, status: str | None, running: int) -> None:
        """A case finished with ``status`` (None: only the running count changed)."""
        if status == "done":
            self.done += 1
        elif status == "failed":
            self.failed += 1
        changed = status is not None or running != self.running
        self.running = running
        if not self.enabled or not changed:
            return
        if self._bar is not None:
            self._postfix()
            self._bar.update(1 if status is not None else 0)
            self._bar.refresh()
            return
        n = self.already + self.done + self.failed
        if status is not None and self.total and n / self.total >= self._next_line:
            self._next_line = n / self.total + 0.1
            print(self.line(), file=self.stream, flush=True)

    def eta(self) -> float | None:
        """Seconds left at this run's rate so far (None before its first case)."""
        n = self.done + self.failed
        left = self.total - self.already - n
        if n == 0:
            return None
        return left * (time.monotonic() - self._t0) / n

    def line(self) -> str:
        n = self.already + self.done + self.failed
        eta = self.eta()
        return (f"{n}/{self.total} cases: done {self.done}, failed {self.failed}, running "
                f"{self.running}" + ("" if eta is None else f", about {eta:.0f} s left"))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

"""Progress of long jobs: a bar on a terminal, plain lines at a bounded rate in a log."""

from __future__ import annotations

import sys
import time


class Progress:
    """``update(text)`` once per unit of work (a step, a specimen). On a terminal a tqdm bar
    with ``text`` after it; elsewhere (a log, a pipe) one plain line at most every
    ``interval`` seconds, so a log stays readable however short the steps are. Quiet when
    ``enabled`` is False. ``line(text)`` prints a line that stays (a finished specimen)."""

    def __init__(self, desc: str, total: int | None = None, unit: str = "step",
                 enabled: bool = True, interval: float = 10.0, stream=None):
        self.desc, self.total, self.unit = desc, total, unit
        self.enabled, self.interval = enabled, interval
        self.stream = stream or sys.stderr
        self.n = 0
        self._bar = None
        self._last = -float("inf")
        self._t0 = time.perf_counter()
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(desc=desc, total=total, unit=unit, file=self.stream)

    def update(self, text: str = "", n: int = 1) -> None:
        self.n += n
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
            if text:
                self._bar.set_postfix_str(text, refresh=False)
            return
        now = time.perf_counter()
        if now - self._last >= self.interval or (self.total and self.n >= self.total):
            self._last = now
            done = f"{self.n}/{self.total}" if self.total else f"{self.n}"
            eta = ""
            if self.total and 0 < self.n < self.total:
                eta = f", ETA {(now - self._t0) / self.n * (self.total - self.n):.0f} s"
            print(f"{self.desc}: {done} {self.unit}s{eta}{'; ' + text if text else ''}",
                  file=self.stream, flush=True)

    def line(self, text: str) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(text, file=sys.stdout)
        else:
            print(text, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

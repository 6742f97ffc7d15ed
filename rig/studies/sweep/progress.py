"""A sweep's progress bar with an ETA on stderr."""

from __future__ import annotations

import math
import sys
import time

from rig.studies.sweep.run import STATUSES


class Progress:
    """A progress bar with an ETA on stderr (redrawn in place on a terminal, a line every 10 % else)."""

    def __init__(self, total: int, enabled=True, stream=None):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0
        self.tty = self.enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = self.last = time.monotonic()
        self.counts = {s: 0 for s in STATUSES}
        self.next_line = 0.1

    def add(self, rows) -> None:
        self.done += len(rows)
        for r in rows:
            self.counts[r["status"]] = self.counts.get(r["status"], 0) + 1
        self.draw()

    def text(self) -> str:
        """``[####....] done/total runs, elapsed s, runs/s, ETA`` (and how many are not ok)."""
        el = time.monotonic() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        width = 30
        filled = int(width * self.done / max(1, self.total))
        bad = sum(v for k, v in self.counts.items() if k != "ok")
        return (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, {el:.0f} s, "
            f"{rate:.2f} runs/s, ETA {_duration(eta)}" + (f", {bad} not ok" if bad else "")
        )

    def draw(self, force=False) -> None:
        if not self.enabled:
            return
        if self.tty:
            now = time.monotonic()
            if force or now - self.last > 0.2 or self.done == self.total:
                self.last = now
                print("\r" + self.text() + "   ", end="", file=self.stream, flush=True)
        elif self.done / self.total >= self.next_line or self.done == self.total:
            self.next_line = (int(10 * self.done / self.total) + 1) / 10
            print("sweep: " + self.text(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)
            self.tty = self.enabled = False


def _duration(s) -> str:
    """``s`` seconds as ``1h02m`` or ``3m07s`` (``?`` when not finite)."""
    if not math.isfinite(s):
        return "?"
    s = round(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"

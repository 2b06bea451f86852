"""Batch progress on stderr: a bar on a terminal, one summary line at the end in any case."""

from __future__ import annotations

import sys
import time

_WIDTH = 24


class Progress:
    """Counts of finished jobs; redraws a bar (at most 10 times a second) when `live`."""

    def __init__(self, total: int, skipped: int, live: bool, stream=None):
        self.total, self.skipped, self.live = total, skipped, live
        self.stream = stream or sys.stderr
        self.counts = {"ok": 0, "bad-input": 0, "failed": 0, "timeout": 0}
        self.start = time.monotonic()
        self._drawn = 0.0

    @property
    def done(self) -> int:
        return sum(self.counts.values())

    def add(self, status: str) -> None:
        self.counts[status] += 1
        now = time.monotonic()
        if self.live and (now - self._drawn > 0.1 or self.done == self.total):
            self._drawn = now
            self.stream.write("\r" + self._bar(now) + "\x1b[K")
            self.stream.flush()

    def _bar(self, now: float) -> str:
        elapsed = max(now - self.start, 1e-9)
        rate = self.done / elapsed
        left = self.total - self.done
        eta = f"{left / rate:.0f}s" if rate > 0 else "?"
        filled = int(_WIDTH * self.done / max(self.total, 1))
        bad = self.done - self.counts["ok"]
        return (
            f"[{'#' * filled}{'.' * (_WIDTH - filled)}] {self.done}/{self.total} jobs, {bad} not ok, "
            f"{rate:.2f} jobs/s, ETA {eta}"
        )

    def summary(self, out_dir, interrupted: bool = False) -> str:
        elapsed = time.monotonic() - self.start
        counts = ", ".join(f"{n} {status}" for status, n in self.counts.items() if n or status == "ok")
        skipped = f", {self.skipped} already done" if self.skipped else ""
        head = "batch interrupted" if interrupted else "batch"
        tail = "; run again with --resume to finish" if interrupted else ""
        rate = self.done / elapsed if elapsed > 0 else 0.0
        return (
            f"{head}: {self.done}/{self.total} jobs: {counts}{skipped} in {elapsed:.1f} s ({rate:.2f} jobs/s); "
            f"manifest: {out_dir}/manifest.jsonl{tail}"
        )

    def finish(self, out_dir, interrupted: bool = False) -> None:
        if self.live and self.done:
            self.stream.write("\n")
        self.stream.write(self.summary(out_dir, interrupted) + "\n")
        self.stream.flush()

"""Per-stage wall-clock accounting for the render loop (cheap enough to leave on)."""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager


class StageTimer:
    """Accumulates seconds per named stage: `with timer("gl_draw"): ...`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.counts: dict[str, int] = defaultdict(int)

    @contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - start
            self.counts[stage] += 1

    def add(self, stage: str, seconds: float) -> None:
        self.seconds[stage] += seconds
        self.counts[stage] += 1

    def merge(self, other: StageTimer) -> None:
        for k, v in other.seconds.items():
            self.seconds[k] += v
            self.counts[k] += other.counts[k]

    def milliseconds_per(self, n: int) -> dict[str, float]:
        """Milliseconds per unit (e.g. per frame) for each stage."""
        return {k: 1e3 * v / max(n, 1) for k, v in self.seconds.items()}

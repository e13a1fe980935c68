"""A progress bar for long work that reports (done, total) as it goes (dataset builds)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

__all__ = ["progress_bar"]


@contextlib.contextmanager
def progress_bar(desc: str, unit: str = "sample") -> Iterator[Callable[[int, int], None]]:
    """A callback ``(done, total)`` that drives a tqdm bar, opened on its first call (a resumed build starts
    part-way) and closed when the block ends."""
    from tqdm import tqdm  # here: ``import gear_env`` stays light

    bars = []

    def update(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, initial=done, unit=unit, dynamic_ncols=True, desc=desc))
        bars[0].update(done - bars[0].n)

    try:
        yield update
    finally:
        for bar in bars:
            bar.close()

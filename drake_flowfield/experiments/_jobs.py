"""What the commands share: a pool of worker processes and a progress display."""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

__all__ = ["Progress", "process_pool", "progress_bar"]


class Progress:
    """A one-line-per-stage progress display with elapsed wall time."""

    def __init__(self, stream=None):
        self.t0 = time.perf_counter()
        self.stream = stream or sys.stdout

    def __call__(self, message: str):
        from tqdm import tqdm

        # Through tqdm, so that a progress bar on the terminal is redrawn below the line.
        tqdm.write(f"[{time.perf_counter() - self.t0:6.1f} s] {message}", file=self.stream)
        self.stream.flush()


def process_pool(jobs: int) -> ProcessPoolExecutor:
    """A pool of ``jobs`` worker processes, each a fresh interpreter (spawned, not forked)."""
    return ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"))


def progress_bar(total: int, desc: str, unit: str = "it"):
    """A tqdm bar of ``total`` steps on a terminal (stderr); disabled, and silent, when
    stderr is not a terminal (a pipe, a file, a test)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=None, leave=False)

"""Summaries of timing samples, shared by the performance benchmarks (numpy only)."""

from __future__ import annotations

import numpy as np

__all__ = ["stats", "summary"]


def stats(samples) -> dict:
    """Median, p99, min, max, mean and size of a sample."""
    a = np.asarray(samples, dtype=float)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "min": float(a.min()), "max": float(a.max()), "mean": float(a.mean()), "n": int(a.size)}


def summary(samples) -> dict:
    """Median, min, max and size of a sample."""
    s = stats(samples)
    return {k: s[k] for k in ("median", "min", "max", "n")}

"""Cheap checks run at every control step."""

from __future__ import annotations

import numpy as np


def all_finite(x: np.ndarray) -> bool:
    """True if every entry of the float array ``x`` is finite (no warning, any size)."""
    return bool(np.isfinite(x).all())

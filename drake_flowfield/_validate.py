"""Argument checks shared by the core modules (numpy only)."""

from __future__ import annotations

import math

import numpy as np


def positive_finite(value, name: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite number > 0."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}")
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}") from None
    if not (math.isfinite(val) and val > 0.0):
        raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
    return val

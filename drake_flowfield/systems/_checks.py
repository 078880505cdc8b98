"""Cheap checks run at every control step."""

from __future__ import annotations

import math

import numpy as np


def all_finite(x: np.ndarray) -> bool:
    """True if every entry of the float vector ``x`` is finite, in one C call.

    ``x @ x`` is finite exactly when every entry is, except that it overflows
    for entries beyond about 1e154 in magnitude: such a vector also counts as
    not finite, which sends the caller down its fail-safe path.
    """
    return math.isfinite(x @ x)

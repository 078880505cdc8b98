"""Cheap checks run at every control step."""

from __future__ import annotations

import math

import numpy as np


def all_finite(*arrays: np.ndarray) -> bool:
    """True if every entry of every array of numbers is finite (no warning, any shape).

    One pass in Python floats over the entries: a NaN or an infinity makes the
    sum non-finite. So does a sum that overflows (entries near 1e308), which
    no physical signal reaches; a controller treats it as a fault, the safe
    side.
    """
    total = 0.0
    for a in arrays:
        flat = a.ravel() if type(a) is np.ndarray else np.ravel(a)
        total += sum(flat.tolist())
    return math.isfinite(total)

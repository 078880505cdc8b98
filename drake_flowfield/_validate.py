"""Argument checks shared by every layer (numpy only), and the error they raise.

:class:`InputError` is what a caller's bad input raises anywhere in the
package (a ValueError, so ``except ValueError`` still catches it); the
command line prints it as one line and exits with 2. Any other exception is a
bug and shows its traceback.
"""

from __future__ import annotations

import math

import numpy as np


class InputError(ValueError):
    """Bad input from the caller: a wrong argument, file, shape or value, named in the message."""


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

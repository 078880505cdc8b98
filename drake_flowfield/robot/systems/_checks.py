"""Checks of the robot layer: the cheap one run at every control step, and frame look-ups.

The argument checks that need no Drake object live in :mod:`drake_flowfield._validate`.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.tree import Frame

from drake_flowfield._validate import InputError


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


def resolve_frame(plant, frame, name: str = "frame", instance=None):
    """The Frame ``frame`` of ``plant`` (a Frame, or a frame name, of ``instance`` if given).

    Raises
    ------
    InputError
        Naming ``name``: no frame of that name, or neither a Frame nor a string.
    """
    if isinstance(frame, str):
        where = (frame,) if instance is None else (frame, instance)
        if not plant.HasFrameNamed(*where):
            owner = "the plant" if instance is None else "the arm"
            raise InputError(f"{name}: {owner} has no frame named {frame!r}")
        frame = plant.GetFrameByName(*where)
    if not isinstance(frame, Frame):
        raise InputError(f"{name}: expected a Frame or a frame name, got {frame!r}")
    return frame

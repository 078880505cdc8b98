"""Hand paths that correct a skill: a stretch of its own path pushed outward (tests, examples)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_flowfield import FlowField
from drake_flowfield.learning.refine import own_path

GOLDEN = Path(__file__).parent / "golden"


def smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def bulge(field, arc=(0.62, 0.88), height=0.02, centre=None, ramp=0.4, skill=0, period=0.01,
          direction=None):
    """The skill's own path over the arc fractions ``arc``, pushed ``height`` [m] outward
    from ``centre`` in the board plane (y, z of W; away from the stretch's mean by default),
    or along ``direction`` (3,), rising and falling over ``ramp`` of the stretch each side.
    Returns (X (N, 3), t (N,))."""
    P, s = own_path(field, skill)
    S = s[-1]
    sel = (s >= arc[0] * S) & (s <= arc[1] * S)
    X = P[sel].copy()
    u = (s[sel] - arc[0] * S) / ((arc[1] - arc[0]) * S)
    c = X.mean(axis=0) if centre is None else np.asarray(centre, dtype=float)
    out = X[:, 1:] - c[1:]
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    if direction is not None:
        out[:] = np.asarray(direction, dtype=float)[1:] / np.linalg.norm(direction)
    X[:, 1:] += (height * smoothstep(u / ramp) * smoothstep((1.0 - u) / ramp))[:, None] * out
    return X, np.arange(len(X)) * period


def distances(A, B):
    """For each point of A (N, d), the distance [m] to the polyline's nearest vertex in B."""
    return np.array([np.min(np.linalg.norm(B - a, axis=1)) for a in A])


def skill(name):
    return FlowField.load(GOLDEN / f"skill_{name}_gated.json")

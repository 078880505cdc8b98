"""Letters on a vertical board: 2-D handwriting mapped to 3-D pen paths.

A first-order field gives one velocity per position, so a path that meets
itself (the crossbar of an A, the end of a B at its start) cannot be learned as
drawn (docs/method.md, section 8). :func:`letter_to_board` therefore lifts
the pen off the board, towards the writer, wherever a later part of the path
comes within ``clearance`` of an earlier part, so that no two parts of the 3-D
path meet. The lift is a smooth bump (a Gaussian-smoothed indicator), as a
person lifts a pen between strokes.

Frames: the board plane is spanned by the unit vectors ``u_W`` (the letter's
right) and ``v_W`` (its up), through ``origin_W`` (where the letter's centre
goes); ``n_W`` points off the board towards the writer. Positions in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from drake_flowfield._validate import InputError

__all__ = ["BoardFrame", "letter_to_board", "pen_lift_profile"]

#: Largest speed of the pen off or onto the board [m/s] in the handwriting's own time
#: (:func:`letter_to_board` with ``dt``).
MAX_LIFT_SPEED = 0.6
#: Width of the Gaussian that rounds a speed-limited lift [samples].
LIFT_SMOOTHING = 2.0


@dataclass(frozen=True)
class BoardFrame:
    """Where letters go on a board.

    Attributes
    ----------
    origin_W : ndarray, shape (3,)
        World position of the letter's centre on the drawing plane [m].
    u_W, v_W : ndarray, shape (3,)
        Unit vectors of the letter's right and up, in the world frame.
    n_W : ndarray, shape (3,)
        Unit normal of the board pointing towards the writer (pen lifts go
        this way).
    """

    origin_W: np.ndarray
    u_W: np.ndarray = field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    v_W: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    n_W: np.ndarray = field(default_factory=lambda: np.array([-1.0, 0.0, 0.0]))

    def to_world(self, uv: np.ndarray, lift: np.ndarray | None = None) -> np.ndarray:
        """Map board coordinates (N, 2) [m] and lifts (N,) [m] to world points (N, 3)."""
        uv = np.asarray(uv, dtype=float)
        p = self.origin_W + uv[:, :1] * self.u_W + uv[:, 1:2] * self.v_W
        if lift is not None:
            p = p + np.asarray(lift, dtype=float)[:, None] * self.n_W
        return p


def pen_lift_profile(path_uv: np.ndarray, *, clearance: float, height: float,
                     min_separation: float, smoothing: float = 4.0,
                     layered: bool = True) -> np.ndarray:
    """Lift (T,) [m] that keeps a planar path from meeting itself.

    Each sample gets a level. Where the path comes within ``clearance`` of
    earlier samples whose arc length along the path is more than
    ``min_separation`` before its own, its level is one more than the highest
    (widened) level among those samples; elsewhere it is 0, on the board. A
    stroke that crosses a lifted part therefore passes a layer above it, and
    the pen comes back down where the path is clear of the earlier parts.
    Levels are widened by a running maximum over twice the smoothing width
    (so the lift is complete where paths meet) and smoothed with a Gaussian of
    ``smoothing`` samples; the lift is ``height`` per level. With
    ``layered=False`` there is one level only, and a crossing of two lifted
    parts is not separated.

    Parameters
    ----------
    path_uv : array, shape (T, 2)
        Planar path [m].
    clearance, height, min_separation : float
        [m].
    smoothing : float
        Gaussian width [samples].
    """
    p = np.asarray(path_uv, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    near = (d < clearance) & ((s[:, None] - s[None, :]) > min_separation)
    w = int(np.ceil(2 * smoothing))
    if not layered:
        close = near.any(axis=1).astype(float)
        if not close.any():
            return np.zeros(len(p))
        wide = np.convolve(close, np.ones(2 * w + 1), mode="same") > 0
        lift = gaussian_filter1d(wide.astype(float), smoothing, mode="nearest")
        return height * np.clip(lift / max(lift.max(), 1e-12), 0.0, 1.0)
    level = np.zeros(len(p))
    for i in range(1, len(p)):
        earlier = np.flatnonzero(near[i, :i])
        if earlier.size:
            # The widened level of each earlier sample met (its neighbours
            # within w samples are all earlier than i: w is below the
            # min_separation in samples for the paths this is used on).
            lo = np.maximum(earlier - w, 0)
            wide_j = max(level[a_:j + w + 1].max() for a_, j in zip(lo, earlier))
            level[i] = 1.0 + wide_j
    if not level.any():
        return np.zeros(len(p))
    padded = np.pad(level, w, mode="edge")
    wide = np.array([padded[i:i + 2 * w + 1].max() for i in range(len(p))])
    return height * gaussian_filter1d(wide, smoothing, mode="nearest")


def _bridge_short_touch_downs(lift, max_phase, height):
    """The lift profile (P,) with every dip narrower than ``max_phase`` filled to its plateau.

    The profile's levels are its values rounded to multiples of ``height``; a
    run of lower level shorter than ``max_phase`` (a fraction of the path)
    between two runs of higher level is raised to the lower of those levels,
    from where the profile leaves that plateau to where it returns, so the
    profile stays continuous.
    """
    lift = lift.copy()
    n = len(lift)
    while True:
        level = np.round(lift / height)
        edges = np.flatnonzero(np.diff(level) != 0) + 1
        starts = np.concatenate([[0], edges])
        stops = np.concatenate([edges, [n]])
        for i in range(1, len(starts) - 1):
            a, b = starts[i], stops[i]
            plateau = min(level[a - 1], level[b]) * height
            if level[a] * height < plateau and (b - a) / (n - 1) < max_phase:
                lo, hi = a, b        # out to where the neighbouring runs reach the plateau
                while lo > starts[i - 1] and lift[lo - 1] < plateau * (1 - 1e-3):
                    lo -= 1
                while hi < stops[i + 1] and lift[hi] < plateau * (1 - 1e-3):
                    hi += 1
                lift[lo:hi] = np.maximum(lift[lo:hi], plateau)
                break
        else:
            return lift


def letter_to_board(demos, board: BoardFrame, *, height: float = 0.19,
                    clearance: float = 0.02, lift_height: float = 0.03,
                    min_separation: float = 0.035, layered: bool = True, reference=None,
                    min_down: float = 0.04, dt: float | None = None,
                    max_lift_speed: float = MAX_LIFT_SPEED):
    """Map 2-D letter demonstrations onto the board as 3-D pen paths.

    All demonstrations share one scale and one centre (those of ``reference``,
    default all of them together), so the human variation between them is
    kept. The pen lifts are taken at the same phase (fraction of the
    demonstration's arc length on the board) in every demonstration: the lift
    profile is the largest of the demonstrations' own profiles at that phase,
    so that every demonstration lifts the pen for the same strokes and at the
    same places, whatever the writer's speed along the way. (A fraction of the
    samples instead would put a slow writer's lift elsewhere on the letter.)

    Where a writer stops (A's apex), a lift placed by arc length would be
    near-instant in time; with ``dt`` given, each demonstration's lift is
    raised to the smallest profile above it whose speed is at most
    ``max_lift_speed`` (the pen starts up earlier and comes down later), then
    smoothed over ``LIFT_SMOOTHING`` samples, which rounds the corners where
    a lift reaches its plateau (the lift is a little lower there than without
    the limit).

    Parameters
    ----------
    demos : sequence of arrays, each shape (T_i, 2)
        Handwriting in any unit.
    board : BoardFrame
    height : float
        Height of the letter on the board [m] (the demonstrations' overall
        vertical extent).
    clearance, lift_height, min_separation : float
        Pen-lift parameters of :func:`pen_lift_profile` [m].
    layered : bool
        See :func:`pen_lift_profile`.
    min_down : float
        The pen stays up across a touch-down shorter than this [m] of arc
        between two lifts (0: never bridged).
    dt : float, optional
        Sample period of the demonstrations [s]; without it the lifts' speed
        is not limited.
    max_lift_speed : float
        Largest speed of the pen off or onto the board [m/s], in the
        demonstrations' own time (``dt``).

    Returns
    -------
    list of ndarray, each shape (T_i, 3)
        Pen paths in the world frame [m].
    """
    demos = [np.asarray(d, dtype=float) for d in demos]
    ref = np.vstack(demos if reference is None else reference)
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    if not hi[1] > lo[1]:
        raise InputError("demos: the letter has no vertical extent")
    scale = height / (hi[1] - lo[1])
    center = 0.5 * (lo + hi)
    uvs = [(demo - center) * scale for demo in demos]
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt: the sample period must be a positive number of seconds, got {dt!r}")
    if not (np.isfinite(max_lift_speed) and max_lift_speed > 0):
        raise InputError(f"max_lift_speed: must be a positive speed [m/s], got {max_lift_speed!r}")
    fractions = [_arc_fraction(uv) for uv in uvs]
    phase = np.linspace(0.0, 1.0, 501)
    common = np.zeros_like(phase)
    for uv, frac in zip(uvs, fractions):
        lift = pen_lift_profile(uv, clearance=clearance, height=lift_height,
                                min_separation=min_separation, layered=layered)
        common = np.maximum(common, _interp_max(phase, frac, lift))
    if min_down > 0 and lift_height > 0:
        arc = np.mean([np.sum(np.linalg.norm(np.diff(uv, axis=0), axis=1)) for uv in uvs])
        common = _bridge_short_touch_downs(common, min_down / max(arc, 1e-12), lift_height)
    paths = []
    for uv, frac in zip(uvs, fractions):
        lift = np.interp(frac, phase, common)
        if dt is not None:
            lift = _speed_limited(lift, max_lift_speed * dt)
        paths.append(board.to_world(uv, lift))
    return paths


def _arc_fraction(uv):
    """Fraction (T,) of the planar path's arc length up to each sample (0 to 1)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(uv, axis=0), axis=1))])
    if not s[-1] > 0:
        raise InputError("demos: a demonstration does not move on the board")
    return s / s[-1]


def _interp_max(phase, frac, lift):
    """The lift (P,) at each of ``phase``, the largest where the path pauses (equal fractions).

    Samples where the writer stands still share one arc fraction; the lift there is
    the largest of theirs, so a lift that starts during a pause is not lost.
    """
    keys, inverse = np.unique(frac, return_inverse=True)
    top = np.full(len(keys), -np.inf)
    np.maximum.at(top, inverse, lift)
    return np.interp(phase, keys, top)


def _speed_limited(lift, step):
    """The smallest profile (T,) above ``lift`` that changes by at most ``step`` per sample,
    smoothed with a Gaussian of ``LIFT_SMOOTHING`` samples (a person's pen, not a corner)."""
    i = np.arange(len(lift))
    cone = lift[None, :] - step * np.abs(i[:, None] - i[None, :])
    return gaussian_filter1d(cone.max(axis=1), LIFT_SMOOTHING, mode="nearest")

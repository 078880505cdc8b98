"""The pieces of a scripted hand's script: a grasp that moves the held point along
waypoints (:class:`GraspSegment`), a push of given force (:class:`PushSegment`), and
the minimum-jerk profile of the grasps' motion (:func:`min_jerk`).

Each segment is an immutable description of one interval of the script; the
:class:`~drake_flowfield.robot.systems.HumanForceScript` plays them. No Drake import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from drake_flowfield import _validate
from drake_flowfield.robot.systems.hand_law import hand_force

__all__ = ["INTERPOLATIONS", "GraspSegment", "PushSegment", "min_jerk"]

#: How a GraspSegment's hand moves between waypoints.
INTERPOLATIONS = ("min_jerk", "spline")


def min_jerk(s):
    """Minimum-jerk profile and its derivative on s in [0, 1].

    Returns
    -------
    (phi, dphi) : floats
        ``phi = 10 s^3 - 15 s^4 + 6 s^5`` (0 -> 1, zero velocity and
        acceleration at both ends) and ``dphi/ds``.
    """
    s = min(max(float(s), 0.0), 1.0)
    return (s**3 * (10.0 - 15.0 * s + 6.0 * s * s),
            30.0 * s * s * (1.0 - 2.0 * s + s * s))


def _read_only(arr: np.ndarray) -> np.ndarray:
    """``arr`` (the segment's own copy) made read-only."""
    arr.setflags(write=False)
    return arr


def _set(segment, **values):
    """Set checked fields of a frozen segment (in ``__post_init__``)."""
    for name, value in values.items():
        object.__setattr__(segment, name, value)


@dataclass(frozen=True, eq=False)
class GraspSegment:
    """The hand holds the point and moves along waypoints: a spring-damper to the hand.

    While ``t_start <= t < t_end`` the force on the grasped point T is
    :func:`hand_force`::

        F_W = K_h (p_hand - p_WT) + D_h (v_hand - v_WT)

    scaled down to ``f_max`` in magnitude if that bound is given. Between
    consecutive waypoints the hand moves by a minimum-jerk profile (at rest at
    every waypoint), or, with ``interpolation="spline"``, along a C2 cubic
    spline through all waypoints (at rest at the first and last only): a hand
    that traces a dense path, as in kinesthetic teaching.

    With ``from_tip=True`` the hand first closes on the point where it is at
    ``t_start`` (the :class:`~drake_flowfield.robot.systems.HumanForceScript`
    records it then) and moves from there through the waypoints; the waypoint
    times must then be after ``t_start`` (default: evenly spaced, the last at
    ``t_end``).

    A segment is immutable (a frozen dataclass; its arrays are its own
    read-only copies): a script's forces depend only on its segments and the
    Context. Use :func:`dataclasses.replace` for a changed copy.

    Parameters
    ----------
    t_start, t_end : float
        Grasp interval [s], ``t_end > t_start``.
    p_W_hand : array, shape (M, 3) or (3,)
        Hand waypoints in the world frame [m], M >= 1 (a single one: the hand
        stays still).
    times : array, shape (M,), optional
        Absolute waypoint times [s], increasing, within [t_start, t_end];
        default evenly spaced from t_start to t_end.
    K_h : float, default=500.0
        Hand stiffness [N/m] (a relaxed human grip is a few hundred N/m).
    D_h : float, default=30.0
        Hand damping [N s/m].
    f_max : float, optional
        Bound on the force magnitude [N]; default none.
    interpolation : {"min_jerk", "spline"}, default="min_jerk"
    from_tip : bool, default=False
        Start from where the point is at ``t_start``.
    """

    t_start: float
    t_end: float
    p_W_hand: np.ndarray
    times: np.ndarray | None = None
    K_h: float = 500.0
    D_h: float = 30.0
    f_max: float | None = None
    interpolation: str = "min_jerk"
    from_tip: bool = False

    def __post_init__(self):
        t_start, t_end = _validate.time_interval(self.t_start, self.t_end, "GraspSegment")
        P, _ = _validate.points_or_point(self.p_W_hand, "GraspSegment.p_W_hand", 3,
                                         dim_note="x, y, z")
        M = P.shape[0]
        _validate.choice(self.interpolation, "GraspSegment.interpolation", INTERPOLATIONS)
        _set(self, t_start=t_start, t_end=t_end, p_W_hand=_read_only(P),
             from_tip=bool(self.from_tip))
        if self.times is None and self.from_tip:
            T = np.linspace(self.t_start, self.t_end, M + 1)[1:]
        elif self.times is None:
            T = np.linspace(self.t_start, self.t_end, M) if M > 1 else np.array([self.t_start])
        else:
            T = self._checked_times(M)
        _set(self, times=_read_only(T),
             K_h=_validate.nonnegative_finite(self.K_h, "GraspSegment.K_h"),
             D_h=_validate.nonnegative_finite(self.D_h, "GraspSegment.D_h"),
             f_max=None if self.f_max is None else
             _validate.nonnegative_finite(self.f_max, "GraspSegment.f_max"))
        # The last path (with from_tip, through the start point) and spline through it,
        # for the start point they were made for: memos of values that never change (the
        # segment is immutable), keyed on the only input that varies, p_start.
        _set(self, _path_cache=None, _spline_cache=None)

    def _checked_times(self, M) -> np.ndarray:
        """The given waypoint times (M,) [s], checked against the waypoints and the interval."""
        name = "GraspSegment.times"
        T = _validate.increasing(self.times, name, M, what="waypoint times",
                                 count_note="one per waypoint of p_W_hand")
        if self.from_tip and T[0] <= self.t_start:
            raise _validate.InputError(f"{name}: with from_tip the first waypoint time must "
                                       "be after t_start (the hand starts at the tip then)")
        if T[0] < self.t_start - 1e-12 or T[-1] > self.t_end + 1e-12:
            raise _validate.InputError(f"{name}: must lie within [t_start, t_end] = "
                                       f"[{self.t_start}, {self.t_end}], got {T}")
        return T

    def _path(self, p_start):
        """Waypoints (M', 3) and times (M',) (read-only), with the start point when from_tip,
        and the key of the start point (None without from_tip); InputError if from_tip has
        no finite start point."""
        if not self.from_tip:
            return self.p_W_hand, self.times, None
        key = None if p_start is None else \
            tuple(np.asarray(p_start, dtype=float).reshape(3).tolist())
        if key is None or not all(map(math.isfinite, key)):
            raise _validate.InputError("GraspSegment.hand: from_tip needs the start point p_start")
        cached = self._path_cache
        if cached is None or cached[0] != key:
            P = _read_only(np.vstack([np.array(key), self.p_W_hand]))
            cached = (key, P, _read_only(np.concatenate([[self.t_start], self.times])))
            _set(self, _path_cache=cached)
        return cached[1], cached[2], key

    def hand(self, t, p_start=None):
        """Hand position (3,) [m] and velocity (3,) [m/s] in the world frame at time t [s].

        ``p_start`` (3,) is where the point was at ``t_start`` (from_tip only).
        """
        P, T, key = self._path(p_start)
        if self.interpolation == "spline" and len(T) > 1 and T[0] < t < T[-1]:
            if self._spline_cache is None or self._spline_cache[0] != key:
                _set(self, _spline_cache=(key, CubicSpline(T, P, axis=0, bc_type="clamped")))
            spline = self._spline_cache[1]
            return spline(t), spline(t, 1)
        if len(T) == 1 or t <= T[0]:
            return P[0].copy(), np.zeros(3)
        if t >= T[-1]:
            return P[-1].copy(), np.zeros(3)
        i = int(np.searchsorted(T, t, side="right")) - 1
        dt = T[i + 1] - T[i]
        phi, dphi = min_jerk((t - T[i]) / dt)
        delta = P[i + 1] - P[i]
        return P[i] + phi * delta, (dphi / dt) * delta

    def force(self, t, p_WH, v_WH, p_start=None):
        """Force on the point H (3,) [N], world frame, at time t (inside the segment)."""
        p_hand, v_hand = self.hand(t, p_start)
        return hand_force(p_hand, v_hand, p_WH, v_WH, self.K_h, self.D_h, self.f_max)


@dataclass(frozen=True, eq=False)
class PushSegment:
    """A push of given force on the point, independent of its motion.

    The force is ``f_W`` during ``[t_start, t_end)``, ramped linearly from and
    to zero over ``ramp`` seconds at both ends (``ramp = 0``: a step).
    Immutable, like :class:`GraspSegment` (``f_W`` is its own read-only copy).

    Parameters
    ----------
    t_start, t_end : float
        Push interval [s], ``t_end > t_start``.
    f_W : array, shape (3,)
        Force in the world frame [N].
    ramp : float, default=0.0
        Ramp duration [s], at most half the interval.
    """

    t_start: float
    t_end: float
    f_W: np.ndarray
    ramp: float = 0.0

    def __post_init__(self):
        t_start, t_end = _validate.time_interval(self.t_start, self.t_end, "PushSegment")
        _set(self, t_start=t_start, t_end=t_end,
             f_W=_read_only(_validate.vector(self.f_W, "PushSegment.f_W", 3)),
             ramp=_validate.nonnegative_finite(self.ramp, "PushSegment.ramp"))
        if self.ramp > 0.5 * (self.t_end - self.t_start):
            raise _validate.InputError(f"PushSegment.ramp: {self.ramp} s exceeds half the duration "
                             f"{self.t_end - self.t_start} s")

    def force(self, t, p_WH, v_WH, p_start=None):
        """Force on the point H (3,) [N], world frame, at time t (inside the segment)."""
        if self.ramp == 0.0:
            return self.f_W.copy()
        scale = min(1.0, (t - self.t_start) / self.ramp, (self.t_end - t) / self.ramp)
        return max(scale, 0.0) * self.f_W

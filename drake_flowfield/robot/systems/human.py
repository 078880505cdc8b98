"""HumanForceScript: a scripted human hand that grasps or pushes a point of the arm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["GraspSegment", "PushSegment", "HumanForceScript", "min_jerk"]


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


def _check_times(t_start, t_end, name):
    try:
        t0, t1 = float(t_start), float(t_end)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: t_start and t_end must be numbers") from err
    if not (np.isfinite(t0) and np.isfinite(t1)):
        raise ValueError(f"{name}: t_start and t_end must be finite, got {t0}, {t1}")
    if not t1 > t0:
        raise ValueError(f"{name}: needs t_end > t_start (a positive duration), got "
                         f"t_start={t0}, t_end={t1}")
    return t0, t1


def _nonneg(value, name):
    try:
        val = float(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected a number >= 0, got {value!r}") from err
    if not (np.isfinite(val) and val >= 0.0):
        raise ValueError(f"{name}: must be finite and >= 0, got {value!r}")
    return val


@dataclass
class GraspSegment:
    """The hand holds the point and moves along waypoints: a spring-damper to the hand.

    While ``t_start <= t < t_end`` the force on the grasped point T is::

        F_W = K_h (p_hand - p_WT) + D_h (v_hand - v_WT)

    scaled down to ``f_max`` in magnitude if that bound is given. Between
    consecutive waypoints the hand moves by a minimum-jerk profile (at rest at
    every waypoint), or, with ``interpolation="spline"``, along a C2 cubic
    spline through all waypoints (at rest at the first and last only): a hand
    that traces a dense path, as in kinesthetic teaching.

    With ``from_tip=True`` the hand first closes on the point where it is at
    ``t_start`` (the :class:`HumanForceScript` records it then) and moves from
    there through the waypoints; the waypoint times must then be after
    ``t_start`` (default: evenly spaced, the last at ``t_end``).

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
        self.t_start, self.t_end = _check_times(self.t_start, self.t_end, "GraspSegment")
        P = np.asarray(self.p_W_hand, dtype=float)
        if P.ndim == 1:
            P = P[None, :]
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1:
            raise ValueError(f"GraspSegment.p_W_hand: expected shape (M, 3) with M >= 1, "
                             f"got {np.shape(self.p_W_hand)}")
        if not np.all(np.isfinite(P)):
            raise ValueError("GraspSegment.p_W_hand: waypoints must be finite")
        self.p_W_hand = P
        M = P.shape[0]
        if self.interpolation not in ("min_jerk", "spline"):
            raise ValueError(f"GraspSegment.interpolation: expected 'min_jerk' or 'spline', "
                             f"got {self.interpolation!r}")
        self.from_tip = bool(self.from_tip)
        if self.times is None and self.from_tip:
            T = np.linspace(self.t_start, self.t_end, M + 1)[1:]
        elif self.times is None:
            T = np.linspace(self.t_start, self.t_end, M) if M > 1 else np.array([self.t_start])
        else:
            T = np.asarray(self.times, dtype=float).reshape(-1)
            if T.shape != (M,):
                raise ValueError(f"GraspSegment.times: expected shape ({M},) to match "
                                 f"p_W_hand, got {T.shape}")
            if not np.all(np.isfinite(T)):
                raise ValueError("GraspSegment.times: must be finite")
            if M > 1 and not np.all(np.diff(T) > 0):
                raise ValueError(f"GraspSegment.times: must be strictly increasing, got {T}")
            if self.from_tip and T[0] <= self.t_start:
                raise ValueError("GraspSegment.times: with from_tip the first waypoint time must "
                                 "be after t_start (the hand starts at the tip then)")
            if T[0] < self.t_start - 1e-12 or T[-1] > self.t_end + 1e-12:
                raise ValueError(f"GraspSegment.times: must lie within [t_start, t_end] = "
                                 f"[{self.t_start}, {self.t_end}], got {T}")
        self.times = T
        self._spline_cache = None
        self.K_h = _nonneg(self.K_h, "GraspSegment.K_h")
        self.D_h = _nonneg(self.D_h, "GraspSegment.D_h")
        if self.f_max is not None:
            self.f_max = _nonneg(self.f_max, "GraspSegment.f_max")

    def _path(self, p_start):
        """Waypoints (M', 3) and times (M',), with the start point when from_tip."""
        if not self.from_tip:
            return self.p_W_hand, self.times
        return (np.vstack([np.asarray(p_start, dtype=float), self.p_W_hand]),
                np.concatenate([[self.t_start], self.times]))

    def hand(self, t, p_start=None):
        """Hand position (3,) [m] and velocity (3,) [m/s] in the world frame at time t [s].

        ``p_start`` (3,) is where the point was at ``t_start`` (from_tip only).
        """
        if self.from_tip and (p_start is None or not np.all(np.isfinite(p_start))):
            raise ValueError("GraspSegment.hand: from_tip needs the start point p_start")
        P, T = self._path(p_start)
        if self.interpolation == "spline" and len(T) > 1 and T[0] < t < T[-1]:
            key = None if not self.from_tip else tuple(np.asarray(p_start, dtype=float))
            if self._spline_cache is None or self._spline_cache[0] != key:
                self._spline_cache = (key, CubicSpline(T, P, axis=0, bc_type="clamped"))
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

    def force(self, t, p_WT, v_WT, p_start=None):
        """Force on the point (3,) [N], world frame, at time t (inside the segment)."""
        p_hand, v_hand = self.hand(t, p_start)
        F = self.K_h * (p_hand - p_WT) + self.D_h * (v_hand - v_WT)
        if self.f_max is not None:
            norm = np.linalg.norm(F)
            if norm > self.f_max:
                F = F * (self.f_max / norm)
        return F


@dataclass
class PushSegment:
    """A push of given force on the point, independent of its motion.

    The force is ``f_W`` during ``[t_start, t_end)``, ramped linearly from and
    to zero over ``ramp`` seconds at both ends (``ramp = 0``: a step).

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
        self.t_start, self.t_end = _check_times(self.t_start, self.t_end, "PushSegment")
        f = np.asarray(self.f_W, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ValueError(f"PushSegment.f_W: expected a finite (3,) array, got {self.f_W!r}")
        self.f_W = f
        self.ramp = _nonneg(self.ramp, "PushSegment.ramp")
        if self.ramp > 0.5 * (self.t_end - self.t_start):
            raise ValueError(f"PushSegment.ramp: {self.ramp} s exceeds half the duration "
                             f"{self.t_end - self.t_start} s")

    def force(self, t, p_WT, v_WT, p_start=None):
        """Force on the point (3,) [N], world frame, at time t (inside the segment)."""
        if self.ramp == 0.0:
            return self.f_W.copy()
        scale = min(1.0, (t - self.t_start) / self.ramp, (self.t_end - t) / self.ramp)
        return max(scale, 0.0) * self.f_W


class HumanForceScript(LeafSystem):
    """A scripted human hand acting on a point T fixed on a frame of the arm.

    Outside every segment the force is zero; inside a segment it is the
    segment's :meth:`force` (the first matching segment wins if they overlap).
    The force is applied at T on T's body through an
    ``ExternallyAppliedSpatialForce`` (no moment about T).

    Input ports
    -----------
    p_WT : (3,) position of the grasped point T in the world frame [m].
    v_WT : (3,) velocity of T in the world frame [m/s]
        (from a :class:`~drake_flowfield.robot.systems.TipStateSource` on the same
        frame and point).

    Output ports
    ------------
    spatial_force : abstract, List[ExternallyAppliedSpatialForce_[float]]
        For ``plant.get_applied_spatial_force_input_port()``.
    f_human_W : (3,) the force on T in the world frame [N] (for logging).
    grasping : (1,) 1.0 while a segment is active, else 0.0.

    Parameters
    ----------
    segments : sequence of GraspSegment or PushSegment
    plant : MultibodyPlant (finalized)
    frame : Frame or str
        Frame F of the grasped point (the tip frame, or e.g. an elbow link's).
    p_FT : array, shape (3,), default zeros
        The grasped point in frame F [m].
    """

    def __init__(self, segments, plant, frame, p_FT=(0.0, 0.0, 0.0)):
        super().__init__()
        segments = list(segments)
        for i, seg in enumerate(segments):
            if not isinstance(seg, (GraspSegment, PushSegment)):
                raise ValueError(f"segments[{i}]: expected a GraspSegment or PushSegment, "
                                 f"got {type(seg).__name__}")
        self._segments = segments
        if isinstance(frame, str):
            if not plant.HasFrameNamed(frame):
                raise ValueError(f"frame: the plant has no frame named {frame!r}")
            frame = plant.GetFrameByName(frame)
        if not isinstance(frame, Frame):
            raise ValueError(f"frame: expected a Frame or a frame name, got {frame!r}")
        p_FT = np.asarray(p_FT, dtype=float)
        if p_FT.shape != (3,) or not np.all(np.isfinite(p_FT)):
            raise ValueError(f"p_FT: expected a finite (3,) array, got {p_FT!r}")
        self._body_index = frame.body().index()
        X_BF = frame.GetFixedPoseInBodyFrame()
        self._p_BT = X_BF.multiply(p_FT)
        # Reused output values (set_value copies them into the port's cache).
        self._force = ExternallyAppliedSpatialForce_[float]()
        self._force.body_index = self._body_index
        self._force.p_BoBq_B = self._p_BT
        self._zero3 = np.zeros(3)
        self._no_forces = []

        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._v_port = self.DeclareVectorInputPort("v_WT", 3)
        # Where the point was when each from_tip grasp began (NaN before).
        self._anchors = self.DeclareDiscreteState(np.full(3 * len(segments), np.nan))
        for i, seg in enumerate(segments):
            if getattr(seg, "from_tip", False):
                # A one-shot event at t_start (the period is beyond any simulation).
                self.DeclarePeriodicDiscreteUpdateEvent(
                    period_sec=1e9, offset_sec=seg.t_start,
                    update=lambda context, state, i=i: self._Capture(context, state, i))
        self.DeclareAbstractOutputPort(
            "spatial_force", lambda: Value[list[ExternallyAppliedSpatialForce_[float]]](),
            self.CalcSpatialForces)
        self.DeclareVectorOutputPort("f_human_W", 3, self.CalcForceVector)
        self.DeclareVectorOutputPort("grasping", 1, self.CalcGrasping,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def segments(self):
        return list(self._segments)

    def _Capture(self, context, discrete_state, i):
        anchors = context.get_discrete_state(self._anchors).get_value().copy()
        anchors[3 * i:3 * i + 3] = self._p_port.Eval(context)
        discrete_state.get_mutable_vector(self._anchors).SetFromVector(anchors)

    def _ActiveIndex(self, t):
        for i, seg in enumerate(self._segments):
            if seg.t_start <= t < seg.t_end:
                return i
        return None

    def _Active(self, t):
        i = self._ActiveIndex(t)
        return None if i is None else self._segments[i]

    def Force(self, t, p_WT, v_WT, p_start=None):
        """The force (3,) [N] in the world frame at time t for tip state p_WT, v_WT.

        ``p_start`` (3,): where the point was when the active grasp began
        (needed by from_tip grasps; zero force while it is unknown).
        """
        seg = self._Active(t)
        if seg is None:
            return np.zeros(3)
        p_WT = np.asarray(p_WT, dtype=float)
        v_WT = np.asarray(v_WT, dtype=float)
        if not (all_finite(p_WT) and all_finite(v_WT)):
            return np.zeros(3)
        if getattr(seg, "from_tip", False) and (p_start is None or not all_finite(p_start)):
            return np.zeros(3)
        F = seg.force(t, p_WT, v_WT, p_start)
        return F if all_finite(F) else np.zeros(3)

    def _ForceFromContext(self, context, i=None):
        t = context.get_time()
        if i is None:
            i = self._ActiveIndex(t)
        if i is None:
            return np.zeros(3)
        anchors = context.get_discrete_state(self._anchors).get_value()
        return self.Force(t, self._p_port.Eval(context), self._v_port.Eval(context),
                          anchors[3 * i:3 * i + 3])

    def CalcSpatialForces(self, context, output):
        # Outside every segment: no force at all (the common case, every plant step).
        i = self._ActiveIndex(context.get_time())
        if i is None:
            output.set_value(self._no_forces)
            return
        f = self._force
        f.F_Bq_W = SpatialForce(self._zero3, self._ForceFromContext(context, i))
        output.set_value([f])

    def CalcForceVector(self, context, output: BasicVector):
        output.SetFromVector(self._ForceFromContext(context))

    def CalcGrasping(self, context, output: BasicVector):
        output.SetFromVector([0.0 if self._Active(context.get_time()) is None else 1.0])

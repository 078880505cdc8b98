"""The human hand: HumanForceScript, scripted, grasps or pushes a point of the arm; LiveHand
is driven from outside (a person at a browser). Both hold a point through :func:`hand_force`."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot.systems._checks import all_finite, resolve_frame

__all__ = ["GraspSegment", "PushSegment", "HumanForceScript", "LiveHand", "hand_force", "min_jerk"]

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


def hand_force(p_hand, v_hand, p_WH, v_WH, K_h, D_h, f_max=None) -> np.ndarray:
    """The force of a hand that holds the point H: a spring-damper to the hand.

    ``F_W = K_h (p_hand - p_WH) + D_h (v_hand - v_WH)``, scaled down to
    ``f_max`` in magnitude if that bound is given. The one hand law of the
    scripted hand (:class:`GraspSegment`) and of the live hand
    (:class:`LiveHand`).

    Parameters
    ----------
    p_hand, v_hand : array, shape (3,)
        The hand's position [m] and velocity [m/s], world frame.
    p_WH, v_WH : array, shape (3,)
        The grasped point's position [m] and velocity [m/s], world frame.
    K_h : float
        Hand stiffness [N/m].
    D_h : float
        Hand damping [N s/m].
    f_max : float, optional
        Bound on the force's magnitude [N]; None: no bound.

    Returns
    -------
    ndarray, shape (3,)
        The force on H in the world frame [N].
    """
    F = K_h * (np.asarray(p_hand) - p_WH) + D_h * (np.asarray(v_hand) - v_WH)
    if f_max is not None:
        norm = np.linalg.norm(F)
        if norm > f_max:
            F = F * (f_max / norm)
    return F


def deprecated_point_keyword(p_FH, p_FT, owner: str):
    """The hand's point ``p_FH`` (default zeros), or ``p_FT``, its former name, with a
    DeprecationWarning."""
    if p_FT is not None:
        if p_FH is not None:
            raise _validate.InputError("p_FT: the former name of p_FH; give only p_FH")
        warnings.warn(f"{owner}: the keyword p_FT is deprecated; it is named p_FH (the "
                      "grasped point H in the frame F)", DeprecationWarning, stacklevel=3)
        return p_FT
    return (0.0, 0.0, 0.0) if p_FH is None else p_FH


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
    ``t_start`` (the :class:`HumanForceScript` records it then) and moves from
    there through the waypoints; the waypoint times must then be after
    ``t_start`` (default: evenly spaced, the last at ``t_end``).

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
        # The last spline through the path and the start point it was made for: a memo
        # of values that never change (the segment is immutable), keyed on the only
        # input that varies, p_start.
        _set(self, _spline_cache=None)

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
            raise _validate.InputError("GraspSegment.hand: from_tip needs the start point p_start")
        P, T = self._path(p_start)
        if self.interpolation == "spline" and len(T) > 1 and T[0] < t < T[-1]:
            key = None if not self.from_tip else tuple(np.asarray(p_start, dtype=float).tolist())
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


class HumanForceScript(LeafSystem):
    """A scripted human hand acting on a point H fixed on a frame of the arm.

    .. pydrake_system::

        name: HumanForceScript
        input_ports:
        - p_WH
        - v_WH
        output_ports:
        - spatial_force
        - f_human_W
        - grasping

    Outside every segment the force is zero; inside a segment it is the
    segment's :meth:`force` (the first matching segment wins if they overlap).
    The force is applied at H on H's body through an
    ``ExternallyAppliedSpatialForce`` (no moment about H). Where each
    ``from_tip`` grasp began is discrete state, captured at its ``t_start``.

    Input ports
    -----------
    p_WH : (3,) position of the grasped point H in the world frame [m].
    v_WH : (3,) velocity of H in the world frame [m/s]
        (from a :class:`~drake_flowfield.robot.systems.TipStateSource` on the same
        frame and point, built with ``point="H"``).

    Output ports
    ------------
    spatial_force : abstract, List[ExternallyAppliedSpatialForce_[float]]
        For ``plant.get_applied_spatial_force_input_port()``.
    f_human_W : (3,) the force on H in the world frame [N] (logged as ``f_human``).
    grasping : (1,) 1.0 while a segment is active, else 0.0.

    Parameters
    ----------
    segments : sequence of GraspSegment or PushSegment
    plant : MultibodyPlant (finalized)
    frame : Frame or str
        Frame F of the grasped point (the tip frame, or e.g. an elbow link's).
    p_FH : array, shape (3,), default zeros
        The grasped point in frame F [m].
    p_FT : array, shape (3,), optional
        Deprecated: the former name of ``p_FH`` (a DeprecationWarning).
    """

    def __init__(self, segments, plant, frame, p_FH=None, *, p_FT=None):
        super().__init__()
        p_FH = deprecated_point_keyword(p_FH, p_FT, "HumanForceScript")
        segments = list(segments)
        for i, seg in enumerate(segments):
            if not isinstance(seg, (GraspSegment, PushSegment)):
                raise _validate.InputError(f"segments[{i}]: expected a GraspSegment or "
                                           f"PushSegment, got {type(seg).__name__}")
        self._segments = segments
        frame = resolve_frame(plant, frame)
        p_FH = _validate.vector(p_FH, "p_FH", 3)
        self._body_index = frame.body().index()
        self._p_BH = frame.GetFixedPoseInBodyFrame().multiply(p_FH)
        self._zero3 = np.zeros(3)

        self._p_port = self.DeclareVectorInputPort("p_WH", 3)
        self._v_port = self.DeclareVectorInputPort("v_WH", 3)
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

    def Force(self, t, p_WH, v_WH, p_start=None, i=None):
        """The force (3,) [N] in the world frame at time t for the point's state p_WH, v_WH.

        ``p_start`` (3,): where the point was when the active grasp began
        (needed by from_tip grasps; zero force while it is unknown). ``i``:
        the active segment's index, if known.
        """
        i = self._ActiveIndex(t) if i is None else i
        if i is None:
            return np.zeros(3)
        seg = self._segments[i]
        p_WH = np.asarray(p_WH, dtype=float)
        v_WH = np.asarray(v_WH, dtype=float)
        if not (all_finite(p_WH) and all_finite(v_WH)):
            return np.zeros(3)
        if getattr(seg, "from_tip", False) and (p_start is None or not all_finite(p_start)):
            return np.zeros(3)
        F = seg.force(t, p_WH, v_WH, p_start)
        return F if all_finite(F) else np.zeros(3)

    def _ForceFromContext(self, context, i):
        anchors = context.get_discrete_state(self._anchors).get_value()
        return self.Force(context.get_time(), self._p_port.Eval(context),
                          self._v_port.Eval(context), anchors[3 * i:3 * i + 3], i)

    def CalcSpatialForces(self, context, output):
        # Outside every segment: no force at all (the common case, every plant step).
        i = self._ActiveIndex(context.get_time())
        if i is None:
            output.set_value([])
            return
        force = ExternallyAppliedSpatialForce_[float]()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BH
        force.F_Bq_W = SpatialForce(self._zero3, self._ForceFromContext(context, i))
        output.set_value([force])

    def CalcForceVector(self, context, output: BasicVector):
        i = self._ActiveIndex(context.get_time())
        output.SetFromVector(np.zeros(3) if i is None else self._ForceFromContext(context, i))

    def CalcGrasping(self, context, output: BasicVector):
        output.SetFromVector([0.0 if self._ActiveIndex(context.get_time()) is None else 1.0])


class LiveHand(LeafSystem):
    """A hand driven from outside, e.g. by a person at a browser: it moves towards a
    commanded target and, while grasping, holds a point H of the arm.

    .. pydrake_system::

        name: LiveHand
        input_ports:
        - p_WH
        - v_WH
        - command
        output_ports:
        - spatial_force
        - f_human_W
        - grasping
        - p_hand

    The hand law is the scripted hand's, :func:`hand_force` (a spring-damper
    from the hand to H, bounded by ``f_max``). The hand itself moves like a
    person's: every ``period`` it heads for the commanded target at a speed of
    at most ``max_speed``, in a straight line at constant velocity until the
    next update, so its position is continuous in time::

        p_hand(t) = p_k + v_k (t - t_k),   v_hand = v_k,   t_k <= t < t_k + period
        v_k = (target - p_k) / period, scaled down to |v_k| <= max_speed

    When the command's grasp flag rises the hand closes on the point where it
    is (``p_k = p_WH``, ``v_k = 0``), as a scripted ``from_tip`` grasp does;
    when it falls the force is zero at once. A target that is not finite
    holds the hand where it is. Everything is discrete state: ``[p_k (3),
    v_k (3), t_k, grasping]``.

    Input ports
    -----------
    p_WH : (3,) position of the grasped point H in the world frame [m].
    v_WH : (3,) velocity of H in the world frame [m/s].
    command : (4,) ``[target (3) [m], grasp]``: the hand's target in the
        world frame and 1.0 to grasp, 0.0 to let go.

    Output ports
    ------------
    spatial_force : abstract, List[ExternallyAppliedSpatialForce_[float]]
        For ``plant.get_applied_spatial_force_input_port()``.
    f_human_W : (3,) the force on H in the world frame [N] (logged as ``f_human``).
    grasping : (1,) 1.0 while grasping, else 0.0.
    p_hand : (3,) the hand's position in the world frame [m].

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
    frame : Frame or str
        Frame F of the grasped point.
    p_FH : array, shape (3,), default zeros
        The grasped point in frame F [m].
    K_h : float, default=500.0
        Hand stiffness [N/m] (as the scripted grasps).
    D_h : float, default=30.0
        Hand damping [N s/m].
    f_max : float, optional
        Bound on the force's magnitude [N]; default none.
    max_speed : float, default=0.3
        The hand's top speed [m/s].
    period : float, default=0.01
        Update period of the hand's motion [s].
    p_hand_initial : array, shape (3,), default zeros
        Where the hand is before the first update; at initialization it
        moves to the commanded target if that is finite.
    """

    def __init__(self, plant, frame, p_FH=None, *, K_h=500.0, D_h=30.0, f_max=None,
                 max_speed=0.3, period=0.01, p_hand_initial=None):
        super().__init__()
        frame = resolve_frame(plant, frame)
        p_FH = _validate.vector((0.0, 0.0, 0.0) if p_FH is None else p_FH, "p_FH", 3)
        self._body_index = frame.body().index()
        self._p_BH = frame.GetFixedPoseInBodyFrame().multiply(p_FH)
        self._K_h = _validate.nonnegative_finite(K_h, "K_h")
        self._D_h = _validate.nonnegative_finite(D_h, "D_h")
        self._f_max = None if f_max is None else _validate.nonnegative_finite(f_max, "f_max")
        self._max_speed = _validate.positive_finite(max_speed, "max_speed")
        self._period = _validate.positive_finite(period, "period")
        p0 = np.zeros(3) if p_hand_initial is None else \
            _validate.vector(p_hand_initial, "p_hand_initial", 3)
        self._zero3 = np.zeros(3)

        self._p_port = self.DeclareVectorInputPort("p_WH", 3)
        self._v_port = self.DeclareVectorInputPort("v_WH", 3)
        self._command_port = self.DeclareVectorInputPort("command", 4)
        # [p_k (3), v_k (3), t_k, grasping]
        self._state = self.DeclareDiscreteState(np.concatenate([p0, np.zeros(5)]))
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.UpdateHand)
        force_inputs = {self.time_ticket(), self.xd_ticket(),
                        self._p_port.ticket(), self._v_port.ticket()}
        self.DeclareAbstractOutputPort(
            "spatial_force", lambda: Value[list[ExternallyAppliedSpatialForce_[float]]](),
            self.CalcSpatialForces, prerequisites_of_calc=force_inputs)
        self.DeclareVectorOutputPort("f_human_W", 3, self.CalcForceVector,
                                     prerequisites_of_calc=force_inputs)
        self.DeclareVectorOutputPort("grasping", 1, self.CalcGrasping,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("p_hand", 3, self.CalcHandPosition,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.xd_ticket()})

    @property
    def period(self) -> float:
        """The update period of the hand's motion [s]."""
        return self._period

    def _Initialize(self, context, discrete_state):
        x = context.get_discrete_state(self._state).get_value().copy()
        target = self._command_port.Eval(context)[:3]
        if all_finite(target):
            x[0:3] = target
        x[3:6] = 0.0
        x[6] = context.get_time()
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def UpdateHand(self, context, discrete_state):
        """One step of the hand's motion: where it is now, and its velocity until the next."""
        x = context.get_discrete_state(self._state).get_value()
        t = context.get_time()
        p = x[0:3] + x[3:6] * (t - x[6])
        command = self._command_port.Eval(context)
        grasp = bool(command[3] > 0.5)
        if grasp and x[7] < 0.5:
            p_WH = self._p_port.Eval(context)
            if all_finite(p_WH):                # closes on the point where it is
                p = np.array(p_WH, dtype=float)
            else:
                grasp = False
        target = command[:3]
        v = np.zeros(3)
        if all_finite(target):
            v = (target - p) / self._period
            speed = np.linalg.norm(v)
            if speed > self._max_speed:
                v *= self._max_speed / speed
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([p, v, [t, 1.0 if grasp else 0.0]]))

    def _Hand(self, context):
        x = context.get_discrete_state(self._state).get_value()
        return x[0:3] + x[3:6] * (context.get_time() - x[6]), x[3:6], x[7] > 0.5

    def Force(self, context) -> np.ndarray:
        """The force (3,) [N] on H in the world frame (zero while not grasping)."""
        p_hand, v_hand, grasping = self._Hand(context)
        if not grasping:
            return np.zeros(3)
        p_WH, v_WH = self._p_port.Eval(context), self._v_port.Eval(context)
        if not (all_finite(p_WH) and all_finite(v_WH)):
            return np.zeros(3)
        F = hand_force(p_hand, v_hand, p_WH, v_WH, self._K_h, self._D_h, self._f_max)
        return F if all_finite(F) else np.zeros(3)

    def CalcSpatialForces(self, context, output):
        if context.get_discrete_state(self._state).GetAtIndex(7) < 0.5:
            output.set_value([])                # not grasping: no force at all
            return
        force = ExternallyAppliedSpatialForce_[float]()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p_BH
        force.F_Bq_W = SpatialForce(self._zero3, self.Force(context))
        output.set_value([force])

    def CalcForceVector(self, context, output: BasicVector):
        output.SetFromVector(self.Force(context))

    def CalcGrasping(self, context, output: BasicVector):
        output.SetFromVector([context.get_discrete_state(self._state).GetAtIndex(7)])

    def CalcHandPosition(self, context, output: BasicVector):
        output.SetFromVector(self._Hand(context)[0])

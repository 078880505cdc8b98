"""The human hand: HumanForceScript, scripted, grasps or pushes a point of the arm; LiveHand
is driven from outside (a person at a browser). Both hold a point through :func:`hand_force`.

This module holds the scripted hand's system; the script's segments are in
:mod:`~drake_flowfield.robot.systems.hand_segments`, the hand law in
:mod:`~drake_flowfield.robot.systems.hand_law` and the live hand in
:mod:`~drake_flowfield.robot.systems.live_hand`, all importable from here too.
"""

from __future__ import annotations

import warnings

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot.systems._checks import all_finite, resolve_frame
# Re-exported: every name keeps the import path it had before the split.
from drake_flowfield.robot.systems.hand_law import hand_force
from drake_flowfield.robot.systems.hand_segments import (INTERPOLATIONS,  # noqa: F401
                                                         GraspSegment, PushSegment, min_jerk)
from drake_flowfield.robot.systems.live_hand import LiveHand

__all__ = ["GraspSegment", "PushSegment", "HumanForceScript", "LiveHand", "hand_force", "min_jerk"]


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

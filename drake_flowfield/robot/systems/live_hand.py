"""The live hand: a hand driven from outside (a person at a browser) that holds a point H
of the arm through :func:`~drake_flowfield.robot.systems.hand_force`."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot.systems._checks import all_finite, resolve_frame
from drake_flowfield.robot.systems.hand_law import hand_force

__all__ = ["LiveHand"]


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

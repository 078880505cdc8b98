"""ImpedanceController: task-space impedance control without a force sensor (eq. 8-12).

The law (docs/method.md, section 6), computed every ``period`` from the
plant's ``CalcMassMatrix``, ``CalcJacobianSpatialVelocity`` (kV),
``CalcBiasSpatialAcceleration`` (kV), ``CalcBiasTerm`` and
``CalcGravityGeneralizedForces`` at the estimated state::

    F   = Lambda (a_d + J M^-1 C v - Jdot v) - K e - D (V - V_d)
    tau = -tau_g + J^T F - d_null (I - J^T Jbar^T) M v
    u   = clip(B^T tau, -effort, effort)

with the 6-row task ``J`` of the tip frame T (rows: angular, then
translational, world frame), the error ``e = [rot(R_WT R_WD^T); p_WT -
p_WT_desired]``, ``V = J v``, ``V_d = [0; v_WT_desired]``, ``a_d = [0;
a_WT_desired]``, ``Lambda = (J M^-1 J^T)^-1`` (damped:
:func:`damped_task_inertia`) and the dynamically consistent inverse ``Jbar =
M^-1 J^T Lambda``. Everything after Drake's calls is one compiled kernel
per update, :func:`drake_flowfield.robot._law_kernel.controller_update` (the
checks, the law's terms split as ``tau = -tau_g + tau_dissipative + beta
tau_driving`` with ``beta`` the energy tank's gate, the clip, the power and
the tank's booking, written into the state in place).

- The desired inertia is the robot's own, so no external force appears in
  the law: it reads no force signal (eq. 12). The closed loop is then
  ``Lambda (xddot - xddot_d) + D edot + K e = F_ext``.
- ``Lambda (J M^-1 C v - Jdot v)`` is the task-space Coriolis term ``mu
  xdot`` of eq. (8), taken along the actual velocity (Drake gives ``C(q, v)
  v``, not C alone); on the desired motion it equals ``mu xdot_d``.
- The rotational rows hold the tip orientation at ``R_WT_desired`` (default:
  the orientation latched at initialisation, kept in the discrete state).
  ``task="position"`` drops them (3-row task).
- The null-space term damps self-motion at the rate ``null_damping`` [1/s]
  (``-d_null M v`` projected by ``I - J^T Jbar^T``): it does not act on the
  task. With nv equal to the task size there is no null space.
- Gravity: Drake's tau_g is on the right of ``M vdot + C v = tau_g + tau``,
  so compensation is ``-tau_g``.
- Activation (docs/method.md, section 11): the translational stiffness and
  damping fade with the field's activation a in [0, 1] to the free-space
  damping and friction of :class:`FreeSpace`: where no skill is active the
  arm is light to move and comes to rest where it is left.
- Sampled damping: D is replaced by
  :func:`~drake_flowfield.robot._law_kernel.sampled_damping` (D, J M^-1 J^T,
  period), the damping in series with the arm's admittance over one held
  period: it decays every mode monotonically and is D where the arm is heavy.
- Power and energy: ``power`` is the net power the held torque injects,
  ``(tau + tau_g) . v`` [W], ``energy`` ``[injected, tank level, returned]``
  [J] (:class:`EnergyTank`). The tank's invariant: ``injected <= initial
  level + returned`` at every update.
- Optional inputs, as MultibodyPlant's: an input that is not connected takes
  its neutral value (the constant gains, the activation 1, no drag); nothing
  is switched on by a flag.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot import _law_kernel
from drake_flowfield.robot.systems._at_state import declare_plant_context_at
from drake_flowfield.robot.systems._checks import all_finite, resolve_frame
from drake_flowfield.robot.systems.impedance_params import (EnergyTank, FreeSpace, ImpedanceGains,
                                                           with_translational_gains)
from drake_flowfield.robot.systems.task_space import (arm_dimensions, arm_actuation,
                                                      critical_damping, damped_task_inertia,
                                                      rotation_error)

__all__ = ["EnergyTank", "FreeSpace", "ImpedanceController", "ImpedanceGains", "TASKS",
           "critical_damping", "damped_task_inertia", "rotation_error"]

#: Task-space choices: 6 rows (orientation held) or 3 rows (position only).
TASKS = ("pose", "position")
_NAN3 = np.full(3, np.nan)
_ZERO3 = np.zeros(3)           # no drag (read only)
_ZERO3.setflags(write=False)


class _ArmAtEstimatedState(LeafSystem):
    """The arm's plant context at the ``estimated_state`` input (a cache entry of this
    system's context, recomputed when the input changes, with the state's finiteness
    checked once) and the tip's ``p_WT``, ``v_WT`` computed in it: the kinematics a
    controller and a source share."""

    def __init__(self, plant, instance, tip_frame, task):
        super().__init__()
        self._nq, self._nv = arm_dimensions(plant, instance, task)
        self._plant, self._instance = plant, instance
        self._frame = resolve_frame(plant, tip_frame, "tip_frame", instance)
        self._world = plant.world_frame()
        self._p_TT = np.zeros(3)
        self._state_port = self.DeclareVectorInputPort("estimated_state", self._nq + self._nv)
        self._plant_context_entry = declare_plant_context_at(
            self, "plant_context_at_estimated_state", plant, self._state_port, instance,
            frame=self._frame)

    tip_frame = property(lambda self: self._frame, doc="The tip frame T (a Frame of the plant).")

    def _DeclareTipOutputs(self):
        at_state = {self._plant_context_entry.ticket()}
        self.DeclareVectorOutputPort("p_WT", 3, self.CalcTipPosition,
                                     prerequisites_of_calc=at_state)
        self.DeclareVectorOutputPort("v_WT", 3, self.CalcTipVelocity,
                                     prerequisites_of_calc=at_state)

    def _PlantContext(self, context):
        """The estimated state (nq + nv,) and the plant context set to it (None if not finite)."""
        at = self._plant_context_entry.Eval(context)
        return at.x, (at.context if at.finite else None)

    def CalcTipPosition(self, context, output):
        """p_WT (3,) [m] at the estimated state (NaN if it is not finite): the translation
        of the tip's pose, which the update reads too (the tip T is the frame's origin)."""
        at = self._plant_context_entry.Eval(context)
        output.SetFromVector(at.X_WF[:, 3] if at.finite else _NAN3)

    def CalcTipVelocity(self, context, output):
        """v_WT (3,) [m/s] at the estimated state (NaN if it is not finite)."""
        _, plant_context = self._PlantContext(context)
        output.SetFromVector(_NAN3 if plant_context is None else
                             self._frame.CalcSpatialVelocityInWorld(plant_context).translational())


class ImpedanceController(_ArmAtEstimatedState):
    """Task-space impedance control of the tool tip (eq. 8-12; the law: this module's text).

    .. pydrake_system::

        name: ImpedanceController
        input_ports:
        - estimated_state
        - desired_WT
        - K_trans
        - D_trans
        - activation
        - drag
        output_ports:
        - actuation
        - fault
        - power
        - energy
        - p_WT
        - v_WT

    Every ``period`` (sample-and-hold) the actuation of the law at the estimated
    state. Fail-safe: a bad input or result gives gravity compensation (clipped)
    and ``fault = 1``; a non-finite state zero actuation and ``fault = 1``: the
    actuation is never non-finite. The plant context of the kinematics is a
    cache entry (as in Drake's ``JointStiffnessController``).

    Input ports
    -----------
    estimated_state : (nq + nv,) the arm's state [q; v] [rad, rad/s].
    desired_WT : (9,) ``[p; v; a]`` desired tip motion, world frame [m, m/s,
        m/s^2] (stack separate signals with a Multiplexer). Not connected: the
        fail-safe, unless ``gravity_compensation_only``.
    K_trans, D_trans : (9,) each, translational stiffness [N/m] and damping
        [N s/m], 3 x 3 row-major, world frame. Not connected: the constant
        ones. Not symmetric positive definite: the fail-safe. With
        ``damping_ratio``, ``D_trans`` is not read.
    activation : (1,) the field's activation in [0, 1]. Not connected: 1.
    drag : (3,) ``w = s u`` [-], ``|w| <= 1``: the translational damping
        becomes ``D - (D - drag_damping) w w^T``. Read only with a constant
        isotropic ``D_trans`` (:meth:`drag_compatible`) and K_trans, D_trans
        not connected. Not connected: no drag. ``|w| > 1`` or NaN: the fail-safe.

    Output ports
    ------------
    actuation : (nu,) actuator inputs (joint torques [N m]) in the order of
        ``plant.get_actuation_input_port(instance)``.
    fault : (1,) 1.0 if the last update fell back to the fail-safe.
    power : (1,) ``(tau + tau_g) . v`` [W] of the held torque.
    energy : (3,) ``[injected, level, returned]`` [J].
    p_WT, v_WT : (3,) each: the tip's position [m] and velocity [m/s] at the
        estimated state (NaN where it is not finite).

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
        Only ``instance`` may have degrees of freedom; one actuator per joint.
    instance : ModelInstanceIndex
    tip_frame : Frame or str
    period : float, optional
        Torque-loop period [s]; default the plant's time step, or 1 ms.
    K_trans : float, (3,) or (3, 3), default=1500.0
        Translational stiffness [N/m], world frame.
    D_trans : float, (3,) or (3, 3), default=120.0
        Translational damping [N s/m], world frame.
    K_rot : float, (3,) or (3, 3), default=(400, 400, 40)
        Rotational stiffness [N m/rad] in the tip frame T.
    D_rot : float, (3,) or (3, 3), default=(2.5, 2.5, 0.25)
        Rotational damping [N m s/rad] in the tip frame T.
    damping_ratio : float, optional
        D recomputed as :func:`critical_damping` (Lambda, K, ratio).
    null_damping : float, default=50.0
        Null-space damping rate [1/s].
    task : {"pose", "position"}, default="pose"
    R_WT_desired : array (3, 3) or RotationMatrix, optional
        Orientation to hold; default the initial orientation.
    gravity_compensation_only : bool, default=False
        ``tau = -tau_g`` (the teaching mode); the other inputs are not read.
    singular_damping : float, default=1e-3
        Damping of the normalised eigenvalues of ``J M^-1 J^T``.
    effort_limits : array, shape (nu,), optional
        Override of the actuators' effort limits [N m].
    free_space : FreeSpace or dict, optional
    energy_tank : EnergyTank, dict or bool, default=True
    sampled_damping : bool, default=True
        False: the printed law's D, held.
    drag_damping : float, optional
        The translational damping along a full drag [N s/m] (> 0); default
        the free-space damping.
    """

    def __init__(self, plant, instance, tip_frame, *, period=None,
                 K_trans=1500.0, D_trans=120.0, K_rot=(400.0, 400.0, 40.0),
                 D_rot=(2.5, 2.5, 0.25), damping_ratio=None, null_damping=50.0,
                 task="pose", R_WT_desired=None, gravity_compensation_only=False,
                 singular_damping=1e-3, effort_limits=None, free_space=None,
                 energy_tank=True, sampled_damping=True, drag_damping=None):
        task = _validate.choice(task, "task", TASKS)
        super().__init__(plant, instance, tip_frame, task)
        self._task = task
        self._gravity_only = bool(gravity_compensation_only)
        if period is None:
            period = plant.time_step() if plant.time_step() > 0 else 1e-3
        self._period = _validate.positive_finite(period, "period")
        self._gains = ImpedanceGains.checked(K_trans, D_trans, K_rot, D_rot, damping_ratio,
                                             null_damping, singular_damping)
        self._KD = self._gains.stacked(self._task)
        self._B, self._effort = arm_actuation(plant, instance, effort_limits)
        self._B_identity = bool(np.array_equal(self._B, np.eye(self._nv)))
        self._R_fixed = None
        if R_WT_desired is not None:
            R = R_WT_desired.matrix() if isinstance(R_WT_desired, RotationMatrix) \
                else R_WT_desired
            self._R_fixed = _validate.rotation_matrix(R, "R_WT_desired")
        self._free = FreeSpace.of(free_space)
        self._tank = EnergyTank.of(energy_tank)
        self._tank_vector = np.array([float(self._tank.enabled),
                                      self._tank.level_band * self._tank.capacity,
                                      self._tank.capacity, self._period])
        self._sample_period = self._period if sampled_damping else 0.0
        d_drag = self._free.damping if drag_damping is None else \
            _validate.positive_finite(drag_damping, "drag_damping")
        self._drag_release = float(self._gains.D_trans[0, 0]) - d_drag \
            if self.drag_compatible(D_trans, damping_ratio) else 0.0
        g, f = self._gains, self._free
        self._law = np.array([g.null_damping, g.singular_damping, g.damping_ratio, f.damping,
                              f.friction, f.friction_speed, self._sample_period])
        self._DeclarePortsAndState()

    @staticmethod
    def drag_compatible(D_trans, damping_ratio=None) -> bool:
        """Whether a controller with these arguments releases its damping along ``drag``."""
        if damping_ratio is not None:
            return False
        try:
            D = _validate.spd_matrix(D_trans, "D_trans", 3)
        except _validate.InputError:
            return False
        return bool(np.allclose(D, D[0, 0] * np.eye(3), rtol=1e-12, atol=0.0))

    def _DeclarePortsAndState(self):
        """Inputs, the plant-context cache entry, the discrete state, events and outputs."""
        nv = self._nv
        self._desired_port = self.DeclareVectorInputPort("desired_WT", 9)
        self._K_port = self.DeclareVectorInputPort("K_trans", 9)
        self._D_port = self.DeclareVectorInputPort("D_trans", 9)
        self._activation_port = self.DeclareVectorInputPort("activation", 1)
        self._drag_port = self.DeclareVectorInputPort("drag", 3)
        self._actuation_index = self.DeclareDiscreteState(nv)
        self._fault_index = self.DeclareDiscreteState(1)
        R0 = self._R_fixed if self._R_fixed is not None else np.eye(3)
        self._R_index = self.DeclareDiscreteState(R0.reshape(-1))
        self._power_index = self.DeclareDiscreteState(1)
        # [injected, level, returned] [J]
        self._energy_index = self.DeclareDiscreteState([0.0, self._tank.initial, 0.0])
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._Update)
        for name, index in (("actuation", self._actuation_index), ("fault", self._fault_index),
                            ("power", self._power_index), ("energy", self._energy_index)):
            self.DeclareStateOutputPort(name, index)
        self._DeclareTipOutputs()

    # ------------------------------------------------------------------ info
    gains = property(lambda self: self._gains,
                     doc="The constant gains (connected K_trans, D_trans replace them).")
    effort_limits = property(lambda self: self._effort.copy(),
                             doc="(nu,) effort limits [N m] in actuation order.")
    period = property(lambda self: self._period, doc="The torque-loop period [s].")
    energy_tank = property(lambda self: self._tank, doc="The energy tank's parameters.")
    free_space = property(lambda self: self._free, doc="The free-space damping and friction.")

    @property
    def drag_damping(self):
        """The translational damping along a full drag [N s/m] (None: the drag is not read)."""
        return float(self._gains.D_trans[0, 0]) - self._drag_release \
            if self._drag_release else None

    def R_WT_desired(self, context) -> np.ndarray:
        """The held orientation (3, 3) in this system's ``context``."""
        return context.get_discrete_state(self._R_index).get_value().reshape(3, 3).copy()

    # ---------------------------------------------------------------- update
    def _Initialize(self, context, discrete_state):
        _, plant_context = self._PlantContext(context)
        u = np.zeros(self._nv)
        if plant_context is not None:
            if self._R_fixed is None:
                R = self._frame.CalcPoseInWorld(plant_context).rotation().matrix()
                discrete_state.set_value(self._R_index, R.reshape(-1))
            # The inputs may come from systems not yet initialised in this context
            # (Drake applies every initialisation update to the same context): the
            # first actuation is gravity compensation, until the update at t = 0.
            tau_g = self._plant.CalcGravityGeneralizedForces(plant_context)
            if all_finite(tau_g):
                u = np.clip(self._B.T @ -tau_g, -self._effort, self._effort)
        discrete_state.set_value(self._actuation_index, u)
        discrete_state.set_value(self._fault_index, [0.0])

    def _Update(self, context, discrete_state):
        energy = discrete_state.get_mutable_value(self._energy_index)
        fault, power = self._Command(context, discrete_state.value(self._R_index).reshape(3, 3),
                                     energy, discrete_state.get_mutable_value(
                                         self._actuation_index), np.empty(self._nv))
        discrete_state.get_mutable_value(self._fault_index)[0] = fault
        discrete_state.get_mutable_value(self._power_index)[0] = power

    def CalcGeneralizedForces(self, context, R_WD, level=None):
        """Unsaturated generalized forces (nv,) [N m] and the fault flag.

        ``context`` is this system's context; ``R_WD`` (3, 3) the orientation
        to hold; ``level`` [J] the energy tank's level (default: the one in
        ``context``).
        """
        energy = context.get_discrete_state(self._energy_index).get_value().copy()
        if level is not None:
            energy[1] = level
        tau = np.empty(self._nv)
        fault, _ = self._Command(context, R_WD, energy, np.empty(self._effort.size), tau)
        return tau, bool(fault)

    def _Command(self, context, R_WD, energy, u, tau):
        """One update into ``u`` (nu,) (the actuation), ``tau`` (nv,) [N m] (unsaturated) and
        ``energy`` (3,) [J] (booked); returns ``(fault, power)`` (1.0 or 0.0, [W])."""
        at = self._plant_context_entry.Eval(context)
        x, plant_context = at.x, (at.context if at.finite else None)
        if plant_context is None:                      # the state is not finite: no torque
            return self._Hold(None, None, energy, u, tau, 1.0)
        v = x[self._nq:]
        tau_g = self._plant.CalcGravityGeneralizedForces(plant_context)
        if self._gravity_only:
            return self._Hold(v, tau_g, energy, u, tau, 0.0)
        inputs = self._Inputs(context)
        if inputs is None:
            return self._Hold(v, tau_g, energy, u, tau, 1.0)
        desired, KD, drag, activation = inputs
        plant, ctx, W, frame = self._plant, plant_context, self._world, self._frame
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        X_WT = at.X_WF                                                # [R_WT | p_WT]
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, self._p_TT,
                                              W, W)
        Jdot_v = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, frame,
                                                   self._p_TT, W, W).get_coeffs()
        if self._task != "pose":
            J, Jdot_v = J[3:], Jdot_v[3:]
        return _law_kernel.call("controller_update", M, Cv, X_WT, J, Jdot_v, v, tau_g, desired,
                                R_WD, KD, drag, self._drag_release, activation, self._law,
                                self._B, self._B_identity, self._effort, self._tank_vector,
                                energy, tau, u)

    def _Hold(self, v, tau_g, energy, u, tau, fault):
        """The fail-safe (and the teaching mode's) update: ``-tau_g`` (zero and a fault where
        the state or gravity is not finite), clipped, its power booked; returns ``(fault,
        power)``."""
        ok = v is not None and all_finite(tau_g)
        tau[:] = -tau_g if ok else 0.0
        power = _law_kernel.call("actuate", tau, tau_g if ok else tau, v if ok else tau, ok,
                                 0.0, self._B, self._B_identity, self._effort, self._tank_vector,
                                 energy, u)
        return (fault if ok else 1.0), power

    def _Inputs(self, context):
        """The desired motion (9,), ``[K_T D_T]``, the drag (3,) (:data:`_ZERO3` where it is
        not read) and the activation from the inputs (the neutral value of each one not
        connected); None if the desired motion is not connected or the gains are bad."""
        port = self._desired_port
        if not port.HasValue(context):
            return None
        KD, drag = self._KD, _ZERO3
        if self._K_port.HasValue(context) or self._D_port.HasValue(context):
            KD = self._VariableGains(context)
            if KD is None:
                return None
        elif self._drag_release != 0.0 and self._drag_port.HasValue(context):
            drag = self._drag_port.Eval(context)
        activation = 1.0
        if self._activation_port.HasValue(context):
            activation = float(self._activation_port.Eval(context)[0])
        return port.Eval(context), KD, drag, activation

    def _VariableGains(self, context):
        """``[K_T D_T]`` with the K_trans, D_trans inputs (the constant ones where not
        connected); None if they are not symmetric positive definite."""
        g = self._gains
        K = self._K_port.Eval(context).reshape(3, 3) if self._K_port.HasValue(context) \
            else g.K_trans
        D = self._D_port.Eval(context).reshape(3, 3) \
            if g.damping_ratio <= 0.0 and self._D_port.HasValue(context) else g.D_trans
        return with_translational_gains(self._KD, K, D)

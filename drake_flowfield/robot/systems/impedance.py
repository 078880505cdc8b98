"""ImpedanceController: task-space impedance control without a force sensor (eq. 8-12)."""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.math import RotationMatrix
from scipy.linalg.lapack import dposv as _dposv
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from drake_flowfield import _numba
from drake_flowfield.robot._law_kernel import impedance_law
from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["ImpedanceController", "TASKS", "critical_damping", "damped_task_inertia", "rotation_error"]

#: Task-space choices: 6 rows (orientation held) or 3 rows (position only).
TASKS = ("pose", "position")
#: How the desired motion comes in: three ports, or one stacked (9,) port.
DESIRED_INPUTS = ("separate", "stacked")


def rotation_error(R_WT, R_WD) -> np.ndarray:
    """Rotation vector of ``R_WT R_WD^T`` (from desired D to actual T), world frame.

    Parameters
    ----------
    R_WT, R_WD : array, shape (3, 3)
        Actual and desired orientations in the world frame.

    Returns
    -------
    ndarray, shape (3,)
        Axis times angle [rad] in the world frame, angle in [0, pi].
    """
    R = np.asarray(R_WT) @ np.asarray(R_WD).T
    return _quaternion_rotation_vector(RotationMatrix(R).ToQuaternion())


def _quaternion_rotation_vector(q) -> np.ndarray:
    """Rotation vector (3,) [rad] of a unit quaternion, angle in [0, pi]."""
    return _rotation_vector_wxyz(q.w(), q.x(), q.y(), q.z())


def _rotation_vector_wxyz(w, x, y, z) -> np.ndarray:
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])  # small-angle limit
    k = 2.0 * math.atan2(s, w) / s
    return np.array([k * x, k * y, k * z])


def _matrix_rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix (3, 3), angle in [0, pi].

    The control loop's path: the unit quaternion by Shepperd's method (from
    the largest of its four components, stable at every angle) in Python
    floats, then as :func:`_quaternion_rotation_vector`. Equal to Drake's
    ``RotationMatrix(R).ToQuaternion()`` route to rounding (tested).
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        t = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        return _rotation_vector_wxyz(0.25 * t, (r21 - r12) / t, (r02 - r20) / t, (r10 - r01) / t)
    if r00 >= r11 and r00 >= r22:
        t = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        return _rotation_vector_wxyz((r21 - r12) / t, 0.25 * t, (r01 + r10) / t, (r02 + r20) / t)
    if r11 >= r22:
        t = 2.0 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        return _rotation_vector_wxyz((r02 - r20) / t, (r01 + r10) / t, 0.25 * t, (r12 + r21) / t)
    t = 2.0 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
    return _rotation_vector_wxyz((r10 - r01) / t, (r02 + r20) / t, (r12 + r21) / t, 0.25 * t)


def _gain_matrix(value, name: str) -> np.ndarray:
    """Scalar, (3,) diagonal or (3, 3) matrix -> symmetric positive definite (3, 3)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(3)
    elif arr.shape == (3,):
        arr = np.diag(arr)
    elif arr.shape != (3, 3):
        raise ValueError(f"{name}: expected a scalar, a (3,) diagonal or a (3, 3) matrix, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite")
    if not np.allclose(arr, arr.T, rtol=1e-9, atol=1e-12):
        raise ValueError(f"{name}: must be symmetric")
    if np.min(np.linalg.eigvalsh(arr)) <= 0.0:
        raise ValueError(f"{name}: must be positive definite, eigenvalues "
                         f"{np.linalg.eigvalsh(arr)}")
    return 0.5 * (arr + arr.T)


def damped_task_inertia(Lambda_inv: np.ndarray, damping: float) -> np.ndarray:
    """Lambda = (J M^-1 J^T)^-1 with a damped inverse that stays bounded at singularities.

    The matrix is first scaled to unit diagonal (``S = s Lambda_inv s`` with
    ``s = diag(Lambda_inv)^-1/2``), which makes the damping independent of the
    units of the rows (rad vs m). Each eigenvalue ``e`` of S is inverted as
    ``e / (e^2 + damping^2)``: ``1 / e`` to a relative error below
    ``(damping / e)^2`` away from singularities, and smoothly to zero along a
    singular direction (no inertia, hence no force, commanded there).

    Parameters
    ----------
    Lambda_inv : array, shape (m, m)
        ``J M^-1 J^T``, symmetric positive semi-definite.
    damping : float
        Damping of the normalised eigenvalues (>= 0).

    Returns
    -------
    ndarray, shape (m, m)
        The (damped) task-space inertia Lambda, symmetric to rounding.
    """
    s = 1.0 / np.sqrt(np.maximum(Lambda_inv.diagonal(), 1e-300))
    ss = s[:, None] * s
    S = Lambda_inv * ss
    # (S^2 + damping^2 I)^-1 S has S's eigenvectors and the eigenvalues
    # e / (e^2 + damping^2): the damped inverse without an eigendecomposition,
    # by one Cholesky solve (LAPACK dposv; S^2 + damping^2 I is positive
    # definite for damping > 0).
    info = 1
    if damping > 0.0:
        _, S_inv, info = _dposv(S @ S + _scaled_identity(len(s), damping * damping), S, lower=1)
    if info != 0:
        # No damping: the eigen route (squaring S would square its condition
        # number), 1 / e and zero along exactly singular directions.
        e, U = np.linalg.eigh(0.5 * (S + S.T))
        e = np.maximum(e, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_e = np.where(e > 0.0, e / (e * e + damping * damping), 0.0)
        S_inv = (U * inv_e) @ U.T
    return S_inv * ss


@functools.lru_cache(maxsize=16)
def _scaled_identity(m: int, value: float) -> np.ndarray:
    out = value * np.eye(m)
    out.setflags(write=False)
    return out


def critical_damping(Lambda: np.ndarray, K: np.ndarray, zeta: float) -> np.ndarray:
    """Damping that gives every mode of ``Lambda e'' + D e' + K e = 0`` the ratio ``zeta``.

    ``D = 2 zeta Lambda^1/2 (Lambda^-1/2 K Lambda^-1/2)^1/2 Lambda^1/2`` (the
    generalised critical damping); for scalars ``D = 2 zeta sqrt(K Lambda)``.
    Symmetric positive semi-definite; it goes to zero along a direction in
    which the (damped) task inertia vanishes.

    Parameters
    ----------
    Lambda : array, shape (m, m)
        Task-space inertia, symmetric positive semi-definite.
    K : array, shape (m, m)
        Stiffness, symmetric positive definite.
    zeta : float
        Damping ratio [-].

    Returns
    -------
    ndarray, shape (m, m)
    """
    w, U = np.linalg.eigh(0.5 * (Lambda + Lambda.T))
    w = np.maximum(w, 1e-12 * max(float(np.max(w)), 1e-300))
    L_half = (U * np.sqrt(w)) @ U.T
    L_mhalf = (U / np.sqrt(w)) @ U.T
    wk, V = np.linalg.eigh(L_mhalf @ K @ L_mhalf)
    Kn_half = (V * np.sqrt(np.maximum(wk, 0.0))) @ V.T
    D = 2.0 * zeta * (L_half @ Kn_half @ L_half)
    return 0.5 * (D + D.T)


class ImpedanceController(LeafSystem):
    """Task-space impedance control of the tool tip, method.md section 6 (eq. 8-12).

    Every ``period`` (sample-and-hold) it computes, from its own copy of the
    plant and with the plant's ``CalcMassMatrix``, ``CalcJacobianSpatialVelocity``
    (kV), ``CalcBiasSpatialAcceleration`` (kV), ``CalcBiasTerm`` and
    ``CalcGravityGeneralizedForces``::

        F   = Lambda (a_d + J M^-1 C v - Jdot v) - K e - D (V - V_d)
        tau = -tau_g + J^T F - d_null (I - J^T Jbar^T) M v

    with the 6-row task ``J`` of the tip frame T (rows: angular, then
    translational, world frame), the error ``e = [rot(R_WT R_WD^T);
    p_WT - p_WT_desired]``, ``V = J v``, ``V_d = [0; v_WT_desired]``,
    ``a_d = [0; a_WT_desired]``, ``Lambda = (J M^-1 J^T)^-1`` (damped, see
    :func:`damped_task_inertia`) and the dynamically consistent inverse
    ``Jbar = M^-1 J^T Lambda``.

    - The desired inertia is the robot's own, so no external force appears in
      the law: it reads no force signal (eq. 12). The closed loop is then
      ``Lambda (xddot - xddot_d) + D edot + K e = F_ext``.
    - ``Lambda (J M^-1 C v - Jdot v)`` is the task-space Coriolis term
      ``mu xdot`` of eq. (8), taken along the actual velocity (Drake gives
      ``C(q, v) v``, not C alone); on the desired motion it equals
      ``mu xdot_d``.
    - The rotational rows hold the tip orientation at ``R_WT_desired``
      (default: the orientation latched at initialisation from the state
      input). ``task="position"`` drops them (3-row task).
    - The null-space term damps self-motion at the rate ``null_damping``
      [1/s] (``-d_null M v`` projected by ``I - J^T Jbar^T``): it does not act on
      the task. With nv equal to the task size there is no null space.
    - Gravity: Drake's tau_g is on the right of ``M vdot + C v = tau_g + tau``,
      so compensation is ``-tau_g``. ``gravity_compensation_only=True`` gives
      ``tau = -tau_g`` (the teaching mode); the desired inputs are then ignored
      and need not be connected.
    - Speed: with numba installed (the ``fast`` extra) the arithmetic after
      Drake's calls is a compiled kernel
      (:func:`drake_flowfield.robot._law_kernel.impedance_law`), equal to the numpy code
      to rounding; ``damping_ratio`` and ``singular_damping=0`` stay in numpy.
    - Saturation: each joint torque is clipped to the actuator's effort limit
      (``JointActuator.effort_limit()``, or ``effort_limits``).
    - Fail-safe: a non-finite desired input (or a non-finite result) gives
      gravity compensation (clipped) and ``fault = 1``; a non-finite state gives
      zero torque and ``fault = 1``. The torque output is never non-finite.

    Input ports
    -----------
    state : (nq + nv,) the arm's state [q; v] (``plant.get_state_output_port(instance)``).
    p_WT_desired : (3,) desired tip position, world frame [m].
    v_WT_desired : (3,) desired tip velocity, world frame [m/s].
    a_WT_desired : (3,) desired tip acceleration, world frame [m/s^2].
    desired_WT : (9,) ``[p; v; a]`` desired, stacked; with
        ``desired_input="stacked"`` this one port replaces the three above
        (a FlowFieldSource's ``desired_WT``: one port read per step).

    Output ports
    ------------
    tau : (nu,) joint torques [N m] in the order of
        ``plant.get_actuation_input_port(instance)``.
    fault : (1,) 1.0 if the last update fell back to the fail-safe.

    Parameters
    ----------
    plant : MultibodyPlant (finalized)
        Only ``instance`` may have degrees of freedom; one actuator per joint.
    instance : ModelInstanceIndex
    tip_frame : Frame or str
    period : float, optional
        Torque-loop period [s]; default the plant's time step (1 ms), or 1 ms
        for a continuous plant.
    K_trans : float, (3,) or (3, 3), default=1500.0
        Translational stiffness [N/m], world frame. 2 cm of displacement then
        takes 30 N, which the WAM's wrist (6.9 N m continuous at J5/J6, 0.18 m
        from the tip) can still resist while holding the orientation.
    D_trans : float, (3,) or (3, 3), default=120.0
        Translational damping [N s/m], world frame: damping ratio 0.7 to 1.2
        over the WAM's task inertias (1.7 to 4.8 kg in the drawing posture).
    K_rot : float, (3,) or (3, 3), default=(400, 400, 40)
        Rotational stiffness [N m/rad] expressed in the tip frame T (rotated
        to W at each update). Stiff about the axes normal to the pen, so that
        the transient coupling of the task inertia (a tip force also
        accelerates the orientation) tilts the pen by well under 1 degree;
        soft about the pen axis (T's z, the roll, irrelevant to drawing),
        whose task inertia is only 5e-4 kg m^2 and whose joint J7 has 1.36 N m.
    D_rot : float, (3,) or (3, 3), default=(2.5, 2.5, 0.25)
        Rotational damping [N m s/rad] in the tip frame T (about critical).
    damping_ratio : float, optional
        If given, the damping is not constant: it is recomputed at every update
        from the task inertia as :func:`critical_damping` (Lambda, K, ratio),
        replacing ``D_trans`` and ``D_rot``.
    null_damping : float, default=50.0
        Null-space damping rate [1/s] (self-motion decays like exp(-50 t)):
        a 20 N push on the WAM's elbow for 1 s then moves the elbow by about
        5 cm, and the tip by under 3 mm.
    task : {"pose", "position"}, default="pose"
    R_WT_desired : array (3, 3) or RotationMatrix, optional
        Orientation to hold; default the initial orientation.
    gravity_compensation_only : bool, default=False
    singular_damping : float, default=1e-3
        Damping of the normalised eigenvalues of ``J M^-1 J^T``.
    effort_limits : array, shape (nu,), optional
        Override of the actuators' effort limits [N m].
    desired_input : {"separate", "stacked"}, default="separate"
        The desired motion as three inputs or as the one ``desired_WT``.
    variable_gains : bool, default=False
        Adds the inputs ``K_trans`` and ``D_trans`` (9 each: 3 x 3
        row-major, world frame [N/m], [N s/m]) that replace the constant
        translational gains at every update, e.g. from a
        :class:`FlowFieldSource` built with covariance gains. Inputs that are
        not finite, or not symmetric positive definite, give gravity
        compensation and the fault output, like any other bad input.
    """

    def __init__(self, plant, instance, tip_frame, *, period=None,
                 K_trans=1500.0, D_trans=120.0, K_rot=(400.0, 400.0, 40.0),
                 D_rot=(2.5, 2.5, 0.25), damping_ratio=None,
                 null_damping=50.0,
                 task="pose", R_WT_desired=None, gravity_compensation_only=False,
                 singular_damping=1e-3, effort_limits=None, variable_gains=False,
                 desired_input="separate"):
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant: must be finalized")
        self._plant = plant
        self._instance = instance
        nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
        if plant.num_velocities() != nv:
            raise ValueError(
                f"plant: only the arm instance may have degrees of freedom (the plant has "
                f"{plant.num_velocities()} velocities, the instance {nv})")
        if nv < 3:
            raise ValueError(f"instance: the arm needs at least 3 joints, has {nv}")
        if task not in TASKS:
            raise ValueError(f"task: must be one of {TASKS}, got {task!r}")
        if task == "pose" and nv < 6:
            raise ValueError(f"task: 'pose' needs nv >= 6, the arm has nv = {nv}; "
                             "use task='position'")
        if isinstance(tip_frame, str):
            if not plant.HasFrameNamed(tip_frame, instance):
                raise ValueError(f"tip_frame: the arm has no frame named {tip_frame!r}")
            tip_frame = plant.GetFrameByName(tip_frame, instance)
        if not isinstance(tip_frame, Frame):
            raise ValueError(f"tip_frame: expected a Frame or a frame name, got {tip_frame!r}")
        self._frame = tip_frame
        self._world = plant.world_frame()
        self._task = task
        self._gravity_only = bool(gravity_compensation_only)
        self._nq, self._nv = nq, nv

        if period is None:
            period = plant.time_step() if plant.time_step() > 0 else 1e-3
        period = float(period)
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: must be finite and > 0, got {period!r}")
        self._period = period

        self._K_trans = _gain_matrix(K_trans, "K_trans")
        self._D_trans = _gain_matrix(D_trans, "D_trans")
        self._K_rot = _gain_matrix(K_rot, "K_rot")
        self._D_rot = _gain_matrix(D_rot, "D_rot")
        if damping_ratio is not None:
            damping_ratio = float(damping_ratio)
            if not (np.isfinite(damping_ratio) and damping_ratio > 0):
                raise ValueError(f"damping_ratio: must be finite and > 0, got {damping_ratio!r}")
        self._damping_ratio = damping_ratio
        null_damping = float(null_damping)
        if not (np.isfinite(null_damping) and null_damping >= 0):
            raise ValueError(f"null_damping: must be finite and >= 0, got {null_damping!r}")
        self._null_damping = null_damping
        singular_damping = float(singular_damping)
        if not (np.isfinite(singular_damping) and singular_damping >= 0):
            raise ValueError(f"singular_damping: must be finite and >= 0, got {singular_damping!r}")
        self._singular_damping = singular_damping

        # Actuation: one actuator per velocity; u = B^T tau_generalized.
        actuators = sorted(plant.GetJointActuatorIndices(instance), key=int)
        if len(actuators) != nv:
            raise ValueError(f"instance: needs one actuator per joint ({nv}), has {len(actuators)}")
        B = plant.MakeActuationMatrix()
        cols = [plant.get_joint_actuator(a).input_start() for a in actuators]
        self._B = B[:, cols]
        self._B_identity = bool(np.array_equal(self._B, np.eye(nv)))
        if not np.allclose(np.abs(self._B).sum(axis=0), 1.0) or \
                np.linalg.matrix_rank(self._B) != nv:
            raise ValueError("instance: the actuators must drive distinct single-dof joints")
        nu = nv
        if effort_limits is None:
            limits = np.array([plant.get_joint_actuator(a).effort_limit() for a in actuators])
        else:
            limits = np.asarray(effort_limits, dtype=float).reshape(-1)
            if limits.shape != (nu,):
                raise ValueError(f"effort_limits: expected shape ({nu},), got {limits.shape}")
        if np.any(np.isnan(limits)) or np.any(limits <= 0):
            raise ValueError(f"effort_limits: must be > 0 (inf for none), got {limits}")
        self._effort = limits
        self._neg_effort = -limits

        self._plant_context = plant.CreateDefaultContext()
        self._p_TT = np.zeros(3)
        m = 6 if task == "pose" else 3
        # [K_T  D_T] (m, 2m): the stiffness and damping in the tip frame
        # (rotational rows) and the world frame (translational rows), applied
        # to [e; dV] at once; T = diag(R_WT, I) and [e, dV] are scratch.
        Z = np.zeros((3, 3))
        if task == "pose":
            K_T = np.block([[self._K_rot, Z], [Z, self._K_trans]])
            D_T = np.block([[self._D_rot, Z], [Z, self._D_trans]])
        else:
            K_T, D_T = self._K_trans, self._D_trans
        self._KD = np.hstack([K_T, D_T])
        self._T = np.eye(m)
        self._ED = np.zeros((m, 2))
        if R_WT_desired is not None:
            R = R_WT_desired.matrix() if isinstance(R_WT_desired, RotationMatrix) \
                else np.asarray(R_WT_desired, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)) or \
                    not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise ValueError("R_WT_desired: expected a (3, 3) rotation matrix")
            self._R_fixed = R
        else:
            self._R_fixed = None

        self._state_port = self.DeclareVectorInputPort("state", nq + nv)
        if desired_input not in DESIRED_INPUTS:
            raise ValueError(f"desired_input: must be one of {DESIRED_INPUTS}, "
                             f"got {desired_input!r}")
        self._stacked = desired_input == "stacked"
        if self._stacked:
            self._desired_port = self.DeclareVectorInputPort("desired_WT", 9)
        else:
            self._p_port = self.DeclareVectorInputPort("p_WT_desired", 3)
            self._v_port = self.DeclareVectorInputPort("v_WT_desired", 3)
            self._a_port = self.DeclareVectorInputPort("a_WT_desired", 3)
        self._variable = bool(variable_gains)
        if self._variable:
            if self._damping_ratio is not None:
                raise ValueError("variable_gains: cannot be combined with damping_ratio "
                                 "(the damping comes with the stiffness)")
            self._Kin_port = self.DeclareVectorInputPort("K_trans", 9)
            self._Din_port = self.DeclareVectorInputPort("D_trans", 9)

        # The compiled law covers every case but the damping_ratio variant and
        # singular_damping = 0 (whose eigen route stays in numpy).
        self._use_kernel = self._damping_ratio is None and self._singular_damping > 0.0
        self._tau_index = self.DeclareDiscreteState(nu)
        self._fault_index = self.DeclareDiscreteState(1)
        R0 = self._R_fixed if self._R_fixed is not None else np.eye(3)
        self._R_index = self.DeclareDiscreteState(R0.reshape(-1))
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)
        self._tau_port = self.DeclareStateOutputPort("tau", self._tau_index)
        self._fault_port = self.DeclareStateOutputPort("fault", self._fault_index)

    # ------------------------------------------------------------------ info
    @property
    def period(self) -> float:
        return self._period

    @property
    def effort_limits(self) -> np.ndarray:
        """(nu,) effort limits [N m] in actuation order."""
        return self._effort.copy()

    @property
    def tip_frame(self):
        return self._frame

    def R_WT_desired(self, context) -> np.ndarray:
        """The held orientation (3, 3) in this system's ``context``."""
        return context.get_discrete_state(self._R_index).get_value().reshape(3, 3).copy()

    # ---------------------------------------------------------------- update
    def _Initialize(self, context, discrete_state):
        if self._R_fixed is None:
            x = np.asarray(self._state_port.Eval(context), dtype=float)
            if np.all(np.isfinite(x)):
                self._plant.SetPositionsAndVelocities(self._plant_context, self._instance, x)
                R = self._frame.CalcPoseInWorld(self._plant_context).rotation().matrix()
                discrete_state.get_mutable_vector(self._R_index).SetFromVector(R.reshape(-1))
        # The desired inputs may come from systems whose own initialisation has
        # not happened yet in this context (Drake applies all initialisation
        # updates to the same pre-initialisation context), so the first torque
        # is gravity compensation; the periodic update at t = 0 replaces it.
        x = np.asarray(self._state_port.Eval(context), dtype=float)
        u = np.zeros(self._nv)
        if np.all(np.isfinite(x)):
            self._plant.SetPositionsAndVelocities(self._plant_context, self._instance, x)
            tau_g = self._plant.CalcGravityGeneralizedForces(self._plant_context)
            if np.all(np.isfinite(tau_g)):
                u = np.clip(self._B.T @ -tau_g, -self._effort, self._effort)
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(u)
        discrete_state.get_mutable_vector(self._fault_index).SetFromVector([0.0])

    def _Update(self, context, discrete_state):
        R_WD = discrete_state.get_vector(self._R_index).get_value()
        tau, fault = self.CalcGeneralizedForces(context, R_WD.reshape(3, 3))
        u = tau if self._B_identity else self._B.T @ tau
        u = np.minimum(np.maximum(u, self._neg_effort), self._effort)  # (np.clip, faster)
        if not all_finite(u):  # cannot happen after the guards; belt and braces
            u, fault = np.zeros(self._nv), True
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(u)
        discrete_state.get_mutable_vector(self._fault_index).SetAtIndex(0, float(fault))

    def CalcGeneralizedForces(self, context, R_WD):
        """Unsaturated generalized forces (nv,) [N m] and the fault flag."""
        x = self._state_port.Eval(context)
        if not all_finite(x):
            return np.zeros(self._nv), True
        plant, ctx = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(ctx, self._instance, x)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        if self._gravity_only:
            return -tau_g, False
        if self._stacked:
            desired = self._desired_port.Eval(context)
            if not all_finite(desired):
                return -tau_g, True
            p_d, v_d, a_d = desired[:3], desired[3:6], desired[6:]
        else:
            p_d = self._p_port.Eval(context)
            v_d = self._v_port.Eval(context)
            a_d = self._a_port.Eval(context)
            if not all_finite(p_d, v_d, a_d):
                return -tau_g, True
        if self._variable and not self._SetVariableGains(context):
            return -tau_g, True
        tau = self._ImpedanceLaw(x[self._nq:], tau_g, p_d, v_d, a_d, R_WD)
        if not all_finite(tau):
            return (-tau_g if all_finite(tau_g) else np.zeros(self._nv)), True
        return tau, False

    def _ImpedanceLaw(self, v, tau_g, p_d, v_d, a_d, R_WD):
        """eq. (8)-(12) at the state already set in the private plant context.

        Kinematics and dynamics (M, C v, X_WT, J, Jdot v) come from one update
        of that context (Drake caches the kinematics between the calls). The
        law is gathered into as few array operations as it takes:

        - ``F = Lambda (A_d + (M^-1 J^T)^T C v - Jdot v) - K e - D (V - V_d)``,
        - ``tau = -tau_g + J^T F - d_null (M v - J^T Lambda V)``
          ``= J^T (F + d_null Lambda V) - tau_g - d_null M v``,

        with, in the pose task, ``K = T K_T T^T`` and ``D = T D_T T^T`` where
        ``T = diag(R_WT, I)`` and ``K_T = diag(K_rot, K_trans)`` (the rotational
        gains are expressed in the tip frame): ``K e + D dV = T (K_T T^T e +
        D_T T^T dV)``.
        """
        plant, ctx, W = self._plant, self._plant_context, self._world
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        X_WT = self._frame.CalcPoseInWorld(ctx).GetAsMatrix34()         # [R_WT | p_WT]
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self._frame,
                                              self._p_TT, W, W)
        Jdot_v = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, self._frame,
                                                   self._p_TT, W, W).get_coeffs()
        if self._task != "pose":
            J, Jdot_v = J[3:], Jdot_v[3:]
        if self._use_kernel and _numba.ENABLED and _numba.ready():
            # The same arithmetic compiled (drake_flowfield._kernels, numba).
            try:
                tau = impedance_law(M, Cv, X_WT, J, Jdot_v, v, tau_g, p_d, v_d, a_d,
                                             R_WD, self._KD, self._null_damping,
                                             self._singular_damping)
            except Exception as err:     # a numba failure: numpy from now on
                _numba.disable(err)
            else:
                if all_finite(tau):
                    return tau
                # Not finite: the numpy code below decides (its eigen route
                # when the damped Cholesky fails; NaN again if M is not SPD).
        # M^-1 J^T by a Cholesky solve (LAPACK dposv; M is symmetric positive
        # definite for a physical arm); a failed factorisation gives NaN,
        # hence the fail-safe path of the caller.
        _, Minv_JT, info = _dposv(M, J.T, lower=1)
        if info != 0:
            return np.full(self._nv, np.nan)
        Lambda = damped_task_inertia(J @ Minv_JT, self._singular_damping)
        V = J @ v
        r = Cv @ Minv_JT - Jdot_v + self._null_damping * V
        ED = self._ED                                # (m, 2): [e, V - V_d]
        ED[:, 1] = V
        R_WT = X_WT[:, :3]
        if self._task == "pose":
            ED[:3, 0] = _matrix_rotation_vector(R_WT @ R_WD.T)
            ED[3:, 0] = X_WT[:, 3] - p_d
            ED[3:, 1] -= v_d
            r[3:] += a_d
        else:
            ED[:, 0] = X_WT[:, 3] - p_d
            ED[:, 1] -= v_d
            r += a_d
        if self._damping_ratio is not None:
            K = self._WorldStiffness(R_WT)
            F_fb = K @ ED[:, 0] + critical_damping(Lambda, K, self._damping_ratio) @ ED[:, 1]
        elif self._task == "pose":
            T = self._T
            T[:3, :3] = R_WT
            F_fb = T @ (self._KD @ (T.T @ ED).reshape(-1, order="F"))
        else:
            F_fb = self._KD @ ED.reshape(-1, order="F")
        F = Lambda @ r - F_fb
        return J.T @ F - tau_g - self._null_damping * (M @ v)

    def _SetVariableGains(self, context) -> bool:
        """Copy the K_trans, D_trans inputs into the gain matrix; False if not SPD."""
        K = self._Kin_port.Eval(context).reshape(3, 3)
        D = self._Din_port.Eval(context).reshape(3, 3)
        for G in (K, D):
            if not all_finite(G) or not np.allclose(G, G.T, rtol=1e-9, atol=1e-9):
                return False
            try:
                np.linalg.cholesky(G)
            except np.linalg.LinAlgError:
                return False
        m = self._ED.shape[0]
        self._KD[m - 3:, m - 3:m] = K
        self._KD[m - 3:, 2 * m - 3:] = D
        return True

    def _WorldStiffness(self, R_WT):
        """K (m, m) in the world frame: the rotational gains turned out of the tip frame.

        ``R_WT``: the tip orientation, a (3, 3) array.
        """
        if self._task != "pose":
            return self._K_trans
        Z = np.zeros((3, 3))
        return np.block([[R_WT @ self._K_rot @ R_WT.T, Z], [Z, self._K_trans]])

"""Inverse kinematics of an arm's tip frame: damped least squares, the pen-level postures.

:func:`SolveTipIK` on any plant; :func:`PenLevelIK` on a plant of its own,
with the orientation of the drawing postures (:data:`~drake_flowfield.robot.arm.R_WT_PEN_FORWARD`);
:func:`WamPenIK` the WAM's. Moved out of :mod:`drake_flowfield.robot.arm`,
which still gives these names.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from drake_flowfield import _validate
from drake_flowfield._validate import InputError
from drake_flowfield.robot.arm import (ARM7_DRAWING_POSTURE, ARM7_MODEL_URL, R_WT_PEN_FORWARD,
                                       WAM_DRAWING_POSTURE, WAM_MODEL_URL, WAM_TIP_FRAME,
                                       AddArm, TipIKError, _instance_velocity_indices,
                                       arm_limits)

__all__ = ["SolveTipIK", "PenLevelIK", "WamPenIK", "drawing_posture"]


def SolveTipIK(plant: MultibodyPlant, plant_context, tip_frame, p_WT, R_WT=None,
               q_guess=None, *, tol: float = 1e-6, max_iters: int = 200,
               damping: float = 1e-4, max_step: float = 0.3) -> np.ndarray:
    """Damped-least-squares inverse kinematics of one arm's tip frame.

    Newton steps ``dq = J^T (J J^T + damping^2 I)^-1 e`` on the plant's own
    kinematics (``CalcJacobianSpatialVelocity`` of T in W), each step scaled
    down to at most ``max_step`` [rad] per joint, then clamped to the position
    limits; joints held at a limit are dropped from the next step's Jacobian
    while the step would push them further out.

    Parameters
    ----------
    plant : MultibodyPlant
        Finalized. Only the joints of ``tip_frame``'s model instance move; they
        must all be 1-dof (nq == nv for the instance).
    plant_context : Context
        Used as scratch: on return its instance positions hold the solution
        (or the last iterate when a TipIKError is raised).
    tip_frame : Frame
        The tip frame T.
    p_WT : array_like, shape (3,)
        Target position of T's origin in W [m].
    R_WT : RotationMatrix or array_like, shape (3, 3), optional
        Target orientation of T in W (orthonormal to
        :data:`drake_flowfield._validate.ROTATION_TOLERANCE`, determinant +1);
        position only when omitted.
    q_guess : array_like, shape (n,), optional
        Start [rad] for the instance's joints; the context's by default.
    tol : float
        Convergence threshold on |p error| [m] and on the rotation error
        angle [rad], > 0.
    max_iters : int
        Maximum number of Newton steps, >= 1.

    Returns
    -------
    ndarray, shape (n,)
        The instance's joint positions q [rad], within the position limits.

    Raises
    ------
    InputError
        For malformed arguments.
    TipIKError
        If the target is not reached within ``max_iters`` steps (an
        InputError too).
    """
    if not plant.is_finalized():
        raise InputError("plant must be finalized")
    p_WT = _validate.vector(p_WT, "p_WT", 3)
    R_target = None if R_WT is None else _validate.rotation_matrix(
        R_WT.matrix() if isinstance(R_WT, RotationMatrix) else R_WT, "R_WT")
    tol = _validate.positive_finite(tol, "tol")
    max_iters = _validate.integer(max_iters, "max_iters", 1)
    instance = tip_frame.model_instance()
    n = plant.num_positions(instance)
    if n != plant.num_velocities(instance) or n == 0:
        raise InputError("tip_frame's model instance must have 1-dof joints only")
    limits = arm_limits(plant, instance)
    lower, upper = np.asarray(limits.q_lower), np.asarray(limits.q_upper)
    q = plant.GetPositions(plant_context, instance).copy() if q_guess is None else \
        _validate.vector(q_guess, "q_guess", n)
    q = np.clip(q, lower, upper)
    columns = _instance_velocity_indices(plant, instance)
    world = plant.world_frame()
    rows = slice(0, 6) if R_target is not None else slice(3, 6)

    err_p = err_r = np.inf
    for _ in range(max_iters + 1):
        plant.SetPositions(plant_context, instance, q)
        X_WT = plant.CalcRelativeTransform(plant_context, world, tip_frame)
        e_p = p_WT - X_WT.translation()
        err_p = np.linalg.norm(e_p)
        if R_target is not None:
            angle_axis = RotationMatrix(R_target @ X_WT.rotation().matrix().T).ToAngleAxis()
            e_r = angle_axis.angle() * angle_axis.axis()
            err_r = angle_axis.angle()
            e = np.concatenate([e_r, e_p])
        else:
            err_r = 0.0
            e = e_p
        if err_p < tol and err_r < tol:
            return q
        J = plant.CalcJacobianSpatialVelocity(
            plant_context, JacobianWrtVariable.kV, tip_frame, np.zeros(3), world,
            world)[rows][:, columns]
        free = np.ones(n, dtype=bool)
        for _ in range(n):
            Jf = J * free
            dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + damping**2 * np.eye(len(e)), e)
            blocked = ((q <= lower) & (dq < 0)) | ((q >= upper) & (dq > 0))
            if not np.any(blocked & free):
                break
            free &= ~blocked
        largest = np.max(np.abs(dq))
        if largest > max_step:
            dq *= max_step / largest
        q = np.clip(q + dq, lower, upper)
    raise TipIKError(
        f"SolveTipIK: {tip_frame.name()} did not reach p_WT={p_WT.tolist()} "
        f"within {max_iters} iterations (position error {err_p:.3g} m, "
        f"rotation error {err_r:.3g} rad, tol {tol:g})")


def drawing_posture(model, nq: int) -> np.ndarray:
    """The drawing posture (nq,) [rad] of the WAM or arm7 (``model`` their URL), else zeros."""
    if model == WAM_MODEL_URL:
        return np.array(WAM_DRAWING_POSTURE)
    if model == ARM7_MODEL_URL:
        return np.array(ARM7_DRAWING_POSTURE)
    return np.zeros(nq)


def PenLevelIK(p_WT, model=WAM_MODEL_URL, tip_frame: str = WAM_TIP_FRAME,
               q_guess=None) -> np.ndarray:
    """Joint angles (nq,) [rad] of any arm that put its tip T at ``p_WT`` [m], tip z along W's +x.

    :func:`SolveTipIK` on a plant of its own holding ``model`` (URL or path),
    with the orientation of the drawing postures (``R_WT_PEN_FORWARD``), from
    ``q_guess`` (default :func:`drawing_posture`). InputError for a tip frame
    the model lacks; TipIKError where the target is not reached.
    """
    plant = MultibodyPlant(0.0)
    instance = AddArm(plant, model)
    plant.Finalize()
    if not plant.HasFrameNamed(tip_frame, instance):
        raise InputError(f"tip_frame: the model has no frame named {tip_frame!r}")
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName(tip_frame, instance)
    guess = drawing_posture(model, plant.num_positions(instance)) if q_guess is None else q_guess
    return SolveTipIK(plant, context, frame, np.asarray(p_WT, float), R_WT_PEN_FORWARD,
                      q_guess=guess)


def WamPenIK(p_WT, q_guess=None) -> np.ndarray:
    """Joint angles (7,) [rad] that put the WAM's pen tip at ``p_WT`` [m], pen level.

    :func:`PenLevelIK` of the WAM: the pen pointing forward
    (``R_WT_PEN_FORWARD``), from ``q_guess`` (default the drawing posture).
    """
    return PenLevelIK(p_WT, q_guess=q_guess)

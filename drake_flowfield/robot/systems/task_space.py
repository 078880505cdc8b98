"""The task space of an arm's tip: its error, its inertia and damping, the arm's actuation.

The formulas are the control law's own (:mod:`drake_flowfield.robot._law_kernel`),
validated at the boundary for callers outside the controller; the checks of a
plant that :class:`~drake_flowfield.robot.systems.ImpedanceController` can drive.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield import _validate
from drake_flowfield.robot import _law_kernel

__all__ = ["arm_actuation", "arm_dimensions", "critical_damping", "damped_task_inertia",
           "rotation_error"]


def rotation_error(R_WT, R_WD) -> np.ndarray:
    """Rotation vector of ``R_WT R_WD^T`` (from desired D to actual T), world frame.

    Parameters
    ----------
    R_WT, R_WD : array, shape (3, 3)
        Actual and desired orientations in the world frame (rotation
        matrices, :func:`drake_flowfield._validate.rotation_matrix`).

    Returns
    -------
    ndarray, shape (3,)
        Axis times angle [rad] in the world frame, angle in [0, pi]
        (:func:`drake_flowfield.robot._law_kernel.rotation_vector`, the
        control law's own).

    Raises
    ------
    InputError
        If either is not a (3, 3) rotation matrix.
    """
    R = _validate.rotation_matrix(R_WT, "R_WT") @ _validate.rotation_matrix(R_WD, "R_WD").T
    return _law_kernel.call("rotation_vector", np.ascontiguousarray(R))


def damped_task_inertia(Lambda_inv, damping: float) -> np.ndarray:
    """Lambda (m, m) from ``Lambda_inv = J M^-1 J^T`` (m, m), damped by ``damping`` >= 0.

    The control law's own formula: see
    :func:`drake_flowfield.robot._law_kernel.damped_task_inertia`.

    Raises
    ------
    InputError
        If ``Lambda_inv`` is not a finite square matrix, or ``damping`` not a
        finite number >= 0.
    """
    return _law_kernel.call("damped_task_inertia",
                            _validate.square_matrix(Lambda_inv, "Lambda_inv"),
                            _validate.nonnegative_finite(damping, "damping"))


def critical_damping(Lambda, K, zeta: float) -> np.ndarray:
    """Damping (m, m) giving every mode of ``Lambda e'' + D e' + K e = 0`` the ratio ``zeta``.

    ``Lambda`` and ``K`` are (m, m); the control law's own formula: see
    :func:`drake_flowfield.robot._law_kernel.critical_damping`.

    Raises
    ------
    InputError
        If ``Lambda`` or ``K`` is not a finite square matrix, their sizes
        differ, or ``zeta`` is not a finite number >= 0.
    """
    Lambda = _validate.square_matrix(Lambda, "Lambda")
    K = _validate.square_matrix(K, "K", Lambda.shape[0])
    return _law_kernel.call("critical_damping", Lambda, K,
                            _validate.nonnegative_finite(zeta, "zeta"))


def arm_dimensions(plant, instance, task: str) -> tuple[int, int]:
    """(nq, nv) of the arm; InputError unless it is the plant's only moving instance."""
    if not plant.is_finalized():
        raise _validate.InputError("plant: must be finalized")
    nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
    if plant.num_velocities() != nv:
        raise _validate.InputError(
            f"plant: only the arm instance may have degrees of freedom (the plant has "
            f"{plant.num_velocities()} velocities, the instance {nv})")
    if nv < 3:
        raise _validate.InputError(f"instance: the arm needs at least 3 joints, has {nv}")
    if task == "pose" and nv < 6:
        raise _validate.InputError(f"task: 'pose' needs nv >= 6, the arm has nv = {nv}; "
                                   "use task='position'")
    return nq, nv


def arm_actuation(plant, instance, effort_limits) -> tuple[np.ndarray, np.ndarray]:
    """B (nv, nu), the instance's columns of the actuation matrix, and the effort limits (nu,)."""
    nv = plant.num_velocities(instance)
    actuators = sorted(plant.GetJointActuatorIndices(instance), key=int)
    if len(actuators) != nv:
        raise _validate.InputError(
            f"instance: needs one actuator per joint ({nv}), has {len(actuators)}")
    cols = [plant.get_joint_actuator(a).input_start() for a in actuators]
    B = plant.MakeActuationMatrix()[:, cols]
    if not np.allclose(np.abs(B).sum(axis=0), 1.0) or np.linalg.matrix_rank(B) != nv:
        raise _validate.InputError("instance: the actuators must drive distinct single-dof joints")
    if effort_limits is None:
        limits = np.array([plant.get_joint_actuator(a).effort_limit() for a in actuators])
    else:
        limits = np.asarray(effort_limits, dtype=float).reshape(-1)
        if limits.shape != (nv,):
            raise _validate.InputError(
                f"effort_limits: expected shape ({nv},), got {limits.shape}")
    if np.any(np.isnan(limits)) or np.any(limits <= 0):
        raise _validate.InputError(f"effort_limits: must be > 0 (inf for none), got {limits}")
    return B, limits

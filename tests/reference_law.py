"""The impedance law written out slowly and plainly, for tests only (docs/method.md, section 6).

Independent of :mod:`drake_flowfield.robot._law_kernel`: explicit inverses,
eigendecompositions, scipy's matrix square root and scipy's rotation vector,
the law in the textbook form of eq. (8)-(12) (the null-space projector and
the dynamically consistent inverse written out). Equal to the kernel to
rounding; far slower.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag, sqrtm
from scipy.spatial.transform import Rotation


def rotation_vector(R):
    """Axis times angle (3,) [rad] of a rotation matrix (3, 3), angle in [0, pi]."""
    return Rotation.from_matrix(R).as_rotvec()


def damped_task_inertia(Lambda_inv, damping):
    """s U diag(e / (e^2 + damping^2)) U^T s for S = s Lambda_inv s = U diag(e) U^T."""
    s = np.diag(1.0 / np.sqrt(np.maximum(np.diag(Lambda_inv), 1e-300)))
    e, U = np.linalg.eigh(s @ Lambda_inv @ s)
    inv_e = np.array([ek / (ek * ek + damping * damping) if ek > 0 else 0.0 for ek in e])
    return s @ U @ np.diag(inv_e) @ U.T @ s


def critical_damping(Lam, K, zeta):
    """2 zeta Lambda^1/2 (Lambda^-1/2 K Lambda^-1/2)^1/2 Lambda^1/2."""
    L_half = np.real(sqrtm(Lam))
    L_mhalf = np.linalg.inv(L_half)
    return 2.0 * zeta * L_half @ np.real(sqrtm(L_mhalf @ K @ L_mhalf)) @ L_half


def impedance_law(M, Cv, X34, J, Jdot_v, v, tau_g, p_d, v_d, a_d, R_WD, KD, null_damping,
                  singular_damping, damping_ratio=0.0):
    """tau (nv,): the arguments of :func:`drake_flowfield.robot._law_kernel.impedance_law`."""
    m, nv = J.shape
    pose = m == 6
    R_WT, p_WT = X34[:, :3], X34[:, 3]
    Minv = np.linalg.inv(M)
    Lam = damped_task_inertia(J @ Minv @ J.T, singular_damping)
    T = block_diag(R_WT, np.eye(3)) if pose else np.eye(3)
    K = T @ KD[:, :m] @ T.T
    D = T @ KD[:, m:] @ T.T
    if damping_ratio > 0.0:
        D = critical_damping(Lam, K, damping_ratio)
    if pose:
        e = np.concatenate([rotation_vector(R_WT @ R_WD.T), p_WT - p_d])
        V_d, A_d = np.concatenate([np.zeros(3), v_d]), np.concatenate([np.zeros(3), a_d])
    else:
        e, V_d, A_d = p_WT - p_d, v_d, a_d
    V = J @ v
    F = Lam @ (A_d + J @ Minv @ Cv - Jdot_v) - K @ e - D @ (V - V_d)
    Jbar = Minv @ J.T @ Lam                                    # dynamically consistent inverse
    null_projector = np.eye(nv) - J.T @ Jbar.T
    return -tau_g + J.T @ F - null_damping * null_projector @ (M @ v)


def sampled_damping(D, Lambda_inv, period):
    """(D^-1 + period Lambda_inv)^-1: the damping in series with one held period's admittance."""
    if period <= 0.0:
        return D
    return np.linalg.inv(np.linalg.inv(D) + period * Lambda_inv)


def impedance_terms(M, Cv, X34, J, Jdot_v, v, p_d, v_d, a_d, R_WD, KD, null_damping,
                    singular_damping, damping_ratio, activation, free_damping, free_friction,
                    friction_speed, period):
    """(driving, dissipative) (2, nv): the arguments of
    :func:`drake_flowfield.robot._law_kernel.impedance_terms`, written out."""
    m, nv = J.shape
    pose = m == 6
    R_WT, p_WT = X34[:, :3], X34[:, 3]
    Minv = np.linalg.inv(M)
    Lambda_inv = J @ Minv @ J.T
    Lam = damped_task_inertia(Lambda_inv, singular_damping)
    T = block_diag(R_WT, np.eye(3)) if pose else np.eye(3)
    a = float(np.clip(activation, 0.0, 1.0))
    translational = np.zeros((m, m), dtype=bool)        # the rows and columns scheduled by a
    translational[m - 3:, :] = translational[:, m - 3:] = True
    K = np.where(translational, a, 1.0) * (T @ KD[:, :m] @ T.T)
    if damping_ratio > 0.0:
        D = critical_damping(Lam, K, damping_ratio)
    else:
        D = np.where(translational, a, 1.0) * (T @ KD[:, m:] @ T.T)
    if pose:
        e = np.concatenate([rotation_vector(R_WT @ R_WD.T), p_WT - p_d])
        V_d, A_d = np.concatenate([np.zeros(3), v_d]), np.concatenate([np.zeros(3), a_d])
    else:
        e, V_d, A_d = p_WT - p_d, v_d, a_d
    V = J @ v
    s = np.linalg.norm((V - V_d)[m - 3:])
    friction = free_friction * np.tanh(s / friction_speed) / s if s > 0 else \
        free_friction / friction_speed
    D = D + (1.0 - a) * (free_damping + friction) * np.diag([0.0] * (m - 3) + [1.0] * 3)
    D = sampled_damping(D, Lambda_inv, period)
    Jbar = Minv @ J.T @ Lam
    null_projector = np.eye(nv) - J.T @ Jbar.T
    drive = J.T @ (Lam @ (A_d + J @ Minv @ Cv - Jdot_v) - K @ e + D @ V_d)
    dissipative = -J.T @ D @ V - null_damping * null_projector @ (M @ v)
    return np.array([drive, dissipative])

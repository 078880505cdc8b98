"""The impedance law's arithmetic after Drake's dynamics calls, compiled by numba.

The formulas of :meth:`drake_flowfield.robot.systems.impedance.ImpedanceController`'s
law (constant or variable gains, pose or position task, ``singular_damping >
0``), in loops that numba compiles; see :mod:`drake_flowfield._numba` for when
the compiled version runs. No Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import register_warmup

__all__ = ["impedance_law"]


@_jit
def _cholesky_solve(A, B):
    """X with A X = B for symmetric positive definite A (n, n), B (n, m); NaN if A is not."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return np.full(B.shape, np.nan)
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    X = B.copy()
    m = B.shape[1]
    for c in range(m):
        for i in range(n):               # L y = b
            s = X[i, c]
            for k in range(i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):   # L^T x = y
            s = X[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


@_jit
def _rotation_vector(R):
    """Rotation vector (3,) of a rotation matrix: Shepperd's quaternion, angle in [0, pi]."""
    r00, r01, r02 = R[0, 0], R[0, 1], R[0, 2]
    r10, r11, r12 = R[1, 0], R[1, 1], R[1, 2]
    r20, r21, r22 = R[2, 0], R[2, 1], R[2, 2]
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        t = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        w, x, y, z = 0.25 * t, (r21 - r12) / t, (r02 - r20) / t, (r10 - r01) / t
    elif r00 >= r11 and r00 >= r22:
        t = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        w, x, y, z = (r21 - r12) / t, 0.25 * t, (r01 + r10) / t, (r02 + r20) / t
    elif r11 >= r22:
        t = 2.0 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        w, x, y, z = (r02 - r20) / t, (r01 + r10) / t, 0.25 * t, (r12 + r21) / t
    else:
        t = 2.0 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        w, x, y, z = (r10 - r01) / t, (r02 + r20) / t, (r12 + r21) / t, 0.25 * t
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    out = np.empty(3)
    if s < 1e-12:
        out[0], out[1], out[2] = 2.0 * x, 2.0 * y, 2.0 * z
    else:
        k = 2.0 * math.atan2(s, w) / s
        out[0], out[1], out[2] = k * x, k * y, k * z
    return out


@_jit
def _gains_times(KD, e, dV):
    """[K D] @ [e; dV] for KD (m, 2m)."""
    m = e.shape[0]
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += KD[i, j] * e[j] + KD[i, m + j] * dV[j]
        out[i] = acc
    return out


@_jit
def impedance_law(M, Cv, X34, J, Jdot_v, v, tau_g, p_d, v_d, a_d, R_WD, KD, null_damping,
                  singular_damping):
    """tau (nv,) of eq. (8)-(12), as ImpedanceController._ImpedanceLaw computes it.

    ``J`` and ``Jdot_v`` have 6 rows (pose task: angular, then translational)
    or 3 (position task); ``X34`` is ``[R_WT | p_WT]`` (3, 4); ``KD`` the
    controller's ``[K_T D_T]`` (m, 2m); ``singular_damping > 0``. NaN if M is
    not positive definite.
    """
    J = np.ascontiguousarray(J)
    M = np.ascontiguousarray(M)
    m, nv = J.shape
    JT = np.ascontiguousarray(J.T)
    Minv_JT = _cholesky_solve(M, JT)                              # (nv, m)
    Linv = J @ Minv_JT                                            # J M^-1 J^T
    # damped_task_inertia: S = s Linv s, Lambda = s (S^2 + damping^2 I)^-1 S s.
    s = np.empty(m)
    for i in range(m):
        s[i] = 1.0 / math.sqrt(max(Linv[i, i], 1e-300))
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            S[i, j] = Linv[i, j] * s[i] * s[j]
    S2 = S @ S
    for i in range(m):
        S2[i, i] += singular_damping * singular_damping
    Lam = _cholesky_solve(S2, S)
    for i in range(m):
        for j in range(m):
            Lam[i, j] *= s[i] * s[j]
    V = J @ v
    r = Cv @ Minv_JT - Jdot_v + null_damping * V
    e = np.empty(m)
    dV = V.copy()
    R_WT = np.ascontiguousarray(X34[:, :3])
    if m == 6:
        R_err = np.zeros((3, 3))                                  # R_WT R_WD^T
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    R_err[i, j] += R_WT[i, k] * R_WD[j, k]
        e[:3] = _rotation_vector(R_err)
        for i in range(3):
            e[3 + i] = X34[i, 3] - p_d[i]
            dV[3 + i] -= v_d[i]
            r[3 + i] += a_d[i]
        # K e + D dV = T (K_T T^T e + D_T T^T dV), T = diag(R_WT, I).
        eT = e.copy()
        dT = dV.copy()
        for i in range(3):
            eT[i] = R_WT[0, i] * e[0] + R_WT[1, i] * e[1] + R_WT[2, i] * e[2]
            dT[i] = R_WT[0, i] * dV[0] + R_WT[1, i] * dV[1] + R_WT[2, i] * dV[2]
        y = _gains_times(KD, eT, dT)
        F_fb = y.copy()
        for i in range(3):
            F_fb[i] = R_WT[i, 0] * y[0] + R_WT[i, 1] * y[1] + R_WT[i, 2] * y[2]
    else:
        for i in range(3):
            e[i] = X34[i, 3] - p_d[i]
            dV[i] -= v_d[i]
            r[i] += a_d[i]
        F_fb = _gains_times(KD, e, dV)
    F = Lam @ r - F_fb
    return JT @ F - tau_g - null_damping * (M @ v)


@register_warmup
def _warmup():
    """Call the kernel once on small arrays laid out as its callers pass them.

    Drake returns M, J and the pose column-major; the position task passes
    the last 3 rows of J (not contiguous); the held orientation is read-only.
    """
    z = np.zeros
    nv = 7
    R = np.eye(3)
    R.setflags(write=False)
    J6 = np.asfortranarray(np.ones((6, nv)))
    for J in (J6, J6[3:]):
        m = J.shape[0]
        impedance_law(np.asfortranarray(np.eye(nv)), z(nv), np.asfortranarray(z((3, 4))),
                      J, z(m), z(nv), z(nv), z(3), z(3), z(3), R,
                      z((m, 2 * m)), 1.0, 1e-3)

"""Optional compiled kernels for the control loop (numba): the field at one point, the impedance law.

A control step makes about 40 small numpy calls; in the loop, with the plant's
work in between evicting the caches, each costs about 2 us, so the arithmetic
is most of the step. With numba installed (``pip install
"drake_flowfield[fast]"``) these two kernels replace those calls:

- :func:`field_point`: :meth:`FlowField.velocity_acceleration_weights`
  (all three weighting schemes);
- :func:`impedance_law`: the arithmetic of
  :meth:`ImpedanceController._ImpedanceLaw` after Drake's dynamics calls
  (constant or variable gains, pose or position task, ``singular_damping >
  0``; the ``damping_ratio`` variant stays in numpy).

Each computes the same formulas as the numpy code it replaces, which stays the
reference: ``tests/test_kernels.py`` compares the two to rounding. They are
used when numba imports and the environment does not set
``DRAKE_FLOWFIELD_NUMBA=0``; :data:`ENABLED` says which (tests switch it).
The first call in a process compiles them (a few seconds, then cached on
disk). Any failure of numba (import, compile, call) only warns: the callers
go on with numpy. A law that is not finite from the kernel (the damped
Cholesky fails for a tiny ``singular_damping`` near a singularity) is
recomputed by the numpy code, which then takes its eigen route. No Drake
import.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

try:  # optional dependency
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None
except Exception as err:  # pragma: no cover - a broken install must not break the package
    warnings.warn(f"numba failed to import ({err}); the control loop uses numpy",
                  RuntimeWarning, stacklevel=2)
    numba = None

__all__ = ["AVAILABLE", "ENABLED", "disable", "field_point", "impedance_law", "ready"]

#: numba is importable.
AVAILABLE = numba is not None
#: The kernels are used (numba importable and not switched off).
ENABLED = AVAILABLE and os.environ.get("DRAKE_FLOWFIELD_NUMBA", "1") != "0"
_READY = None   # None: not tried yet; then True, or False if compiling failed

#: Weighting scheme codes of :func:`field_point`.
SCHEMES = {"independent": 0, "gmm": 1, "gated": 2}


def _jit(fn):
    if not AVAILABLE:
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except Exception:  # pragma: no cover - e.g. no writable cache folder: compile per process
        return numba.njit(nogil=True)(fn)


def disable(err) -> None:
    """Switch the kernels off after a failure at run time, with a RuntimeWarning."""
    global ENABLED
    ENABLED = False
    warnings.warn(f"numba kernel failed ({type(err).__name__}: {err}); the control loop uses "
                  "numpy from now on", RuntimeWarning, stacklevel=3)


@_jit
def field_point(x, xd_in, along_own, means, P_cat, Pmu, A_cat, b_flat, inv_c, half_logdet,
                a2, span, scheme):
    """v (d,), a (d,), h (K,) at x: the formulas of FlowField's stacked evaluation.

    ``x`` (d,), ``xd_in`` (d,) the velocity to differentiate along (ignored if
    ``along_own``); the rest are the field's caches (``_P_cat`` (d, K d),
    ``_Pmu`` (K, d), ``_A_cat`` (d, K d), ``_b_flat`` (K d,), ``_inv_c``,
    ``_half_logdet`` (K,), the gate's ``a2`` and ``span``) and the scheme code.
    """
    K, d = means.shape
    Pd = np.empty((K, d))
    f = np.empty((K, d))
    r2 = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(d):
            p = -Pmu[k, i]
            q = b_flat[k * d + i]
            for j in range(d):
                p += x[j] * P_cat[j, k * d + i]
                q += x[j] * A_cat[j, k * d + i]
            Pd[k, i] = p
            f[k, i] = q
            acc += (x[i] - means[k, i]) * p
        r2[k] = acc
    h = np.empty(K)
    hg = np.empty(K)
    one_minus = np.empty(K)
    ds_dr2 = np.empty(K)
    g = 1.0
    if scheme == 0:
        for k in range(K):
            h[k] = math.exp(-0.5 * r2[k] * inv_c[k])
    else:
        top = -np.inf
        for k in range(K):
            hg[k] = -0.5 * r2[k] - half_logdet[k]
            if hg[k] > top:
                top = hg[k]
        total = 0.0
        for k in range(K):
            hg[k] = math.exp(hg[k] - top)
            total += hg[k]
        for k in range(K):
            hg[k] /= total
        if scheme == 2:
            prod = 1.0
            for k in range(K):
                u = min(max((r2[k] - a2) / span, 0.0), 1.0)
                one_minus[k] = u * u * u * (u * (6.0 * u - 15.0) + 10.0)
                ds_dr2[k] = -30.0 * u * u * (u - 1.0) * (u - 1.0) / span
                prod *= one_minus[k]
            g = 1.0 - prod
        for k in range(K):
            h[k] = hg[k] * g
    v = np.zeros(d)
    for k in range(K):
        for i in range(d):
            v[i] += h[k] * f[k, i]
    xd = v if along_own else xd_in
    dr2 = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(d):
            acc += Pd[k, i] * xd[i]
        dr2[k] = 2.0 * acc
    dh = np.empty(K)
    if scheme == 0:
        for k in range(K):
            dh[k] = -0.5 * h[k] * dr2[k] * inv_c[k]
    else:
        mean_dlogp = 0.0
        for k in range(K):
            mean_dlogp += hg[k] * (-0.5 * dr2[k])
        if scheme == 1:
            for k in range(K):
                dh[k] = hg[k] * (-0.5 * dr2[k] - mean_dlogp)
        else:
            dg = 0.0
            for k in range(K):
                others = 1.0
                for j in range(K):
                    if j != k:
                        others *= one_minus[j]
                dg += ds_dr2[k] * dr2[k] * others
            for k in range(K):
                dh[k] = hg[k] * (-0.5 * dr2[k] - mean_dlogp) * g + hg[k] * dg
    a = np.zeros(d)
    for k in range(K):
        for i in range(d):
            Axd = 0.0
            for j in range(d):
                Axd += xd[j] * A_cat[j, k * d + i]
            a[i] += dh[k] * f[k, i] + h[k] * Axd
    return v, a, h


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


def ready() -> bool:
    """True once the kernels have compiled (the first call compiles them).

    If compiling fails (an unsupported numba), :data:`ENABLED` is switched
    off with a RuntimeWarning and the callers keep the numpy path, so a
    control loop never stops on it.
    """
    global _READY, ENABLED
    if _READY is None:
        try:
            _compile()
            _READY = True
        except Exception as err:  # pragma: no cover - depends on the installed numba
            _READY = False
            ENABLED = False
            warnings.warn(f"numba kernels failed to compile ({type(err).__name__}: {err}); "
                          "the control loop uses numpy", RuntimeWarning, stacklevel=2)
    return _READY


def _compile():
    """Call both kernels once on small arrays laid out as their callers pass them."""
    def readonly(a):      # the learned arrays and Drake's state views are read-only
        a.setflags(write=False)
        return a

    K, d = 2, 3
    z = np.zeros
    for scheme in (0, 1, 2):
        field_point(z(d), z(d), True, readonly(z((K, d))), z((d, K * d)), z((K, d)),
                    z((d, K * d)), z(K * d), np.ones(K), z(K), 9.0, 16.0, scheme)
    nv = 7
    # Drake returns M, J and the pose column-major; the position task passes
    # the last 3 rows of J (not contiguous).
    J6 = np.asfortranarray(np.ones((6, nv)))
    for J in (J6, J6[3:]):
        m = J.shape[0]
        impedance_law(np.asfortranarray(np.eye(nv)), z(nv), np.asfortranarray(z((3, 4))),
                      J, z(m), z(nv), z(nv), z(3), z(3), z(3), readonly(np.eye(3)),
                      z((m, 2 * m)), 1.0, 1e-3)

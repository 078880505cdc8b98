"""The impedance law's arithmetic after Drake's dynamics calls, written once.

Everything :class:`drake_flowfield.robot.systems.ImpedanceController` computes
from M, C v, X_WT, J and Jdot v (docs/method.md, section 6): the damped task
inertia, the rotation vector of the orientation error, the feedback with
constant or critical damping, the gains scheduled by the field's activation,
the damping a sample-and-hold can apply, the null-space damping, and the
energy tank's gate (docs/method.md, section 11). The functions are plain
Python loops that numba compiles (:mod:`drake_flowfield._numba`);
:func:`call` runs the compiled version, or, where numba is switched off or
fails, the same functions' pure-Python ``py_func`` (one RuntimeWarning on a
failure of numba itself). No Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import register_warmup
from drake_flowfield.robot._small_linalg import cholesky_solve as _cholesky_solve
from drake_flowfield.robot._small_linalg import dot as _dot
from drake_flowfield.robot._small_linalg import lu_solve as _lu_solve
from drake_flowfield.robot._small_linalg import matmul as _mm
from drake_flowfield.robot._small_linalg import matvec as _mv
# The C2 step (the tank's gate here; flow_source's drag imports it from here too).
from drake_flowfield._smoothstep import smoothstep as _smoothstep

__all__ = ["actuate", "call", "controller_update", "critical_damping", "damped_task_inertia",
           "impedance_terms", "rotation_vector", "sampled_damping", "tank_gate"]


@_jit
def rotation_vector(R):
    """Rotation vector (3,) [rad] of a rotation matrix R (3, 3), angle in [0, pi].

    The unit quaternion by Shepperd's method (from the largest of its four
    components, stable at every angle), then axis times angle.
    """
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
        out[0], out[1], out[2] = 2.0 * x, 2.0 * y, 2.0 * z       # small-angle limit
    else:
        k = 2.0 * math.atan2(s, w) / s
        out[0], out[1], out[2] = k * x, k * y, k * z
    return out


@_jit
def _eigen_function(U, f):
    """U diag(f) U^T (n, n) for U (n, n), f (n,)."""
    n = U.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += U[i, k] * f[k] * U[j, k]
            out[i, j] = acc
    return out


@_jit
def _symmetric_eigh(A):
    """Eigenvalues (n,) and eigenvectors (n, n) of the symmetric part of A."""
    return np.linalg.eigh(0.5 * (A + A.T))


@_jit
def _eigen_damped_inverse(S, damping):
    """(S^2 + damping^2 I)^-1 S by S's eigenvalues e: e / (e^2 + damping^2), 0 where e <= 0."""
    if not np.all(np.isfinite(S)):
        return np.full(S.shape, np.nan)
    e, U = _symmetric_eigh(S)
    inv_e = np.zeros(e.shape[0])
    for k in range(e.shape[0]):
        if e[k] > 0.0:
            inv_e[k] = e[k] / (e[k] * e[k] + damping * damping)
    return _eigen_function(U, inv_e)


@_jit
def damped_task_inertia(Linv, damping):
    """Lambda (m, m) = (J M^-1 J^T)^-1 with a damped inverse that stays bounded at singularities.

    The matrix is first scaled to unit diagonal (``S = s Linv s`` with
    ``s = diag(Linv)^-1/2``), which makes the damping independent of the
    units of the rows (rad vs m). Each eigenvalue ``e`` of S is inverted as
    ``e / (e^2 + damping^2)``: ``1 / e`` to a relative error below
    ``(damping / e)^2`` away from singularities, and smoothly to zero along a
    singular direction (no inertia, hence no force, commanded there).
    ``(S^2 + damping^2 I)^-1 S`` has that spectrum; it is computed by one
    Cholesky solve, or, for ``damping = 0`` or where that solve fails, from
    the eigendecomposition of S (1 / e, and zero along exactly singular
    directions).

    Parameters
    ----------
    Linv : array, shape (m, m)
        ``J M^-1 J^T``, symmetric positive semi-definite.
    damping : float
        Damping of the normalised eigenvalues (>= 0).

    Returns
    -------
    ndarray, shape (m, m)
        The (damped) task-space inertia Lambda.
    """
    m = Linv.shape[0]
    s = np.empty(m)
    for i in range(m):
        s[i] = 1.0 / math.sqrt(max(Linv[i, i], 1e-300))
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            S[i, j] = Linv[i, j] * s[i] * s[j]
    Lam = np.full((m, m), np.nan)
    if damping > 0.0:
        S2 = _mm(S, S)
        for i in range(m):
            S2[i, i] += damping * damping
        Lam = _cholesky_solve(S2, S)
    if math.isnan(Lam[0, 0]):
        Lam = _eigen_damped_inverse(S, damping)
    for i in range(m):
        for j in range(m):
            Lam[i, j] *= s[i] * s[j]
    return Lam


@_jit
def critical_damping(Lam, K, zeta):
    """Damping (m, m) that gives every mode of ``Lambda e'' + D e' + K e = 0`` the ratio ``zeta``.

    ``D = 2 zeta Lambda^1/2 (Lambda^-1/2 K Lambda^-1/2)^1/2 Lambda^1/2`` (the
    generalised critical damping); for scalars ``D = 2 zeta sqrt(K Lambda)``.
    Symmetric positive semi-definite; it goes to zero along a direction in
    which the (damped) task inertia vanishes.

    Parameters
    ----------
    Lam : array, shape (m, m)
        Task-space inertia, symmetric positive semi-definite.
    K : array, shape (m, m)
        Stiffness, symmetric positive definite.
    zeta : float
        Damping ratio [-].
    """
    w, U = _symmetric_eigh(Lam)
    floor = 1e-12 * max(np.max(w), 1e-300)
    root = np.empty(w.shape[0])
    for k in range(w.shape[0]):
        root[k] = math.sqrt(max(w[k], floor))
    L_half = _eigen_function(U, root)
    L_mhalf = _eigen_function(U, 1.0 / root)
    wk, V = _symmetric_eigh(_mm(_mm(L_mhalf, K), L_mhalf))
    for k in range(wk.shape[0]):
        wk[k] = math.sqrt(max(wk[k], 0.0))
    D = 2.0 * zeta * _mm(_mm(L_half, _eigen_function(V, wk)), L_half)
    return 0.5 * (D + D.T)


@_jit
def _world_gains(KD, R_WT):
    """K, D (m, m) in the world frame from ``[K_T D_T]``: ``T K_T T^T`` with T = diag(R_WT, I)."""
    m = KD.shape[0]
    K = np.ascontiguousarray(KD[:, :m]).copy()
    D = np.ascontiguousarray(KD[:, m:]).copy()
    if m == 6:
        T = np.eye(6)
        T[:3, :3] = R_WT
        TT = np.ascontiguousarray(T.T)
        K = _mm(_mm(T, K), TT)
        D = _mm(_mm(T, D), TT)
    return K, D


@_jit
def sampled_damping(D, Linv, period):
    """The damping (m, m) a sample-and-hold of ``period`` can apply without overshoot.

    ``D_h = (I + h D Linv)^-1 D = (D^-1 + h Linv)^-1`` for ``h = period``: the
    damping D in series with the arm's one-step admittance ``h Linv`` (``Linv =
    J M^-1 J^T``). Held for one period from the velocity V, D_h changes the
    task velocity by ``-(I + h Linv D)^-1 h Linv D V``, the implicit Euler step
    of ``Lambda Vdot = -D V``: every mode decays by ``1 / (1 + h d / lambda)``
    in (0, 1], never overshooting zero. The explicit step of D itself scales
    a mode by ``1 - h d / lambda``, which flips its sign every period once
    ``h d / lambda > 1`` (light directions of the wrist) and diverges beyond 2.
    ``D_h`` is symmetric, positive semi-definite, at most D and at most
    ``Lambda / h``; ``period = 0`` returns D.
    """
    m = D.shape[0]
    if period <= 0.0:
        return D.copy()
    A = period * _mm(D, Linv)
    for i in range(m):
        A[i, i] += 1.0
    Dh = _lu_solve(A, D)
    return 0.5 * (Dh + Dh.T)


@_jit
def impedance_terms(M, Cv, X34, J, Jdot_v, v, p_d, v_d, a_d, R_WD, KD, null_damping,
                    singular_damping, damping_ratio, activation, free_damping, free_friction,
                    friction_speed, period):
    """The law's driving and dissipative generalized forces, (2, nv) [N m].

    Row 0 is ``J^T (Lambda (a_d + (M^-1 J^T)^T C v - Jdot v) - K e + D V_d)``,
    row 1 ``-J^T D V - d_null (M v - J^T Lambda V)`` (the damping and the
    null-space damping, ``v^T row1 <= 0``); ``row0 + row1 - tau_g`` is the
    law's tau (:func:`controller_update` gates row 0 by the tank). The error is
    ``e = [rotation_vector(R_WT R_WD^T); p_WT - p_d]``, ``V = J v``, ``V_d = [0;
    v_d]``; in the pose task ``K = T K_T T^T``, ``D = T D_T T^T`` with ``T =
    diag(R_WT, I)`` (the rotational gains are in the tip frame). The gains are first scheduled by the field's
    ``activation`` a in [0, 1] (docs/method.md, section 11): the translational
    stiffness becomes ``a K_t`` and the translational damping
    ``a D_t + (1 - a) (d_free + f_free tanh(s / v_f) / s) I`` with
    ``s = |v_WT - v_d|`` (``d_free`` [N s/m], a friction of at most ``f_free``
    [N] that is a damping ``f_free / v_f`` at rest); with ``damping_ratio > 0``
    ``D_t`` is :func:`critical_damping` of the scheduled K. Then the whole
    damping D (rotational rows too) becomes :func:`sampled_damping` (D, J M^-1
    J^T, ``period``). ``activation = 1`` and ``period = 0`` give the law of
    eq. (8)-(12) unchanged.

    M (nv, nv), Cv (nv,) ``C(q, v) v``; X34 (3, 4) ``[R_WT | p_WT]``; J, Jdot_v
    (m, nv), (m,) the tip's Jacobian and bias acceleration (kV, world frame: 6
    rows, angular first, in the pose task, 3 in the position task); v (nv,);
    p_d, v_d, a_d (3,) the desired tip motion; R_WD (3, 3); KD (m, 2m) ``[K_T
    D_T]``. Returns NaN (2, nv) if M is not positive definite.
    """
    J = np.ascontiguousarray(J)
    M = np.ascontiguousarray(M)
    m, nv = J.shape
    t0 = m - 3                                                    # first translational row
    JT = np.ascontiguousarray(J.T)
    Minv_JT = _cholesky_solve(M, JT)                              # (nv, m)
    if math.isnan(Minv_JT[0, 0]):
        return np.full((2, nv), np.nan)
    Linv = _mm(J, Minv_JT)
    Lam = damped_task_inertia(Linv, singular_damping)
    V = _mv(J, v)
    r = _mv(Minv_JT.T, Cv) - Jdot_v
    e = np.empty(m)
    V_d = np.zeros(m)
    R_WT = np.ascontiguousarray(X34[:, :3])
    if m == 6:
        R_err = np.zeros((3, 3))                                  # R_WT R_WD^T
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    R_err[i, j] += R_WT[i, k] * R_WD[j, k]
        e[:3] = rotation_vector(R_err)
    for i in range(3):
        e[t0 + i] = X34[i, 3] - p_d[i]
        V_d[t0 + i] = v_d[i]
        r[t0 + i] += a_d[i]
    a = min(max(activation, 0.0), 1.0)
    K, D = _world_gains(KD, R_WT)
    if a < 1.0:                                   # the translational rows and columns
        for i in range(m):
            for j in range(m):
                if i >= t0 or j >= t0:
                    K[i, j] *= a
                    D[i, j] *= a
    if damping_ratio > 0.0:
        D = critical_damping(Lam, K, damping_ratio)
    if a < 1.0:
        d = free_damping
        if free_friction > 0.0 and friction_speed > 0.0:
            s = 0.0
            for i in range(3):
                s += (V[t0 + i] - V_d[t0 + i]) ** 2
            s = math.sqrt(s) / friction_speed
            d += free_friction / friction_speed * (math.tanh(s) / s if s > 1e-8 else 1.0)
        for i in range(t0, m):
            D[i, i] += (1.0 - a) * d
    D = sampled_damping(D, Linv, period)
    F_drive = _mv(Lam, r) - _mv(K, e) + _mv(D, V_d)
    F_diss = null_damping * _mv(Lam, V) - _mv(D, V)
    out = np.empty((2, nv))
    out[0] = _mv(JT, F_drive)
    out[1] = _mv(JT, F_diss) - null_damping * _mv(M, v)
    return out


@_jit
def _tank_share(level, band):
    """g(level) in [0, 1]: the share of the driving part a tank at ``level`` [J] lets
    through, ``smoothstep(level / band)`` (a step at 0 for ``band = 0``)."""
    if band > 0.0:
        return _smoothstep(level / band)
    return 1.0 if level > 0.0 else 0.0


@_jit
def tank_gate(level, power_drive, power_dissipated, period, level_band):
    """The share beta in [0, 1] of the driving torque an energy tank lets through.

    Kronander and Billard (RA-L 2016): the driving (non-conservative) part of
    the command may inject energy only while the tank holds some. Here
    ``beta = g(L+)``, ``g(L) = smoothstep(L / level_band)`` (:func:`_tank_share`),
    taken at the level ``L+`` the tank will have after the held period
    ``h``: ``L+ = level + h (power_dissipated - beta power_drive)`` [J, W],
    solved for ``L+`` (the implicit step, a monotone scalar equation, by
    bisection) while the driving part injects (``power_drive > 0``), and
    ``L+ = level + h power_dissipated`` while it does not. So beta depends on
    the arm's velocity only through ``h`` times the powers (no high-gain
    feedback that a 1 ms sample-and-hold would turn into chatter), is
    continuous, and the tank never overdraws: ``L+ >= 0`` (were it negative,
    g would be 0 and ``L+ = level + h power_dissipated >= 0``).
    """
    c = max(level, 0.0) + period * max(power_dissipated, 0.0)
    if not power_drive > 0.0:
        return _tank_share(c, level_band)
    hp = period * power_drive
    if not hp > 0.0:                   # a drive too small to spend anything (underflow)
        return _tank_share(c, level_band)
    if level_band <= 0.0:              # a switch: all of it, or what the tank holds
        return min(1.0, c / hp)
    lo, hi = max(c - hp, 0.0), c       # f(L) = L - c + hp g(L) is increasing: f(lo) <= 0 <= f(hi)
    if lo + hp * _tank_share(lo, level_band) - c >= 0.0:
        return _tank_share(lo, level_band)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid - c + hp * _tank_share(mid, level_band) > 0.0:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-15 * max(c, 1e-300):
            break
    # the share at the lower end: the tank's next level is never below zero
    return _tank_share(lo, level_band)


@_jit
def controller_update(M, Cv, X34, J, Jdot_v, v, tau_g, desired, R_WD, KD, drag, release,
                      activation, law, B, identity, effort, tank, energy, tau, u):
    """One torque update after Drake's calls, written in place; returns ``(fault, power)``.

    The law's terms (:func:`impedance_terms`; ``law`` = ``[null_damping,
    singular_damping, damping_ratio, free_damping, free_friction,
    friction_speed, sample_period]``), the tank's gate on the driving part
    (:func:`tank_gate`; ``tank`` = ``[enabled, level_band x capacity,
    capacity, period]``), then :func:`actuate` (``u`` (nu,), the power [W],
    ``energy`` booked). ``tau`` (nv,) [N m] is the unsaturated command. ``KD``
    (m, 2m) ``[K_T D_T]``; the drag ``w`` (3,) releases ``release`` [N s/m] of
    the translational damping along it (``D - release w w^T``). Fail-safe: a
    non-finite ``tau_g`` gives ``tau = 0``; a non-finite or too long drag
    (``|w| > 1``), desired motion (9,), activation or term (M not positive
    definite) gives ``tau = -tau_g``; both set ``fault = 1``.
    """
    nv = v.shape[0]
    good_gravity = True
    for i in range(nv):
        if not math.isfinite(tau_g[i]):
            good_gravity = False
    ok = good_gravity and math.isfinite(activation)
    for i in range(9):
        if not math.isfinite(desired[i]):
            ok = False
    gains = KD
    if ok and release != 0.0:
        s = drag[0] * drag[0] + drag[1] * drag[1] + drag[2] * drag[2]
        if not s <= 1.0 + 1e-9:           # (NaN too)
            ok = False
        elif s > 0.0:
            m = KD.shape[0]
            gains = KD.copy()
            for i in range(3):
                for j in range(3):
                    gains[m - 3 + i, 2 * m - 3 + j] -= release * (drag[i] * drag[j])
    dissipated = 0.0
    if ok:
        terms = impedance_terms(M, Cv, X34, J, Jdot_v, v, desired[:3], desired[3:6],
                                desired[6:9], R_WD, gains, law[0], law[1], law[2], activation,
                                law[3], law[4], law[5], law[6])
        for k in range(2):
            for i in range(nv):
                if not math.isfinite(terms[k, i]):
                    ok = False
    if ok:
        drive, diss = terms[0], terms[1]
        dissipated = max(-_dot(diss, v), 0.0)
        beta = 1.0
        if tank[0] > 0.0:
            beta = tank_gate(energy[1], _dot(drive, v), dissipated, tank[3], tank[1])
        for i in range(nv):
            tau[i] = diss[i] + beta * drive[i] - tau_g[i]
    else:
        for i in range(nv):
            tau[i] = -tau_g[i] if good_gravity else 0.0
    return (0.0 if ok else 1.0), actuate(tau, tau_g, v, good_gravity, dissipated, B, identity,
                                         effort, tank, energy, u)


@_jit
def actuate(tau, tau_g, v, good_gravity, dissipated, B, identity, effort, tank, energy, u):
    """``u = clip(B^T tau, -effort, effort)`` into ``u``; the power ``(B u + tau_g) . v`` [W]
    (0 without a finite gravity) returned and, with ``dissipated`` [W], booked into
    ``energy`` for the held period (what the tank cannot take back is spilled)."""
    command = tau if identity else _mv(B.T, tau)
    for i in range(u.shape[0]):
        u[i] = min(max(command[i], -effort[i]), effort[i])
    power = 0.0
    if good_gravity:
        applied = u if identity else _mv(B, u)
        power = _dot(applied + tau_g, v)
    period = tank[3]
    level = energy[1] - period * power
    spill = max(level - tank[2], 0.0)
    energy[0] += period * power
    energy[1] = level - spill
    energy[2] += period * dissipated - spill
    return power


#: name -> the pure-Python version of this module's function of that name.
PURE_PYTHON = _numba.pure_python_twins(globals(), [n for n in __all__ if n != "call"])

#: Run this module's function ``name`` compiled, or as plain Python where numba cannot.
#: A failure of numba (to compile, or one of numba's own errors at run time,
#: :data:`drake_flowfield._numba.NUMBA_ERRORS`) switches the kernels off with one
#: RuntimeWarning; the call is then answered by the same function's pure-Python
#: version. Any other exception propagates (the kernels stay on): the compiled
#: functions do no bounds checks, so their callers validate the arguments first.
call = _numba.module_caller(globals(), PURE_PYTHON)


@register_warmup
def _warmup():
    """Call the kernels once on small arrays laid out as their callers pass them.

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
        M, X34 = np.asfortranarray(np.eye(nv)), np.asfortranarray(z((3, 4)))
        impedance_terms(M, z(nv), X34, J, z(m), z(nv), z(3), z(3), z(3), R,
                        z((m, 2 * m)), 1.0, 1e-3, 0.0, 0.5, 20.0, 0.5, 5e-3, 1e-3)
        controller_update(M, z(nv), X34, J, z(m), z(nv), z(nv), z(9), R, z((m, 2 * m)), z(3),
                          0.0, 1.0, z(7), np.eye(nv), True, np.ones(nv), z(4), z(3), z(nv),
                          z(nv))
    actuate(z(nv), z(nv), z(nv), True, 0.0, np.eye(nv), True, np.ones(nv), z(4), z(3), z(nv))
    rotation_vector(np.eye(3))
    tank_gate(1.0, 1.0, 0.0, 1e-3, 0.1)

"""Incremental refinement: a skill corrected by hand while it runs (docs/method.md, section 12).

The paper's closing proposal (section V): during the reproduction a person
grasps the arm, locally modifies the movement, releases it, and the robot
goes on with its model updated. Here the corrected stretch of the skill's
path is *replaced*: the hand's path ``X`` (the tip positions recorded while
the hand guided it, in time order) becomes the skill's path over the phase it
covers, and every other stretch is left exactly as it was.

The law, for a fitted :class:`~drake_flowfield.learning.flowfield.FlowField`:

1. **Region.** The correction must stay inside the skill's region: every
   sample within the outer gate radius (``gate_radii[1]``, 5 Mahalanobis
   units) of a component. Otherwise it is a pull, not a correction, and
   :class:`PullNotCorrection` (an InputError) says so; the field is unchanged.
2. **The skill and its own path.** The skill is the one whose components are
   nearest to most samples. Its own path ``P(s)`` is the field's rollout from
   the skill's start point (Euler, :data:`ROLLOUT_STEP`), ``s`` its arc length:
   what the skill draws untouched, which the correction replaces.
3. **Phase.** Each sample ``x_j`` gets the arc coordinate ``s_j`` of its
   nearest point on ``P``, tracked forward (within :data:`TRACK_WINDOW` of
   the arc ahead of the previous sample's, never backwards). Samples at
   either end where the tip hardly advances along the path (a hand that
   holds it still before letting go: below :data:`STILL_FRACTION` of the
   median rate, or of the 90th percentile where it holds it still for most of
   the grasp) are left out. The
   corrected stretch is ``[s_a, s_b] = [s_0, s_n-1]``, and the displacement
   ``delta(s) = x_j - P(s_j)`` interpolated in ``s``, tapered to zero over
   ``margin`` (5 %) of the arc beyond each end by a quintic smoothstep.
4. **Components.** A component of the skill is updated where its mean lies
   within ``radius`` (3) Mahalanobis units of some corrected sample and its
   phase ``s_k`` (its mean's tracked arc coordinate on ``P``) within the
   tapered stretch; every other component is left bit for bit. An updated
   component is moved with the path: ``mu_k += delta(s_k)``, and turned by the
   rotation ``R_k`` that takes the path's old tangent at ``s_k`` to the new
   one: ``S_k <- R_k S_k R_k^T``, ``A_k <- R_k A_k R_k^T``. For chained local
   systems the attractor moves with the path at its own phase,
   ``x*_k += delta(s*_k)``, and ``b_k = -A_k x*_k``; for free ones ``b_k`` keeps
   the system's velocity at the mean, turned: ``b_k = R_k (A_k mu_k + b_k) -
   A'_k mu'_k``. ``A_k + A_k^T`` keeps its eigenvalues, so each chained
   system still contracts at the rate it had (docs/method.md, section 10),
   towards an attractor that is still ahead along the (new) path.
5. **Passes, then the offsets.** Steps 3-4 are repeated (``passes``), each
   measuring the displacement from the path the refined field now draws.
   Moving an attractor shapes the flow only through the blend of the
   weights, so these passes alone stall millimetres short of the hand's
   path where it bends. Last, :func:`fit_offsets` moves the updated
   components' attractors (the means, covariances and ``A_k`` held): the
   velocity ``sum_k h_k(x) A_k (x - x*_k)`` is linear in them, so one ridge
   least-squares solve makes the field's velocity along the target path (the
   original path displaced, the taper included) the original speed along the
   new tangent; ``b_k = -A_k x*_k`` follows. An attractor at the skill's end
   is kept.
6. **Summaries.** The skill's mean path and demonstrations
   (``reference_paths_``, ``demonstration_paths_``) are moved by ``delta`` at
   their phases, so "the point at half the arc" is on the corrected path.

K, the weights' scheme, the scale factors ``c`` and the skill's start and
end points are kept. A second correction of the same stretch replaces it
again (the displacement is measured from the refined field's own path).

numpy only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_flowfield import _numba, _validate
from drake_flowfield._validate import InputError
from drake_flowfield.learning._field_kernel import field_point

__all__ = ["MIN_SAMPLES", "PullNotCorrection", "Correction", "Target", "own_path",
           "refine_field", "fit_offsets", "refine_in_place", "residual", "refined_skill"]

#: Fewest corrected samples a refinement accepts.
MIN_SAMPLES = 5
#: Step [s] of the rollout that gives a skill's own path.
ROLLOUT_STEP = 0.01
#: The tracked phase of the next sample is searched within this fraction of the skill's arc.
TRACK_WINDOW = 0.06
#: Half the arc [fraction of the skill's] over which the path's tangent is taken.
TANGENT_SPAN = 0.01
#: Samples at either end of a correction where the tip advances along the path slower than
#: this fraction of the median rate (a hand holding it still) are left out.
STILL_FRACTION = 0.25
#: The fraction of ``margin`` over which the displacement is tapered off beyond each end (the
#: rest leaves the tip time to settle back onto the path).
TAPER = 1.0
#: Spacing of the target path's points [fraction of the skill's arc] (:func:`fit_offsets`).
TARGET_STEP = 0.002
#: The ridge weight of :func:`fit_offsets`, relative to the mean of the weights' Gram diagonal.
REGULARIZATION = 1e-2


class PullNotCorrection(InputError):
    """A hand path that leaves the skill's region: a pull, not a correction."""


class Correction(dict):
    """What a refinement did (a dict, JSON-compatible).

    Keys: ``skill`` (name), ``arc`` ([start, end] fractions of the skill's
    arc corrected), ``max_shift`` [m] (largest displacement of the path),
    ``mean_shift`` [m] (mean over the samples), ``components`` (indices of
    the components updated), ``samples`` (how many).
    """


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def own_path(field, skill: int, *, n_max=None):
    """The skill's own path: the field's Euler rollout from the skill's start point.

    Parameters
    ----------
    field : FlowField
    skill : int
        Index into ``field.skill_names_``.

    Returns
    -------
    P : ndarray, shape (M, d)
        The path [units of X], ending where it comes to rest (or after
        ``2 * duration`` of the skill).
    s : ndarray, shape (M,)
        Its arc length from the start.
    """
    x = np.array(field.start_points_[skill], dtype=float)
    if not np.all(np.isfinite(x)):
        raise InputError(f"field: skill {field.skill_names_[skill]!r} has no start point (a "
                         "version-1 file); it cannot be refined")
    duration = float(field.durations_[skill])
    if n_max is None:
        n_max = int(2.0 * (duration if math.isfinite(duration) else 20.0) / ROLLOUT_STEP) + 1
    field.velocity_acceleration_weights(x)            # (checks the field once)
    args = field._kernel_arguments
    out = np.empty((n_max + 1, x.size))
    out[0] = x
    peak, m = 0.0, n_max
    for i in range(n_max):
        v = _numba.call(field_point, x, x, True, *args)[0]
        speed = math.sqrt(float(v @ v))
        peak = max(peak, speed)
        if i > 10 and speed < 1e-3 * peak:
            m = i
            break
        x = x + ROLLOUT_STEP * v
        out[i + 1] = x
    P = out[:m + 1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    return P, s


def _nearest_on_path(P, s, x, lo, hi):
    """The arc coordinate in [lo, hi] of the point of the polyline P (arc s) nearest to x."""
    i0 = max(int(np.searchsorted(s, lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(s, hi, side="left")), len(P) - 1)
    if i1 <= i0:
        return float(np.clip(s[i0], lo, hi))
    a, b = P[i0:i1], P[i0 + 1:i1 + 1]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    u = np.clip(np.einsum("ij,ij->i", x - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    q = a + u[:, None] * ab
    j = int(np.argmin(np.einsum("ij,ij->i", x - q, x - q)))
    return float(np.clip(s[i0 + j] + u[j] * (s[i0 + j + 1] - s[i0 + j]), lo, hi))


def _track(P, s, points, window, start=None):
    """Tracked arc coordinates (n,) of ``points`` on P: each within ``window`` ahead of the
    previous one's and never behind it; the first the global nearest (or near ``start``)."""
    points = np.asarray(points, dtype=float)
    a_all, ab_all = P[:-1], np.diff(P, axis=0)                       # (M, d) segments
    L2 = np.einsum("ij,ij->i", ab_all, ab_all)
    L2 = np.where(L2 > 0, L2, 1.0)
    ds = np.diff(s)
    out = np.empty(len(points))
    prev = None
    for j in range(len(points)):
        if prev is None:
            lo, hi = (0.0, s[-1]) if start is None else (max(start - window, 0.0), start + window)
        else:
            lo, hi = prev - 0.25 * window, prev + window
        i0 = max(int(np.searchsorted(s, lo, side="right")) - 1, 0)
        i1 = max(min(int(np.searchsorted(s, hi, side="left")), len(P) - 1), i0 + 1)
        x, ab = points[j] - a_all[i0:i1], ab_all[i0:i1]                # only the window's
        u = np.clip(np.einsum("ij,ij->i", x, ab) / L2[i0:i1], 0.0, 1.0)
        gap = x - u[:, None] * ab
        k = int(np.argmin(np.einsum("ij,ij->i", gap, gap)))
        phase = float(np.clip(s[i0 + k] + u[k] * ds[i0 + k], lo, hi))
        prev = phase if prev is None else max(phase, prev)
        out[j] = prev
    return out


def _at(P, s, phase):
    """Points of the polyline at arc coordinates ``phase`` (n,) -> (n, d)."""
    return np.column_stack([np.interp(phase, s, P[:, j]) for j in range(P.shape[1])])


def _rotation(a, b):
    """The rotation (d, d) taking the direction of a to that of b (d = 2 or 3; identity if
    either is zero)."""
    d = a.size
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return np.eye(d)
    a, b = a / na, b / nb
    if d == 2:
        ang = math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)
        c, s_ = math.cos(ang), math.sin(ang)
        return np.array([[c, -s_], [s_, c]])
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1.0 + 1e-12:      # opposite: a half turn about an axis normal to a
        axis = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _moving_span(phase, t):
    """The samples between the first and the last at which the tracked phase advances at
    least :data:`STILL_FRACTION` of its median rate: a slice (a hand that holds the tip still
    at either end of a correction does not draw the path there)."""
    rate = np.gradient(phase, t) if len(t) > 1 else np.zeros(len(t))
    # The typical rate of the guided stretch: the median, or, where the hand holds the tip
    # still for most of the grasp (the median a hold's 0), the 90th percentile.
    typical = float(np.median(rate))
    typical = typical if typical > 0 else float(np.percentile(rate, 90))
    fast = np.flatnonzero(rate >= STILL_FRACTION * typical) if typical > 0 else np.arange(0)
    return slice(int(fast[0]), int(fast[-1]) + 1) if fast.size else slice(0, 0)


def refine_field(field, X, t, *, radius=3.0, margin=0.05, paths=True):
    """The refined arrays of ``field`` for the corrected tip path ``X`` at times ``t``.

    Parameters
    ----------
    field : FlowField
        Fitted (a single skill or a union).
    X : array, shape (N, d)
        The tip positions recorded while the hand guided it, in time order
        [units of the field, m on the robot]; N >= :data:`MIN_SAMPLES`.
    t : array, shape (N,)
        Their times [s], strictly increasing.
    radius : float
        Components within this many Mahalanobis units of some sample may be
        updated; the others are not.
    margin : float
        Fraction of the skill's arc over which the correction is tapered off
        beyond each end of the corrected stretch.
    paths : bool
        Move the skill's mean path and demonstrations too (else they are
        returned as they are).

    Returns
    -------
    arrays : dict
        The new ``means_``, ``covariances_``, ``A_``, ``b_``, ``attractors_``,
        ``reference_paths_``, ``demonstration_paths_`` (new arrays; the
        components not updated are equal bit for bit).
    correction : Correction
    target : Target
        The path the refined field is to draw: the original displaced, with
        the original speed (for :func:`fit_offsets`).

    Raises
    ------
    InputError
        Bad X or t (shapes, NaN, too few samples, times not increasing).
    PullNotCorrection
        If a sample lies outside the skill's region.
    """
    d = field.dim_
    X = _validate.points(X, "X", d, dim_note="the field's dimension")
    if X.shape[0] < MIN_SAMPLES:
        raise InputError(f"X: a correction needs at least {MIN_SAMPLES} samples, got "
                         f"{X.shape[0]}")
    t = _validate.increasing(t, "t", X.shape[0], what="sample times", count_note="one per row "
                             "of X")
    radius = _validate.positive_finite(radius, "radius")
    margin = _validate.nonnegative_finite(margin, "margin")
    r = field.mahalanobis(X)                                      # (N, K)
    outside = np.flatnonzero(np.min(r, axis=1) > float(field.gate_radii_[1]))
    if outside.size:
        raise PullNotCorrection(
            f"X: {outside.size} of {X.shape[0]} samples (the first at t = {t[outside[0]]:.3f} s)"
            f" lie outside the skill's region (more than {field.gate_radii_[1]:g} Mahalanobis "
            "units from every component): a pull, not a correction; the skill is unchanged")
    owner = field.component_skill_[np.argmin(r, axis=1)]
    skill = int(np.bincount(owner, minlength=len(field.skill_names_)).argmax())
    mine = field.component_skill_ == skill
    P, s = own_path(field, skill)
    total = float(s[-1])
    if not total > 0:
        raise InputError(f"field: skill {field.skill_names_[skill]!r} does not move from its "
                         "start; it cannot be refined")
    window = TRACK_WINDOW * total
    phase = _track(P, s, X, window)
    moving = _moving_span(phase, t)
    if moving.stop - moving.start < MIN_SAMPLES:
        raise InputError(f"X: the tip moves along the skill's path at only "
                         f"{moving.stop - moving.start} of the {X.shape[0]} samples; a "
                         f"correction needs at least {MIN_SAMPLES}")
    X, t, phase = X[moving], t[moving], phase[moving]
    delta = X - _at(P, s, phase)                                  # (N, d)
    s_a, s_b = float(phase[0]), float(phase[-1])
    if not s_b > s_a:
        raise InputError("X: the correction does not advance along the skill's path "
                         f"(it stays at {s_a / total:.3f} of its arc)")
    m = max(TAPER * margin * total, 1e-12)
    keep = np.concatenate([[True], np.diff(phase) > 0])
    ps, ds = phase[keep], delta[keep]

    def shift(q):
        """The tapered displacement (n, d) at arc coordinates q (n,)."""
        q = np.asarray(q, dtype=float)
        base = np.column_stack([np.interp(q, ps, ds[:, j]) for j in range(d)])
        taper = np.where(q < s_a, _smoothstep(1.0 - (s_a - q) / m),
                         np.where(q > s_b, _smoothstep(1.0 - (q - s_b) / m), 1.0))
        return taper[:, None] * base

    def tangent(q, h=None):
        """Old and new unit-free tangents (n, d) at arc coordinates q."""
        h = TANGENT_SPAN * total if h is None else h
        lo, hi = np.clip(q - h, 0.0, total), np.clip(q + h, 0.0, total)
        old = _at(P, s, hi) - _at(P, s, lo)
        new = old + shift(hi) - shift(lo)
        return old, new

    K = field.n_components_
    idx = np.flatnonzero(mine)
    comp_phase = np.full(K, np.nan)
    ordered = bool(np.all(np.isfinite(field.attractors_[idx])))
    comp_phase[idx] = _track(P, s, field.means_[idx], window) if ordered else \
        np.array([_nearest_on_path(P, s, mu, 0.0, total) for mu in field.means_[idx]])
    near = np.min(r, axis=0) <= radius
    in_stretch = (comp_phase >= s_a - m) & (comp_phase <= s_b + m)
    update = np.flatnonzero(mine & near & in_stretch)
    means = np.array(field.means_, dtype=float)
    cov = np.array(field.covariances_, dtype=float)
    A = np.array(field.A_, dtype=float)
    b = np.array(field.b_, dtype=float)
    attractors = np.array(field.attractors_, dtype=float)
    if update.size:
        dmu = shift(comp_phase[update])
        old_t, new_t = tangent(comp_phase[update])
        for n, k in enumerate(update):
            R = _rotation(old_t[n], new_t[n])
            mu_new = means[k] + dmu[n]
            A_new = R @ A[k] @ R.T
            cov[k] = R @ cov[k] @ R.T
            cov[k] = 0.5 * (cov[k] + cov[k].T)
            if np.all(np.isfinite(attractors[k])):
                s_star = _nearest_on_path(P, s, attractors[k], comp_phase[k],
                                          comp_phase[k] + window)
                attractors[k] = attractors[k] + shift([s_star])[0]
                b[k] = -A_new @ attractors[k]
            else:
                b[k] = R @ (A[k] @ means[k] + b[k]) - A_new @ mu_new
            means[k], A[k] = mu_new, A_new
    reference = np.array(field.reference_paths_, dtype=float)
    demos = [np.array(p, dtype=float) for p in field.demonstration_paths_]
    for path in ([reference[skill]] if paths and np.all(np.isfinite(reference[skill])) else
                 []) + ([demos[skill][i] for i in range(len(demos[skill]))] if paths else []):
        path += shift(_track(P, s, path, window, start=0.0))
    correction = Correction(skill=field.skill_names_[skill],
                            arc=[s_a / total, s_b / total],
                            max_shift=float(np.max(np.linalg.norm(delta, axis=1))),
                            mean_shift=float(np.mean(np.linalg.norm(delta, axis=1))),
                            components=[int(k) for k in update], samples=int(X.shape[0]),
                            t=[float(t[0]), float(t[-1])])
    arrays = dict(means_=means, covariances_=cov, A_=A, b_=b, attractors_=attractors,
                  reference_paths_=reference, demonstration_paths_=demos)
    lo, hi = max(s_a - m, 0.0), min(s_b + m, total)
    q = np.linspace(lo, hi, max(int(math.ceil((hi - lo) / (TARGET_STEP * total))), 2) + 1)
    Y = _at(P, s, q) + shift(q)
    tangents = np.gradient(Y, q, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-300)
    speed = np.linalg.norm(field.velocity(_at(P, s, q)), axis=1)
    target = Target(points=Y, velocities=speed[:, None] * tangents, skill=skill, samples=X)
    return arrays, correction, target


class Target(NamedTuple):
    """The path a refined skill is to draw over its corrected stretch and margins."""

    #: (n, d) [units of X]: the original path displaced (tapered beyond the stretch's ends).
    points: np.ndarray
    #: (n, d) [units of X per s]: the original speed along the new path's tangent.
    velocities: np.ndarray
    #: The skill's index in ``skill_names_``.
    skill: int
    #: (N, d): the corrected samples the stretch is made of (the still ends left out).
    samples: np.ndarray


def residual(field, target):
    """The largest distance [units of X] of ``target.samples`` from the path the field draws
    from the skill's start (:func:`own_path`)."""
    P, s = own_path(field, target.skill)
    Q = _at(P, s, _track(P, s, target.samples, TRACK_WINDOW * float(s[-1])))
    return float(np.max(np.linalg.norm(target.samples - Q, axis=1)))


def refine_in_place(field, X, t, *, radius=3.0, margin=0.05, passes=4, tol=5e-4):
    """:meth:`FlowField.refine <drake_flowfield.learning.flowfield.FlowField.refine>`'s work
    on ``field`` (changed in place): ``passes`` of :func:`refine_field`, each measured from
    the path the field then draws, until its displacement is within ``tol``, then
    :func:`fit_offsets` along the first pass's target. Returns the :class:`Correction`
    (of the first pass, with ``components`` of every pass, ``passes`` and ``residual``)."""
    first = target = None
    updated = set()
    for n in range(passes):
        arrays, step, target_n = refine_field(field, X, t, radius=radius, margin=margin,
                                              paths=n == 0)
        if first is None:
            first, target = step, target_n
        if n and step["max_shift"] <= tol:
            break
        for name, value in arrays.items():
            setattr(field, name, value)
        field._prepare()
        updated.update(step["components"])
    field.b_, field.attractors_ = fit_offsets(field, sorted(updated), target)
    field._prepare()
    first["passes"] = n + 1
    first["components"] = sorted(updated)
    first["residual"] = residual(field, target)
    return first


def fit_offsets(field, update, target, *, regularization=REGULARIZATION):
    """The offsets ``b_k`` (and attractors) of the components ``update`` that make the field's
    velocity along ``target.points`` the ``target.velocities``, in least squares.

    The velocity ``v(x) = sum_k h_k(x) A_k (x - x*_k)`` is linear in the attractors
    ``x*_k = -A_k^-1 b_k``, and the weights ``h_k`` do not depend on them, so with the
    means, covariances and ``A_k`` held, the attractors' change ``dx_k`` solves the ridge
    problem ``min sum_j ||sum_k h_k(y_j) A_k dx_k + V*_j - v(y_j)||^2 + lam sum_k ||dx_k||^2``
    (``lam = regularization`` times the mean diagonal of the normal matrix): the smallest
    moves of the attractors that give the target velocities. A component whose attractor is
    the skill's end point keeps it (the chain still ends where the skill does); a free local
    system (no attractor) is fitted the same way about ``-A_k^-1 b_k``.

    Returns
    -------
    b, attractors : ndarray, shapes (K, d)
        New arrays; the components not in ``update`` are equal bit for bit.
    """
    b = np.array(field.b_, dtype=float)
    attractors = np.array(field.attractors_, dtype=float)
    end = np.asarray(field.end_points_[target.skill], dtype=float)
    free = [int(k) for k in update
            if not (np.all(np.isfinite(attractors[k])) and np.all(np.isfinite(end))
                    and np.allclose(attractors[k], end, rtol=0.0, atol=1e-12))]
    if not free:
        return b, attractors
    d = field.dim_
    H = field.weights(target.points)[:, free]                          # (n, U)
    # The velocity's change at y_j is -sum_k h_jk A_k dx_k: rows (n d), columns (U d).
    G = -np.einsum("nk,kij->nikj", H, field.A_[free]).reshape(H.shape[0] * d, len(free) * d)
    rhs = (target.velocities - field.velocity(target.points)).reshape(-1)
    normal = G.T @ G
    lam = regularization * max(float(np.trace(normal)), 1e-300) / normal.shape[0]
    dx = np.linalg.solve(normal + lam * np.eye(normal.shape[0]), G.T @ rhs).reshape(-1, d)
    for n, k in enumerate(free):
        b[k] = b[k] - field.A_[k] @ dx[n]
        if np.all(np.isfinite(attractors[k])):
            attractors[k] = attractors[k] + dx[n]
    return b, attractors


def refined_skill(pooled, skill_field, name):
    """One skill of a refined union, as a new field: ``skill_field`` (the skill as it was
    pooled, a fitted FlowField of one skill) with the components, local systems and paths
    that ``pooled`` now has for the skill ``name``, and its corrections (``corrections_``).

    Parameters
    ----------
    pooled : FlowField
        A union (:meth:`FlowField.union`) that holds the skill, refined.
    skill_field : FlowField
        The skill before it was pooled (its K components, in the union's order).
    name : str
        The skill's name in ``pooled.skill_names_``.

    Returns
    -------
    FlowField
    """
    import copy

    if name not in pooled.skill_names_:
        raise InputError(f"name: {name!r} is not a skill of the field ({pooled.skill_names_})")
    i = pooled.skill_names_.index(name)
    mask = pooled.component_skill_ == i
    if int(mask.sum()) != skill_field.n_components_:
        raise InputError(f"skill_field: has {skill_field.n_components_} components; skill "
                         f"{name!r} of the field has {int(mask.sum())}")
    out = copy.deepcopy(skill_field)
    for attr in ("means_", "covariances_", "A_", "b_", "attractors_"):
        setattr(out, attr, np.array(getattr(pooled, attr)[mask], dtype=float))
    out.reference_paths_ = np.array(pooled.reference_paths_[i:i + 1], dtype=float)
    out.demonstration_paths_ = [np.array(pooled.demonstration_paths_[i], dtype=float)]
    out.corrections_ = [dict(c) for c in getattr(pooled, "corrections_", [])
                        if c.get("skill") == name]
    out._prepare()
    return out

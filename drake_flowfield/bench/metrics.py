"""Accuracy and safety metrics of a learned velocity field.

Definitions followed, and where they come from
----------------------------------------------
The LASA evaluation of the LPV-DS authors (repository nbfigueroa/ds-opt,
``evaluation-scripts/evaluate_LPVDS.m``, with the data protocol of their
SEDS evaluation) calls:

* :func:`velocity_rmse` -- ``rmse_error.m``:
  ``trajectory_RMSE = sqrt(mean((xi_dot' - xi_dot_ref').^2, 2))'``, i.e. per
  demonstration point the root of the mean over the d dimensions of the
  squared velocity error; the script then reports ``mean(...)`` over the
  points. Same here.
* :func:`direction_error` -- ``utils/edot_error.m`` of ds-opt:
  ``abs(1 - xi_dot(:,i)' * xi_dot_ref(:,i) / (norm(xi_dot(:,i)) *
  norm(xi_dot_ref(:,i))))`` per point, then the mean. The MATLAB code
  divides by zero where a velocity vanishes (NaN); Python ports of it
  (``compute_e_dot``) add 0 there instead. We do neither silently: points
  whose *reference* velocity is (near) zero have no direction and are left
  out of the mean; where the *field* is zero but the reference is not, the
  cosine is taken as 0 (error 1), so a stalled field is penalised rather
  than rewarded.

Not in that code; sources used instead:

* :func:`dtw_distance` -- ``Compute_DTWD.m``, called by the LASA
  evaluation script ``lfd_evaluation.m``:
  classic unconstrained dynamic time warping with the Euclidean distance
  between samples as the cost and steps (1,0), (0,1), (1,1); the
  distance is the accumulated cost ``DTW(l1+1, l2+1)``, not normalised.
  It is a sum over matched pairs, so it grows with the number of samples
  (units of x, e.g. mm, summed).
* :func:`swept_error_area` -- ``swept_area_error.m`` of M. Saveriano's
  LASA benchmark code: the two paths are brought to the same number of
  points N, and the area is the sum over i of the convex hull of the four
  points ``x_rep(i), x_rep(i+1), x_demo(i), x_demo(i+1)``. We resample both
  paths uniformly in arc length to N points (N = number of reference
  samples), which pairs points by progress along the path, not by time (so
  a time-warped copy has zero area, and a rollout that lingers at the goal
  is not penalised twice). Units of x squared (mm^2).
* :func:`end_point_error` -- the distance between the last rollout sample
  and the last demonstration sample (the goal), as ``distance_to_goal`` in
  ``lfd_evaluation.m``, the evaluation script that calls ``Compute_DTWD``.
* :func:`far_field_speed` -- this project's safety metric (no published
  definition): the commanded speed on the points of a regular grid over a
  box twice the data's extent (same centre, each side twice as long) that
  are more than ``threshold`` (5) Mahalanobis units from every component
  of the model; its maximum and median.
* :func:`reaches_target` -- this project's target-reaching test (issue 12,
  item 5): a rollout reaches the target when its last sample is within a
  tolerance of the target (on LASA 3 % of the motion's extent,
  :func:`data_extent`) and the field's speed there is below a stop speed
  (on LASA the rollouts' stop speed): it has arrived and stays.
* :func:`in_region` -- whether a point lies in a field's region: within
  ``radius`` (5) standard deviations of a component, of the covariances the
  weights use (for gated weights the gate's support, for independent weights
  a weight sum at least that of one component at ``radius`` of its standard
  deviations).

Every function validates its arrays and raises
:class:`~drake_flowfield._validate.InputError` naming the argument. No Drake
import.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from drake_flowfield._validate import (
    InputError,
    integer,
    nonnegative_finite,
    points,
    positive_finite,
    same_shape,
)

__all__ = [
    "data_extent",
    "direction_error",
    "direction_errors",
    "dtw_distance",
    "end_point_error",
    "far_field_grid",
    "far_field_speed",
    "in_region",
    "reaches_target",
    "resample_by_arc_length",
    "swept_error_area",
    "velocity_rmse",
    "velocity_rmse_per_point",
]


def _pair(pred, ref, pred_name: str, ref_name: str):
    ref = points(ref, ref_name)
    pred = points(pred, pred_name, ref.shape[1], dim_note=f"those of {ref_name}")
    same_shape(pred, ref, pred_name, ref_name)
    return pred, ref


# --------------------------------------------------------------- velocities
def velocity_rmse_per_point(Xdot_pred, Xdot_ref) -> np.ndarray:
    """Per-point velocity RMSE, as ``rmse_error.m``.

    Parameters
    ----------
    Xdot_pred, Xdot_ref : array, shape (N, d)
        Field velocities at the demonstration points; demonstrated velocities.

    Returns
    -------
    rmse : array, shape (N,)
        ``sqrt(mean_j (pred_ij - ref_ij)^2)`` (units of velocity).
    """
    pred, ref = _pair(Xdot_pred, Xdot_ref, "Xdot_pred", "Xdot_ref")
    return np.sqrt(np.mean((pred - ref) ** 2, axis=1))


def velocity_rmse(Xdot_pred, Xdot_ref) -> float:
    """Mean over points of :func:`velocity_rmse_per_point` (units of velocity)."""
    return float(np.mean(velocity_rmse_per_point(Xdot_pred, Xdot_ref)))


def direction_errors(Xdot_pred, Xdot_ref, min_speed: float = 1e-9) -> np.ndarray:
    """Per-point direction error ``|1 - cos angle(pred, ref)|``.

    Parameters
    ----------
    Xdot_pred, Xdot_ref : array, shape (N, d)
        As for :func:`velocity_rmse_per_point`.
    min_speed : float, default 1e-9
        A velocity slower than this (units of velocity) counts as zero.

    Returns
    -------
    e : array, shape (N,)
        In [0, 2]; NaN where the reference velocity is zero (no direction);
        1 where only the field's velocity is zero.
    """
    pred, ref = _pair(Xdot_pred, Xdot_ref, "Xdot_pred", "Xdot_ref")
    nonnegative_finite(min_speed, "min_speed")
    n_pred = np.linalg.norm(pred, axis=1)
    n_ref = np.linalg.norm(ref, axis=1)
    cos = np.zeros(len(ref))
    ok = (n_pred > min_speed) & (n_ref > min_speed)
    cos[ok] = np.sum(pred[ok] * ref[ok], axis=1) / (n_pred[ok] * n_ref[ok])
    e = np.abs(1.0 - np.clip(cos, -1.0, 1.0))
    e[n_ref <= min_speed] = np.nan
    return e


def direction_error(Xdot_pred, Xdot_ref, min_speed: float = 1e-9) -> float:
    """Mean of :func:`direction_errors` over the points with a direction.

    Returns
    -------
    e : float
        Dimensionless, in [0, 2]; NaN only if no reference velocity is
        non-zero.
    """
    e = direction_errors(Xdot_pred, Xdot_ref, min_speed)
    ok = ~np.isnan(e)
    return float(np.mean(e[ok])) if np.any(ok) else float("nan")


# -------------------------------------------------------------------- paths
def dtw_distance(path_a, path_b) -> float:
    """Dynamic-time-warping distance between two paths (``Compute_DTWD.m``).

    Parameters
    ----------
    path_a : array, shape (n, d)
    path_b : array, shape (m, d)
        Two sampled paths in the same space (units of x).

    Returns
    -------
    dist : float
        Minimum, over monotone alignments that match both first and both
        last samples, of the sum of Euclidean distances of the matched
        pairs (units of x; not normalised).

    Notes
    -----
    O(n m) time, O(m) memory. Each row of the accumulated-cost matrix is
    computed at once: with ``a_j = c_j + min(D[i-1, j], D[i-1, j-1])`` the
    recursion ``D[i, j] = min(a_j, c_j + D[i, j-1])`` is solved by
    ``D[i, :] = S + cummin(a - S)``, ``S`` the cumulative sum of the row's
    costs ``c``.
    """
    a = points(path_a, "path_a")
    b = points(path_b, "path_b", a.shape[1], dim_note="those of path_a")
    if len(a) > len(b):  # loop over the shorter path (DTW is symmetric)
        a, b = b, a
    C = cdist(a, b)  # (n, m) Euclidean costs
    S = np.cumsum(C, axis=1)
    CmS = C - S
    prev = S[0].copy()  # first row: the cumulative cost along b
    best_prev = np.empty_like(prev)
    for i in range(1, len(a)):
        best_prev[0] = prev[0]
        np.minimum(prev[1:], prev[:-1], out=best_prev[1:])
        best_prev += CmS[i]
        np.minimum.accumulate(best_prev, out=prev)
        prev += S[i]
    return float(prev[-1])


def resample_by_arc_length(path, n_points: int) -> np.ndarray:
    """Resample a path to points evenly spaced in arc length.

    Parameters
    ----------
    path : array, shape (n, d)
        Sampled path (units of x); repeated samples are allowed.
    n_points : int
        Number of output points, >= 2.

    Returns
    -------
    resampled : array, shape (n_points, d)
        Starts at ``path[0]`` and ends at ``path[-1]``, linear
        interpolation between samples. A path of zero length gives
        ``n_points`` copies of its first sample.
    """
    p = points(path, "path")
    integer(n_points, "n_points", 2)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] <= 0.0:
        return np.repeat(p[:1], n_points, axis=0)
    keep = np.concatenate([[True], np.diff(s) > 0.0])
    s, p = s[keep], p[keep]
    t = np.linspace(0.0, s[-1], n_points)
    return np.column_stack([np.interp(t, s, p[:, j]) for j in range(p.shape[1])])


def _triangle_area(p, q, r):
    return 0.5 * np.abs((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1])
                        - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))


def _shoelace(*pts):
    s = 0.0
    for u, v in zip(pts, pts[1:] + pts[:1]):
        s = s + u[:, 0] * v[:, 1] - v[:, 0] * u[:, 1]
    return 0.5 * np.abs(s)


def _hull_area_of_four(p1, p2, p3, p4) -> np.ndarray:
    """Area of the convex hull of four planar points, row by row.

    The hull is either a convex quadrilateral (the largest of the three
    orderings' shoelace areas; the other two orderings self-intersect and
    give less) or a triangle with the fourth point inside (the largest of
    the four triangles; every ordering then gives less). So the hull area
    is the maximum of these seven areas.
    """
    areas = [
        _shoelace(p1, p2, p3, p4), _shoelace(p1, p2, p4, p3), _shoelace(p1, p3, p2, p4),
        _triangle_area(p1, p2, p3), _triangle_area(p1, p2, p4),
        _triangle_area(p1, p3, p4), _triangle_area(p2, p3, p4),
    ]
    return np.max(np.stack(areas), axis=0)


def swept_error_area(path, reference) -> float:
    """Swept error area between a reproduced path and a planar reference.

    Parameters
    ----------
    path : array, shape (n, 2)
        Reproduction, e.g. a rollout of the field (units of x).
    reference : array, shape (N, 2)
        Demonstration, N >= 2.

    Returns
    -------
    area : float
        Both paths resampled to N points evenly spaced in arc length, then
        the sum over i of the convex-hull area of ``path_i, path_i+1,
        ref_i, ref_i+1`` (units of x squared).
    """
    ref = points(reference, "reference", min_rows=2)
    p = points(path, "path", ref.shape[1], dim_note="those of reference")
    if ref.shape[1] != 2:
        raise InputError(f"reference: the swept area is defined for planar paths, got {ref.shape[1]} columns")
    n = len(ref)
    r = resample_by_arc_length(ref, n)
    q = resample_by_arc_length(p, n)
    return float(np.sum(_hull_area_of_four(q[:-1], q[1:], r[:-1], r[1:])))


def end_point_error(path, target) -> float:
    """Distance from the last sample of ``path`` to ``target``.

    Parameters
    ----------
    path : array, shape (n, d)
    target : array, shape (d,)
        E.g. the demonstration's last sample, the goal (units of x).

    Returns
    -------
    err : float
        Euclidean distance (units of x).
    """
    p = points(path, "path")
    t = points(np.reshape(np.asarray(target, dtype=float), (1, -1)), "target", p.shape[1],
               dim_note="those of path")
    return float(np.linalg.norm(p[-1] - t[0]))


# ----------------------------------------------------------------- far field
def far_field_grid(X_data, n_per_axis: int = 101, scale: float = 2.0) -> np.ndarray:
    """Regular grid over a box ``scale`` times the data's extent.

    Parameters
    ----------
    X_data : array, shape (N, d)
        Demonstration positions (units of x).
    n_per_axis : int, default 101
        Grid points along each axis (n_per_axis ** d points in all).
    scale : float, default 2.0
        Side of the box over side of the data's bounding box; same centre.

    Returns
    -------
    grid : array, shape (n_per_axis ** d, d)
    """
    X = points(X_data, "X_data")
    n_per_axis = integer(n_per_axis, "n_per_axis", 2)
    scale = positive_finite(scale, "scale")
    lo, hi = X.min(axis=0), X.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * scale * (hi - lo)
    axes = [np.linspace(c - h, c + h, n_per_axis) for c, h in zip(centre, half)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def far_field_speed(model, X_data, threshold: float = 5.0, n_per_axis: int = 101,
                    scale: float = 2.0) -> dict:
    """Commanded speed far from every component of a fitted field.

    Parameters
    ----------
    model : object
        Fitted field with ``velocity(X) -> (N, d)`` and ``mahalanobis(X) ->
        (N, K)`` (distances to each component, dimensionless), e.g.
        :class:`~drake_flowfield.FlowField` or
        :class:`~drake_flowfield.learning.gmr.GMRField`.
    X_data : array, shape (N, d)
        Demonstration positions; the grid covers ``scale`` times their
        bounding box (see :func:`far_field_grid`).
    threshold : float, default 5.0
        A grid point counts as far when its Mahalanobis distance to every
        component exceeds this.
    n_per_axis : int, default 101
    scale : float, default 2.0

    Returns
    -------
    result : dict
        ``max`` and ``median`` of the speed ``||velocity||`` over the far
        points (units of velocity; NaN when no grid point is far),
        ``n_far`` (number of far points) and ``n_grid``.
    """
    positive_finite(threshold, "threshold")
    grid = far_field_grid(X_data, n_per_axis, scale)
    dist = np.asarray(model.mahalanobis(grid), dtype=float)
    if dist.ndim != 2 or dist.shape[0] != len(grid):
        raise InputError(f"model: mahalanobis returned shape {dist.shape}, expected ({len(grid)}, K)")
    far = np.all(dist > threshold, axis=1)
    out = {"n_far": int(far.sum()), "n_grid": int(len(grid)),
           "max": float("nan"), "median": float("nan")}
    if out["n_far"]:
        speed = np.linalg.norm(np.asarray(model.velocity(grid[far]), dtype=float), axis=1)
        out["max"] = float(np.max(speed))
        out["median"] = float(np.median(speed))
    return out


# ------------------------------------------------------------ the target
def data_extent(X_data) -> float:
    """The largest range of the positions over the coordinates (units of x).

    Parameters
    ----------
    X_data : array, shape (N, d)
    """
    X = points(X_data, "X_data")
    return float(np.max(np.ptp(X, axis=0)))


def reaches_target(model, paths, target, tolerance: float, stop_speed: float) -> np.ndarray:
    """Which rollouts end at the target, at rest.

    Parameters
    ----------
    model : object
        Field with ``velocity(X) -> (N, d)``.
    paths : sequence of array, shape (n_i, d)
        Rollouts of the field (units of x), each with at least one sample.
    target : array, shape (d,)
        E.g. the demonstrations' end (units of x).
    tolerance : float
        Largest distance of the last sample from ``target`` (units of x).
    stop_speed : float
        The field's speed at the last sample must be below this (units of
        velocity).

    Returns
    -------
    reached : ndarray of bool, shape (len(paths),)
        ``||p_end - target|| <= tolerance`` and ``||velocity(p_end)|| <
        stop_speed``, ``p_end`` the last sample of each path. A rollout that
        stalls elsewhere, or arrives but keeps moving (circles the target,
        creeps on), has not reached it.
    """
    nonnegative_finite(tolerance, "tolerance")
    nonnegative_finite(stop_speed, "stop_speed")
    if len(paths) == 0:
        return np.zeros(0, dtype=bool)
    ends = points(np.array([np.asarray(p, dtype=float)[-1] for p in paths]), "paths")
    t = points(np.reshape(np.asarray(target, dtype=float), (1, -1)), "target", ends.shape[1],
               dim_note="those of paths")
    speed = np.linalg.norm(np.asarray(model.velocity(ends), dtype=float), axis=1)
    return (np.linalg.norm(ends - t[0], axis=1) <= tolerance) & (speed < stop_speed)


def in_region(model, X, radius: float = 5.0) -> np.ndarray:
    """Which points lie in a field's region.

    Parameters
    ----------
    model : object
        Fitted field with ``weights(X) -> (N, K)`` and ``mahalanobis(X) ->
        (N, K)``; ``weighting_`` (a FlowField's scheme) picks the rule.
    X : array, shape (N, d)
        Points (units of x).
    radius : float, default 5.0
        Standard deviations (Mahalanobis units).

    Returns
    -------
    inside : ndarray of bool, shape (N,)
        ``weighting_ == "gated"``: the gate is open, i.e. the weights, whose
        sum is the gate, sum to more than 0 (within the gate's outer radius,
        ``gate_radii[1]`` = 5 by default, of a component; ``radius`` is not
        used). ``"independent"``: the weights sum to at least
        ``exp(-radius**2 / 2)``, the weight of one component at ``radius`` of
        its standard deviations (of ``c S_k``, the covariances the weights
        use). Otherwise (gmm weights, GMR: the weights sum to 1 everywhere):
        within ``radius`` Mahalanobis units of a component, the complement of
        :func:`far_field_speed`'s far points.
    """
    radius = positive_finite(radius, "radius")
    weighting = getattr(model, "weighting_", None)
    if weighting == "gated":
        return np.sum(np.asarray(model.weights(X), dtype=float), axis=1) > 0.0
    if weighting == "independent":
        return np.sum(np.asarray(model.weights(X), dtype=float), axis=1) >= np.exp(-0.5 * radius ** 2)
    return np.min(np.asarray(model.mahalanobis(X), dtype=float), axis=1) < radius

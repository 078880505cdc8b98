"""Chained local attractors: local systems that finish the skill (docs/method.md, section 10).

A first-order field fitted by unconstrained least squares follows the
demonstrations only from where they started and has no attractor at the
skill's end (docs/method.md, section 9). The ``"chained"`` dynamics of
:class:`~drake_flowfield.learning.flowfield.FlowField` write each local system
as a contraction towards a point ahead along the demonstrations::

    xdot = A_k (x - x*_k),   b_k = -A_k x*_k,   A_k + A_k^T <= -2 eps_k I

- The **target** of sample i is the position of its own demonstration a
  lookahead distance ``L`` further along its arc (clipped at the
  demonstration's end, where the target is the mean of the demonstrations'
  ends). ``x*_k`` is the weighted mean of the targets of
  component k's samples, but never behind the next component along the path
  (:func:`chained_attractors`). The last components' attractor is therefore
  the demonstrations' end: the skill finishes there and stays. A corner is
  rounded by about half the lookahead at most.
- ``A_k + A_k^T <= -2 eps_k I`` makes each local system contract (every
  distance to ``x*_k``, and between any two of its trajectories, shrinks at
  least at the rate ``eps_k``): a tip pushed off the path is pulled back while
  it moves on, ``eps_k`` being a fraction ``contraction`` of the rate ``lambda_k``
  at which the demonstrations approach their targets. Across each component's
  direction of motion ``t_k`` the contraction can be asked to be stronger,
  at least ``across * lambda_k`` (``A_k = A~_k - (across - contraction)
  lambda_k Q_k``, ``Q_k`` the projector across the motion,
  :func:`across_projectors`, ``A~_k`` under the constraint above): a tip
  pushed off the path then comes back before it has drawn much further.
- The ``A_k`` are fitted jointly, as the field evaluates them, by least
  squares of the demonstrated velocities against
  ``sum_k h_k(x_i) A_k (x_i - x*_k)`` with a ridge towards ``-lambda_k I`` (for
  the directions the data do not determine, e.g. across the path), under the
  constraint above: a convex program, solved here by accelerated projected
  gradient (FISTA); the projection onto the constraint is exact (the
  symmetric part's eigenvalues clipped at ``-eps_k``). ``tests/`` checks the
  solution against Drake's MathematicalProgram.

The mixture of a chained field is fitted on the positions and the arc
coordinate together (:func:`phase_features`), so each component covers one
stretch of the path even where the path passes near itself; the weights use
its marginal over the positions. The region gets a physical width
(:func:`transverse_floor`): the covariance across each component's direction
of motion is at least ``min_width**2``, so that demonstrations drawn on a
board make a tube, not a sheet.

numpy only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["arc_coordinates", "auto_component_count", "auto_min_width",
           "across_projectors", "chained_attractors",
           "fit_contracting_systems", "lookahead_targets", "phase_features", "transverse_floor"]

#: The region's minimum width of ``min_width="auto"``, as a fraction of the data's extent.
AUTO_WIDTH_FRACTION = 0.05
#: Component spacing of ``n_components="auto"``, as a fraction of the lookahead.
AUTO_SPACING_FRACTION = 0.3
#: Most components ``n_components="auto"`` gives.
AUTO_MAX_COMPONENTS = 60
#: Prior weight of the ridge towards ``-lambda_k I`` (relative to the data term).
_PRIOR_WEIGHT = 0.01


def _segments(groups, n):
    """(start, stop) index pairs of each demonstration (consecutive samples of a group)."""
    if groups is None:
        return [(0, n)]
    change = np.flatnonzero(np.diff(groups) != 0) + 1
    bounds = np.concatenate([[0], change, [n]])
    return list(zip(bounds[:-1], bounds[1:]))


def arc_coordinates(X, groups=None):
    """Arc length along each demonstration from its start, and its total.

    Parameters
    ----------
    X : ndarray, shape (N, d)
        Positions in time order within each demonstration.
    groups : ndarray of int, shape (N,), optional

    Returns
    -------
    s : ndarray, shape (N,)
        Arc coordinate of each sample [units of X].
    total : ndarray, shape (N,)
        The whole arc length of each sample's demonstration.
    """
    s = np.zeros(len(X))
    total = np.zeros(len(X))
    for a, b in _segments(groups, len(X)):
        seg = np.linalg.norm(np.diff(X[a:b], axis=0), axis=1)
        s[a:b] = np.concatenate([[0.0], np.cumsum(seg)])
        total[a:b] = s[b - 1]
    return s, total


def lookahead_targets(X, groups, lookahead):
    """The target of each sample: its demonstration's position ``lookahead`` further along.

    Where the lookahead reaches past the demonstration's end, the target is the
    skill's end: the mean of the demonstrations' last positions.

    Parameters
    ----------
    X : ndarray, shape (N, d)
        Positions in time order within each demonstration.
    groups : ndarray of int, shape (N,), optional
    lookahead : float
        [units of X].

    Returns
    -------
    T : ndarray, shape (N, d)
    phase : ndarray, shape (N,)
        The targets' arc coordinates, each demonstration's rescaled to the
        mean arc length (as :func:`phase_features`).
    """
    T = np.empty_like(X)
    phase = np.empty(len(X))
    _, mean_arc = phase_features(X, groups)
    segments = _segments(groups, len(X))
    end = np.mean([X[b - 1] for _, b in segments], axis=0)
    for a, b in segments:
        x = X[a:b]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
        ahead = np.minimum(s + lookahead, s[-1])
        for j in range(x.shape[1]):
            T[a:b, j] = np.interp(ahead, s, x[:, j])
        # Where the lookahead reaches the demonstration's end, the target is the
        # skill's end (the mean of the demonstrations' ends): every last component
        # then has the same attractor, wherever the tip enters them from.
        T[a:b][ahead >= s[-1]] = end
        phase[a:b] = ahead / s[-1] * mean_arc if s[-1] > 0 else 0.0
    return T, phase


def phase_features(X, groups):
    """``[X, s']``: the positions and the arc coordinate rescaled to the mean arc length.

    Each demonstration's arc coordinate is divided by its own length and
    multiplied by the mean length, so the same phase of every demonstration
    has the same coordinate [units of X]. A mixture on these features covers
    the path stretch by stretch.

    Returns
    -------
    Z : ndarray, shape (N, d + 1)
    mean_arc : float
    """
    s, total = arc_coordinates(X, groups)
    mean_arc = float(np.mean(np.unique(total))) if groups is not None else float(total[0])
    phase = np.divide(s, total, out=np.zeros_like(s), where=total > 0)
    return np.column_stack([X, phase * mean_arc]), mean_arc


def auto_min_width(X) -> float:
    """``min_width="auto"``: :data:`AUTO_WIDTH_FRACTION` of the data's extent (largest range)."""
    return AUTO_WIDTH_FRACTION * float(np.max(np.ptp(X, axis=0)))


def auto_component_count(mean_arc: float, lookahead: float) -> int:
    """``n_components="auto"``: one component per :data:`AUTO_SPACING_FRACTION` lookahead of arc."""
    if not lookahead > 0:
        return 1
    k = math.ceil(mean_arc / (AUTO_SPACING_FRACTION * lookahead))
    return int(min(max(k, 1), AUTO_MAX_COMPONENTS))


def transverse_floor(covariances, directions, min_width: float):
    """Covariances widened to at least ``min_width**2`` across each component's motion.

    ``S_k + min_width**2 (I - t_k t_k^T)``, ``t_k`` the unit direction of
    component k's mean velocity (isotropic where that is zero).

    Parameters
    ----------
    covariances : ndarray, shape (K, d, d)
    directions : ndarray, shape (K, d)
        Mean velocities (any length).
    min_width : float
        [units of the positions].

    Returns
    -------
    ndarray, shape (K, d, d)
    """
    return covariances + min_width ** 2 * across_projectors(directions, still=1.0)


def _project_contracting(A, eps):
    """The nearest (Frobenius) ``A_k`` with ``A_k + A_k^T <= -2 eps_k I`` (A (K, d, d))."""
    S = 0.5 * (A + np.swapaxes(A, 1, 2))
    w, U = np.linalg.eigh(S)
    w = np.minimum(w, -eps[:, None])
    return (A - S) + np.einsum("kij,kj,klj->kil", U, w, U)


def chained_attractors(H, T, target_phase, component_phase, means):
    """Each component's attractor: the weighted mean of its samples' targets, never behind
    the next component along the path.

    Where the targets' mean phase falls behind the next component's (at a
    sharp corner, where the targets are shortened), the attractor is the next
    component's mean instead: no component pulls the tip back against its
    successor, which would make a spurious zero where they blend.

    Parameters
    ----------
    H : ndarray, shape (N, K)
        The weights at the samples.
    T : ndarray, shape (N, d)
        The samples' targets.
    target_phase : ndarray, shape (N,)
        The arc coordinate of each target (as ``component_phase``).
    component_phase : ndarray, shape (K,)
        Each component's mean arc coordinate, increasing.
    means : ndarray, shape (K, d)

    Returns
    -------
    ndarray, shape (K, d)
    """
    W = H.sum(axis=0)
    safe = np.where(W > 1e-12, W, 1.0)
    attractors = np.where((W > 1e-12)[:, None], (H.T @ T) / safe[:, None], means)
    phase = (H.T @ target_phase) / safe
    behind = np.zeros(len(W), dtype=bool)
    behind[:-1] = phase[:-1] < component_phase[1:]
    attractors[behind] = means[1:][behind[:-1]]
    return attractors


def across_projectors(directions, still: float = 0.0) -> np.ndarray:
    """Projectors (K, d, d) ``I - t_k t_k^T`` across each component's unit mean velocity
    ``t_k``; ``still * I`` for a component that does not move.

    Parameters
    ----------
    directions : ndarray, shape (K, d)
        Mean velocities (any length).
    still : float
        The multiple of I for a component whose mean velocity is zero.

    Returns
    -------
    ndarray, shape (K, d, d)
    """
    K, d = directions.shape
    norm = np.linalg.norm(directions, axis=1, keepdims=True)
    t = np.divide(directions, norm, out=np.zeros_like(directions), where=norm > 0)
    moving = (norm[:, 0] > 0)[:, None, None]
    return np.where(moving, np.eye(d)[None] - t[:, :, None] * t[:, None, :], still * np.eye(d))


def fit_contracting_systems(X, Xdot, T, H, contraction: float, *, attractors=None,
                            across: float = 0.0, across_space=None,
                            max_iter: int = 3000, tol: float = 1e-10):
    """The chained local systems: attractors from the targets, ``A_k`` by constrained least squares.

    Minimises ``sum_i |xdot_i - sum_k h_ik A_k (x_i - x*_k)|^2
    + rho sum_k W_k L_k^2 |A_k + lambda_k I|_F^2`` subject to
    ``A_k + A_k^T <= -2 eps_k I``, where ``x*_k = sum_i h_ik T_i / W_k``,
    ``W_k = sum_i h_ik``, ``lambda_k = sum_i h_ik |xdot_i| / sum_i h_ik |x_i -
    x*_k|`` (the rate at which the demonstrations approach the attractor),
    ``L_k`` the weighted mean distance to it, ``eps_k = contraction *
    lambda_k`` and ``rho`` = 0.01.

    Parameters
    ----------
    X, Xdot, T : ndarray, shape (N, d)
        Positions, velocities [units per second] and targets.
    H : ndarray, shape (N, K)
        The weights of the field's scheme at the samples.
    contraction : float
        ``eps_k / lambda_k``, in [0, 1].
    attractors : ndarray, shape (K, d), optional
        ``x*_k`` (e.g. from :func:`chained_attractors`); default the weighted
        mean of the targets.
    across : float
        With ``across_space``: in it each ``A_k`` contracts at least at
        ``across * lambda_k`` (``A_k = A~_k - (across - contraction) lambda_k
        Q_k``, the constraint above on ``A~_k``: still convex, the projection
        still exact); no effect unless ``across > contraction``.
    across_space : ndarray, shape (K, d, d), optional
        Orthogonal projectors ``Q_k`` (e.g. :func:`across_projectors`).
    max_iter : int
        FISTA iterations at most.
    tol : float
        Stop when an iteration changes the systems by less than ``tol``
        relative to their size.

    Returns
    -------
    A : ndarray, shape (K, d, d)
    b : ndarray, shape (K, d)
        ``-A_k x*_k``.
    attractors : ndarray, shape (K, d)
        ``x*_k`` (as given; by default the weighted mean of the targets, the
        mean position for a component no sample activates).
    rates : ndarray, shape (K,)
        ``lambda_k`` [1/s].
    """
    N, d = X.shape
    K = H.shape[1]
    W = H.sum(axis=0)
    active = W > 1e-12
    safe_W = np.where(active, W, 1.0)
    if attractors is None:
        attractors = np.where(active[:, None], (H.T @ T) / safe_W[:, None], X.mean(axis=0))
    offset = X[:, None, :] - attractors[None]                   # (N, K, d)
    dist = np.linalg.norm(offset, axis=2)
    mean_dist = np.where(active, np.sum(H * dist, axis=0) / safe_W, 1.0)
    rates = np.where(active, (H.T @ np.linalg.norm(Xdot, axis=1)) /
                     np.maximum(np.sum(H * dist, axis=0), 1e-300), 0.0)
    rates = np.maximum(rates, 1e-6)
    eps = contraction * rates
    # In across_space at least ``across * lambda_k``: A_k = A~_k + O_k with the fixed
    # O_k = -(across - contraction) lambda_k Q_k and A~_k constrained as above.
    O = np.zeros((K, d, d))
    if across_space is not None and across > contraction:
        O = -((across - contraction) * rates)[:, None, None] * np.asarray(across_space)
    theta_O = np.swapaxes(O, 1, 2).reshape(K * d, d)
    # Unknown Theta (K d, d), block k = A~_k^T; prediction F (Theta + Theta_O), F (N, K d).
    F = (H[:, :, None] * offset).reshape(N, K * d)
    G = F.T @ F
    C = F.T @ Xdot - G @ theta_O
    reg = np.repeat(_PRIOR_WEIGHT * W * mean_dist ** 2, d)
    prior = np.repeat(-rates, d)[:, None] * np.tile(np.eye(d), (K, 1)) - theta_O  # -lambda_k I
    step = 1.0 / (2.0 * (np.linalg.eigvalsh(G)[-1] + reg.max()) + 1e-300)

    def project(theta):
        A = np.swapaxes(theta.reshape(K, d, d), 1, 2)
        return np.swapaxes(_project_contracting(A, eps), 1, 2).reshape(K * d, d)

    theta = project(prior.copy())
    y, t = theta.copy(), 1.0
    for _ in range(max_iter):
        grad = 2.0 * (G @ y - C) + 2.0 * reg[:, None] * (y - prior)
        new = project(y - step * grad)
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        change = float(np.linalg.norm(new - theta))
        y = new + ((t - 1.0) / t_new) * (new - theta)
        theta, t = new, t_new
        if change <= tol * max(float(np.linalg.norm(theta)), 1e-300):
            break
    A = np.swapaxes(theta.reshape(K, d, d), 1, 2) + O
    A[~active] = 0.0
    b = -np.einsum("kij,kj->ki", A, attractors)
    return A, b, attractors, rates

"""Fitting a flow field's parts: the scale factor c, the local systems, the skill's ends.

- ``c`` minimises the corrected eq. (5) (docs/method.md, section 2)::

      L(c) = sum_i ( sum_k exp(-r2_ik / (2 c)) - 1 )^2

  over the demonstration positions: a geometric grid over the search
  interval, then a bounded scalar search around the grid's best point.
- ``A_k, b_k`` by weighted ridge least squares of ``xdot = A_k x + b_k`` on
  the demonstrations, the weight of sample i for component k being
  ``h_k(x_i)`` of the field's scheme (docs/method.md, section 3).

numpy and scipy only.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["REFERENCE_POINTS", "c_criterion", "demonstration_ends", "demonstration_summary", "fit_c",
           "fit_local_systems"]

#: Points of a skill's reference path (the demonstrations' mean path).
REFERENCE_POINTS = 100

#: Points of the geometric grid of the c search.
_C_GRID = 41


def c_criterion(r2, c):
    """The corrected eq. (5), ``L(c)``, from the squared Mahalanobis distances.

    Parameters
    ----------
    r2 : ndarray, shape (N, K)
        Squared Mahalanobis distances of the positions to the components.
    c : float or array, shape (M,)
        Scale factors.

    Returns
    -------
    float or ndarray, shape (M,)
    """
    c_arr = np.atleast_1d(np.asarray(c, dtype=float))
    out = np.array([np.sum((np.exp(-0.5 * r2 / ci).sum(axis=1) - 1.0) ** 2) for ci in c_arr])
    return out if np.ndim(c) else float(out[0])


def fit_c(r2, low: float, high: float) -> float:
    """The c in ``[low, high]`` that minimises :func:`c_criterion` (r2 of shape (N, K))."""
    grid = np.geomspace(low, high, _C_GRID)
    values = c_criterion(r2, grid)
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(lambda lc: c_criterion(r2, math.exp(lc)),
                          bounds=(math.log(a), math.log(b)), method="bounded",
                          options={"xatol": 1e-6})
    c = float(math.exp(res.x))
    return c if c_criterion(r2, c) <= values[i] else float(grid[i])


def fit_local_systems(X, Xdot, H, covariances, ridge: float):
    """Weighted ridge least squares of each ``xdot = A_k x + b_k``.

    Parameters
    ----------
    X, Xdot : ndarray, shape (N, d)
        Positions and velocities.
    H : ndarray, shape (N, K)
        Weight of each sample for each component.
    covariances : ndarray, shape (K, d, d)
        The components' covariances (a floor of the ridge penalty).
    ridge : float
        The penalty is ``ridge * trace(Cxx_k) / d``, ``Cxx_k`` the weighted
        position scatter of component k.

    Returns
    -------
    A : ndarray, shape (K, d, d)
    b : ndarray, shape (K, d)
        Zero for a component that no sample activates.
    """
    n, d = X.shape
    K = H.shape[1]
    A = np.zeros((K, d, d))
    b = np.zeros((K, d))
    for k in range(K):
        w = H[:, k]
        W = w.sum()
        if W <= 1e-12:
            # A component no training point activates commands nothing.
            continue
        mx = w @ X / W
        mv = w @ Xdot / W
        dx = X - mx
        dv = Xdot - mv
        Cxx = (dx * w[:, None]).T @ dx / W
        Cvx = (dv * w[:, None]).T @ dx / W
        lam = ridge * max(np.trace(Cxx) / d, np.trace(covariances[k]) / d * 1e-6)
        A[k] = np.linalg.solve(Cxx + lam * np.eye(d), Cvx.T).T
        b[k] = mv - A[k] @ mx
    return A, b


def demonstration_ends(X, groups=None):
    """Mean first and mean last position of the demonstrations.

    Parameters
    ----------
    X : ndarray, shape (N, d)
        Positions, in time order within each demonstration.
    groups : ndarray of int, shape (N,), optional
        The demonstration of each sample; without it, X is one demonstration.

    Returns
    -------
    start, end : ndarray, shape (d,) each
    """
    if groups is None:
        return X[0].copy(), X[-1].copy()
    _, first = np.unique(groups, return_index=True)
    _, last_reversed = np.unique(groups[::-1], return_index=True)
    last = len(groups) - 1 - last_reversed
    return X[first].mean(axis=0), X[last].mean(axis=0)


def demonstration_summary(X, Xdot, groups=None):
    """What a skill keeps of its demonstrations: ends, mean path and duration.

    Parameters
    ----------
    X : ndarray, shape (N, d)
        Positions, in time order within each demonstration.
    Xdot : ndarray, shape (N, d)
        Their velocities [units per second].
    groups : ndarray of int, shape (N,), optional
        The demonstration of each sample; without it, X is one demonstration.

    Returns
    -------
    start, end : ndarray, shape (d,) each
        Mean first and last positions.
    path : ndarray, shape (REFERENCE_POINTS, d)
        The mean path: each demonstration resampled at the same fractions of
        its arc length, averaged.
    paths : ndarray, shape (n_demonstrations, REFERENCE_POINTS, d)
        The demonstrations so resampled.
    duration : float
        Mean duration of the demonstrations [s]: the number of sample periods
        times the period, estimated as the median of ``|x_{i+1} - x_i| /
        |xdot_i|`` over the samples that move (faster than 10 % of the
        demonstration's peak speed); NaN if none moves.
    """
    start, end = demonstration_ends(X, groups)
    if groups is None:
        bounds = [(0, len(X))]
    else:
        change = np.flatnonzero(np.diff(groups) != 0) + 1
        edges = np.concatenate([[0], change, [len(X)]])
        bounds = list(zip(edges[:-1], edges[1:]))
    u = np.linspace(0.0, 1.0, REFERENCE_POINTS)
    paths, durations = [], []
    for a, b in bounds:
        x, v = X[a:b], Xdot[a:b]
        step = np.linalg.norm(np.diff(x, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(step)])
        frac = s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(s))
        paths.append(np.column_stack([np.interp(u, frac, x[:, j]) for j in range(x.shape[1])]))
        speed = np.linalg.norm(v[:-1], axis=1)
        moving = speed > 0.1 * max(float(speed.max(initial=0.0)), 1e-300)
        if np.any(moving) and b - a > 1:
            durations.append(float(np.median(step[moving] / speed[moving])) * (b - a - 1))
    duration = float(np.mean(durations)) if durations else math.nan
    paths = np.array(paths)
    return start, end, paths.mean(axis=0), paths, duration

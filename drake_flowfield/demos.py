"""Demonstrations: from sampled positions to the (X, Xdot) a FlowField learns.

A demonstration is an array of positions, shape (T_i, d), sampled either at a
constant period ``dt`` [s] or at given times ``t`` (T_i,) [s].

Differentiation (documented choice):

- constant period, ``smoothing_window=None``: second-order central
  differences (``numpy.gradient`` with ``edge_order=2``);
- constant period with ``smoothing_window=w`` (odd, >= polyorder + 2): a
  Savitzky-Golay filter of order ``polyorder`` over ``w`` samples gives both
  the smoothed positions and their derivative (``scipy.signal.savgol_filter``,
  ``mode="interp"``), i.e. a local least-squares polynomial fit, the standard
  low-pass differentiator for kinesthetic data;
- given times: second-order differences on the non-uniform grid
  (``numpy.gradient(x, t, edge_order=2)``); smoothing needs a constant period.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import savgol_filter

__all__ = ["demonstrations_to_xy", "differentiate"]


def _check_demo(demo, i, dim):
    try:
        a = np.asarray(demo, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"demos[{i}]: expected an array of numbers") from None
    if a.ndim != 2:
        raise ValueError(f"demos[{i}]: expected shape (T, d), got shape {a.shape}")
    if a.shape[0] < 3:
        raise ValueError(f"demos[{i}]: has {a.shape[0]} samples; at least 3 are needed to differentiate")
    if a.shape[1] < 1:
        raise ValueError(f"demos[{i}]: has no coordinates (shape {a.shape})")
    if dim is not None and a.shape[1] != dim:
        raise ValueError(f"demos[{i}]: has {a.shape[1]} coordinates, demos[0] has {dim}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"demos[{i}]: contains NaN or inf")
    return a


def differentiate(positions, dt=None, t=None, *, smoothing_window=None, polyorder=3):
    """Differentiate one demonstration.

    Parameters
    ----------
    positions : array, shape (T, d)
    dt : float, optional
        Constant sample period [s].
    t : array, shape (T,), optional
        Sample times [s], strictly increasing (instead of ``dt``).
    smoothing_window : int, optional
        Savitzky-Golay window in samples (odd); needs ``dt``.
    polyorder : int, default=3

    Returns
    -------
    X, Xdot : ndarray, shape (T, d) each
        (Smoothed) positions and velocities [units per second].
    """
    x = _check_demo(positions, 0, None)
    if (dt is None) == (t is None):
        raise ValueError("dt, t: give exactly one of the sample period dt and the sample times t")
    if dt is not None:
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: the sample period must be a finite number > 0, got {dt!r}")
        if smoothing_window is None:
            return x.copy(), np.gradient(x, float(dt), axis=0, edge_order=2)
        w = smoothing_window
        if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < polyorder + 2 or w % 2 == 0:
            raise ValueError(f"smoothing_window: must be an odd int >= polyorder + 2 = {polyorder + 2}, "
                             f"got {w!r}")
        if w > x.shape[0]:
            raise ValueError(f"smoothing_window: {w} samples is longer than the demonstration "
                             f"({x.shape[0]} samples)")
        xs = savgol_filter(x, w, polyorder, deriv=0, axis=0, mode="interp")
        v = savgol_filter(x, w, polyorder, deriv=1, delta=float(dt), axis=0, mode="interp")
        return xs, v
    tt = np.asarray(t, dtype=float).reshape(-1)
    if tt.shape[0] != x.shape[0]:
        raise ValueError(f"t: has {tt.shape[0]} times for {x.shape[0]} samples")
    if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0):
        raise ValueError("t: sample times must be finite and strictly increasing")
    if smoothing_window is not None:
        raise ValueError("smoothing_window: smoothing needs a constant sample period dt")
    return x.copy(), np.gradient(x, tt, axis=0, edge_order=2)


def demonstrations_to_xy(demos, dt=None, times=None, *, smoothing_window=None, polyorder=3):
    """Stack demonstrations into the positions and velocities a field learns.

    Parameters
    ----------
    demos : sequence of arrays, each shape (T_i, d)
        Positions of each demonstration.
    dt : float, optional
        Common constant sample period [s].
    times : sequence of arrays, each shape (T_i,), optional
        Sample times of each demonstration [s] (instead of ``dt``).
    smoothing_window, polyorder :
        See :func:`differentiate`.

    Returns
    -------
    X : ndarray, shape (sum T_i, d)
    Xdot : ndarray, shape (sum T_i, d)
    """
    if isinstance(demos, np.ndarray) and demos.ndim == 2:
        demos = [demos]
    try:
        demos = list(demos)
    except TypeError:
        raise ValueError("demos: expected a list of (T_i, d) arrays") from None
    if not demos:
        raise ValueError("demos: the list of demonstrations is empty")
    if times is not None:
        times = list(times)
        if len(times) != len(demos):
            raise ValueError(f"times: {len(times)} time arrays for {len(demos)} demonstrations")
    dim = None
    Xs, Vs = [], []
    for i, demo in enumerate(demos):
        a = _check_demo(demo, i, dim)
        dim = a.shape[1]
        try:
            x, v = differentiate(a, dt=dt, t=None if times is None else times[i],
                                 smoothing_window=smoothing_window, polyorder=polyorder)
        except ValueError as err:
            raise ValueError(f"demos[{i}]: {err}") from None
        Xs.append(x)
        Vs.append(v)
    return np.vstack(Xs), np.vstack(Vs)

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

import zipfile
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from drake_flowfield import _validate
from drake_flowfield._files import atomic_savez
from drake_flowfield._validate import InputError, points

__all__ = ["demonstrations_to_xy", "differentiate", "load_demonstrations", "save_demonstrations"]

#: Samples a demonstration needs to be differentiated (second-order differences).
_MIN_SAMPLES = 3


def _check_demo(demo, name, dim=None):
    """One demonstration as a finite (T, d) array, T >= 3, d = ``dim`` if given."""
    return points(demo, name, dim, min_rows=_MIN_SAMPLES,
                  dim_note=f"demos[0] has {dim} coordinates")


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
    x = _check_demo(positions, "positions")
    if (dt is None) == (t is None):
        raise InputError("dt, t: give exactly one of the sample period dt and the sample times t")
    if dt is not None:
        dt = _validate.positive_finite(dt, "dt", "the sample period")
        if smoothing_window is None:
            return x.copy(), np.gradient(x, dt, axis=0, edge_order=2)
        polyorder = _validate.integer(polyorder, "polyorder", 0)
        w = smoothing_window
        if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < polyorder + 2 or w % 2 == 0:
            raise InputError(f"smoothing_window: must be an odd int >= polyorder + 2 = {polyorder + 2}, "
                             f"got {w!r}")
        if w > x.shape[0]:
            raise InputError(f"smoothing_window: {w} samples is longer than the demonstration "
                             f"({x.shape[0]} samples)")
        xs = savgol_filter(x, w, polyorder, deriv=0, axis=0, mode="interp")
        v = savgol_filter(x, w, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
        return xs, v
    tt = _validate.increasing(t, "t", x.shape[0], what="sample times",
                              count_note="one per sample")
    if smoothing_window is not None:
        raise InputError("smoothing_window: smoothing needs a constant sample period dt")
    return x.copy(), np.gradient(x, tt, axis=0, edge_order=2)


def demonstrations_to_xy(demos, dt=None, times=None, *, smoothing_window=None, polyorder=3,
                         return_groups=False):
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
    return_groups : bool, default=False
        Also return the demonstration index of each sample.

    Returns
    -------
    X : ndarray, shape (sum T_i, d)
    Xdot : ndarray, shape (sum T_i, d)
    groups : ndarray of int, shape (sum T_i,)
        Only with ``return_groups``: ``i`` for the samples of ``demos[i]``
        (what :meth:`FlowField.fit <drake_flowfield.FlowField.fit>` takes as
        ``groups``).
    """
    if isinstance(demos, np.ndarray) and demos.ndim == 2:
        demos = [demos]
    try:
        demos = list(demos)
    except TypeError:
        raise InputError("demos: expected a list of (T_i, d) arrays") from None
    if not demos:
        raise InputError("demos: the list of demonstrations is empty")
    if times is not None:
        times = list(times)
        if len(times) != len(demos):
            raise InputError(f"times: {len(times)} time arrays for {len(demos)} demonstrations")
    dim = None
    Xs, Vs = [], []
    for i, demo in enumerate(demos):
        a = _check_demo(demo, f"demos[{i}]", dim)
        dim = a.shape[1]
        try:
            x, v = differentiate(a, dt=dt, t=None if times is None else times[i],
                                 smoothing_window=smoothing_window, polyorder=polyorder)
        except InputError as err:       # (named after the demonstration; a bug propagates)
            raise InputError(f"demos[{i}]: {err}") from None
        Xs.append(x)
        Vs.append(v)
    X, Xdot = np.vstack(Xs), np.vstack(Vs)
    if not return_groups:
        return X, Xdot
    return X, Xdot, np.repeat(np.arange(len(Xs)), [len(x) for x in Xs])


# --------------------------------------------------------------- files

def load_demonstrations(path):
    """Read demonstrations from a user's file.

    Formats
    -------
    ``.npz`` (``numpy.savez``; read with ``allow_pickle=False``)
        Arrays ``demo_0``, ``demo_1``, ... of shape (T_i, d), positions [m],
        and either a scalar ``dt`` [s] (constant period) or arrays ``t_0``,
        ``t_1``, ... of shape (T_i,) (sample times [s]).
    ``.csv``
        A header line ``demo,t,x1,...,xd`` (any coordinate names) and one row
        per sample: the demonstration's integer index, the sample time [s] and
        the d coordinates [m]. Rows of one demonstration are consecutive.

    Returns
    -------
    demos : list of ndarray, each shape (T_i, d)
    times : list of ndarray, each shape (T_i,)
        Sample times [s]; feed both to :func:`demonstrations_to_xy`
        (``times=``).

    Raises
    ------
    FileNotFoundError, InputError
        For a missing file, an unknown extension, or content that does not
        follow the format (the message says what).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demonstrations: no file at {str(path)!r}")
    ext = path.suffix.lower()
    if ext == ".npz":
        return _load_npz(path)
    if ext == ".csv":
        return _load_csv(path)
    raise InputError(f"{path}: unknown demonstration format {ext!r}; use .npz or .csv")


def _load_npz(path):
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as err:
        raise InputError(f"{path}: not a readable .npz file ({err})") from None
    demos, i = [], 0
    while f"demo_{i}" in arrays:
        demos.append(arrays[f"demo_{i}"])
        i += 1
    if not demos:
        raise InputError(f"{path}: holds no array demo_0 (expected demo_0, demo_1, ...)")
    extra = sorted(k for k in arrays if not (k.startswith("demo_") or k.startswith("t_") or k == "dt"))
    if extra:
        raise InputError(f"{path}: unexpected arrays {extra}")
    for j, d in enumerate(demos):
        if d.dtype.kind not in "fiu":
            raise InputError(f"{path}: demo_{j} is not numeric (dtype {d.dtype})")
        _check_demo(d, f"demos[{j}]", demos[0].shape[1] if demos[0].ndim == 2 else None)
    if "dt" in arrays:
        dt = arrays["dt"]
        if dt.shape != () or not np.isfinite(dt) or float(dt) <= 0:
            raise InputError(f"{path}: dt must be a positive scalar [s], got {dt!r}")
        times = [np.arange(len(d)) * float(dt) for d in demos]
    elif all(f"t_{j}" in arrays for j in range(len(demos))):
        times = [np.asarray(arrays[f"t_{j}"], dtype=float).reshape(-1) for j in range(len(demos))]
    else:
        raise InputError(f"{path}: needs a scalar dt or one array t_i per demonstration")
    for j, (d, t) in enumerate(zip(demos, times)):
        if len(t) != len(d):
            raise InputError(f"{path}: t_{j} has {len(t)} times for {len(d)} samples")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError(f"{path}: t_{j} must be finite and strictly increasing")
    return [np.asarray(d, dtype=float) for d in demos], times


def _load_csv(path):
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text CSV file") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    if len(numbered) < 2:
        raise InputError(f"{path}: needs a header line 'demo,t,x,...' and at least one row")
    header = [h.strip() for h in numbered[0][1].split(",")]
    if len(header) < 3 or header[0] != "demo" or header[1] != "t":
        raise InputError(f"{path}: the header must start with 'demo,t,' and name >= 1 coordinate, "
                         f"got {numbered[0][1]!r}")
    rows = []
    for line_no, ln in numbered[1:]:
        cells = ln.split(",")
        if len(cells) != len(header):
            raise InputError(f"{path}: line {line_no}: {len(cells)} values, the header names "
                             f"{len(header)}")
        row = []
        for name, cell in zip(header, cells):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line_no}, column {name!r}: {cell.strip()!r} "
                                 "is not a number") from None
            if not np.isfinite(value):
                raise InputError(f"{path}: line {line_no}, column {name!r}: {cell.strip()} "
                                 "(values must be finite)")
            row.append(value)
        rows.append(row)
    table = np.array(rows)
    ids = table[:, 0]
    if np.any(ids != np.round(ids)):
        raise InputError(f"{path}: the demo column must hold integers")
    demos, times = [], []
    starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]]))
    if len(set(ids[starts])) != len(starts):
        raise InputError(f"{path}: the rows of each demonstration must be consecutive")
    for a, b in zip(starts, list(starts[1:]) + [len(ids)]):
        t = table[a:b, 1]
        if np.any(np.diff(t) <= 0):
            raise InputError(f"{path}: times of demo {int(ids[a])} must be strictly increasing")
        demos.append(table[a:b, 2:])
        times.append(t)
        _check_demo(demos[-1], f"demos[{len(demos) - 1}]", demos[0].shape[1])
    return demos, times


def save_demonstrations(path, demos, dt=None, times=None):
    """Write demonstrations as ``.npz`` in the format :func:`load_demonstrations` reads."""
    arrays = {f"demo_{i}": np.asarray(d, dtype=float) for i, d in enumerate(demos)}
    if dt is not None:
        arrays["dt"] = np.float64(dt)
    elif times is not None:
        arrays.update({f"t_{i}": np.asarray(t, dtype=float) for i, t in enumerate(times)})
    # Written to a temporary file and renamed, so an existing file is never left half-written.
    atomic_savez(path, **arrays)

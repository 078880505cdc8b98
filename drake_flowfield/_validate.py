"""Argument checks shared by every layer (numpy only), and the error they raise.

:class:`InputError` is what a caller's bad input raises anywhere in the
package (a ValueError, so ``except ValueError`` still catches it); the
command line prints it as one line and exits with 2. Any other exception is a
bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import math
import numbers

import numpy as np


class InputError(ValueError):
    """Bad input from the caller: a wrong argument, file, shape or value, named in the message."""


#: How far from orthonormal a rotation matrix may be: the largest entry of
#: ``|R R^T - I|`` that :func:`rotation_matrix` accepts (a matrix typed with
#: six decimals passes; a scaled or sheared one does not).
ROTATION_TOLERANCE = 1e-6


def _number(value, name: str, expected: str) -> float:
    """``value`` as a float (anything ``float()`` takes but a bool), else InputError."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name}: expected {expected}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {expected}, got {value!r}") from None


def positive_finite(value, name: str, what: str | None = None) -> float:
    """``value`` as a float; InputError naming ``name`` unless it is a finite number > 0.

    ``what`` (e.g. ``"the sample period"``) says what the number is in the message.
    """
    if what is None:
        val = _number(value, name, "a positive finite number")
        if not (math.isfinite(val) and val > 0.0):
            raise InputError(f"{name}: must be finite and > 0, got {value!r}")
        return val
    message = f"{name}: {what} must be a finite number > 0, got {value!r}"
    try:
        val = _number(value, name, "")
    except InputError:
        raise InputError(message) from None
    if not (math.isfinite(val) and val > 0.0):
        raise InputError(message)
    return val


def nonnegative_finite(value, name: str) -> float:
    """``value`` as a float; InputError naming ``name`` unless it is a finite number >= 0."""
    val = _number(value, name, "a finite number >= 0")
    if not (math.isfinite(val) and val >= 0.0):
        raise InputError(f"{name}: must be a finite number >= 0, got {value!r}")
    return val


def fraction(value, name: str) -> float:
    """``value`` as a float; InputError naming ``name`` unless 0 < value < 1."""
    val = _number(value, name, "a number in (0, 1)")
    if not 0.0 < val < 1.0:
        raise InputError(f"{name}: must lie strictly between 0 and 1, got {value!r}")
    return val


def integer(value, name: str, minimum: int) -> int:
    """``value`` as an int; InputError naming ``name`` unless it is an int (not a bool)
    >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
            or value < minimum:
        raise InputError(f"{name}: must be an int >= {minimum}, got {value!r}")
    return int(value)


def writable_folder(path, name: str = "--out"):
    """``path`` as a Path, if it is a folder that exists and can be written in, or can be
    created (its nearest existing parent is a writable folder); InputError naming ``name``
    otherwise. Nothing is created."""
    import os
    from pathlib import Path

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{name}: {path} exists and is not a folder")
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{name}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{name}: cannot write in {existing} (permission denied)")
    return path


class OneLineArgumentParser(argparse.ArgumentParser):
    """An argparse parser that refuses bad arguments in one line,
    ``drake-flowfield: error: <command>: ... (see <prog> --help)``, exit status 2; the
    parsers of its subcommands are of this class too."""

    def error(self, message):
        import sys

        command = self.prog.replace("drake-flowfield", "").strip()
        print(f"drake-flowfield: error: {command + ': ' if command else ''}{message} "
              f"(see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def jobs_argument(text: str) -> int:
    """An argparse ``type`` for ``--jobs``: an integer >= 1, refused by the parser otherwise."""
    try:
        jobs = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if jobs < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {jobs}")
    return jobs


def n_components(value, name: str = "n_components", words=("bic",)):
    """A number of mixture components: an int >= 1, or one of ``words`` (``"bic"``: by BIC)."""
    if isinstance(value, str):
        if value in words:
            return value
    elif isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        if value < 1:
            raise InputError(f"{name}: must be >= 1, got {value}")
        return int(value)
    choices = " or ".join(repr(w) for w in words)
    raise InputError(f"{name}: expected an int >= 1 or {choices}, got {value!r}")


def time_interval(t_start, t_end, name: str) -> tuple[float, float]:
    """``(t_start, t_end)`` [s] as floats; InputError naming ``name`` unless both are finite
    numbers with ``t_end > t_start``."""
    try:
        t0, t1 = float(t_start), float(t_end)
    except (TypeError, ValueError):
        raise InputError(f"{name}: t_start and t_end must be numbers, got {t_start!r}, "
                         f"{t_end!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise InputError(f"{name}: t_start and t_end must be finite, got {t0}, {t1}")
    if not t1 > t0:
        raise InputError(f"{name}: needs t_end > t_start (a positive duration), got "
                         f"t_start={t0}, t_end={t1}")
    return t0, t1


def increasing(values, name: str, n: int, *, what: str = "values",
               count_note: str = "") -> np.ndarray:
    """``values`` as a new float array (n,) of finite, strictly increasing numbers.

    ``what`` names them in the message (``"sample times"``); ``count_note``
    says why there must be ``n`` (``"one per sample"``).
    """
    arr = _numeric(values, name, copy=True).reshape(-1)
    if arr.shape != (n,):
        note = f" ({count_note})" if count_note else ""
        raise InputError(f"{name}: expected {n} {what}{note}, got {arr.shape[0]}")
    not_finite = np.flatnonzero(~np.isfinite(arr))
    if not_finite.size:
        raise InputError(f"{name}: {what} must be finite and strictly increasing (not finite "
                         f"at index {not_finite[0]})")
    steps = np.flatnonzero(np.diff(arr) <= 0)
    if steps.size:
        i = steps[0]
        raise InputError(f"{name}: {what} must be finite and strictly increasing "
                         f"({float(arr[i + 1])!r} follows {float(arr[i])!r} at index {i + 1})")
    return arr


def ordered_pair(value, name: str, labels=("low", "high")) -> tuple[float, float]:
    """``value`` as two floats ``(lo, hi)`` with ``0 < lo < hi``; ``labels`` name them
    in the message."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a pair of numbers, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{name}: must be finite, got {value!r}")
    if not 0.0 < lo < hi:
        raise InputError(f"{name}: need 0 < {labels[0]} < {labels[1]}, got {value!r}")
    return lo, hi


def choice(value, name: str, options, what: str = "value") -> str:
    """``value`` if it is one of the strings ``options``, else InputError listing them."""
    if not (isinstance(value, str) and value in options):
        raise InputError(f"{name}: unknown {what} {value!r}; choose one of {', '.join(options)}")
    return value


def _numeric(X, name: str, copy: bool = False) -> np.ndarray:
    """``X`` as a float array: a new one with ``copy`` (never the caller's array), else
    possibly ``X`` itself."""
    try:
        return np.array(X, dtype=float) if copy else np.asarray(X, dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name}: expected an array of numbers, got non-numeric data "
                         f"({err})") from None


def _beyond(arr: np.ndarray, name: str, max_abs) -> None:
    if max_abs is not None and np.max(np.abs(arr)) > max_abs:
        raise InputError(f"{name}: coordinates beyond {max_abs:g} in magnitude are refused")


def points(X, name: str, d: int | None = None, *, min_rows: int = 1, max_abs=None,
           dim_note: str = "the fitted dimension") -> np.ndarray:
    """``X`` as a new float array of shape (N, d): N >= ``min_rows`` finite rows.

    The array returned is never the caller's (a later edit of ``X`` does not
    reach it), so it may be stored.

    Parameters
    ----------
    X : array-like, shape (N, d)
    name : str
        The argument's name, which starts every message.
    d : int, optional
        The number of columns required (any if None); ``dim_note`` says why
        in the message.
    min_rows : int, default=1
    max_abs : float, optional
        Largest magnitude allowed for a coordinate.

    Raises
    ------
    InputError
        Not numbers, not 2-D, empty, too few rows, the wrong number of
        columns, a NaN or an infinity, or a coordinate beyond ``max_abs``.
    """
    return _checked_points(_numeric(X, name, copy=True), name, d, min_rows, max_abs, dim_note)


def _checked_points(arr: np.ndarray, name: str, d, min_rows: int, max_abs,
                    dim_note: str) -> np.ndarray:
    """:func:`points`' checks of the float array ``arr``; returns it."""
    if arr.ndim != 2:
        raise InputError(f"{name}: expected a 2-D array of shape (N, d), got shape {arr.shape}")
    n, m = arr.shape
    if n == 0 or m == 0:
        raise InputError(f"{name}: the array is empty (shape {arr.shape}); expected (N, d) "
                         "with N, d >= 1")
    if n < min_rows:
        raise InputError(f"{name}: has {n} samples; at least {min_rows} are needed")
    if d is not None and m != d:
        raise InputError(f"{name}: expected {d} columns ({dim_note}), got {m}")
    if not np.all(np.isfinite(arr)):
        row, col = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name}: contains NaN or inf (first at row {row}, column {col})")
    _beyond(arr, name, max_abs)
    return arr


def points_or_point(X, name: str, d: int, *, max_abs=None,
                    dim_note: str = "the fitted dimension") -> tuple[np.ndarray, bool]:
    """Points (N, d) or one point (d,), as :func:`points` checks them (a new array).

    Returns
    -------
    arr : ndarray, shape (N, d)
        A single point as one row.
    single : bool
        Whether ``X`` was a single point (d,).
    """
    arr = _numeric(X, name, copy=True)
    if arr.ndim != 1:
        return _checked_points(arr, name, d, 1, max_abs, dim_note), False
    if arr.shape[0] != d:
        raise InputError(f"{name}: a single point must have shape ({d},), got shape "
                         f"{arr.shape}; pass several points as an array of shape (N, {d})")
    return _checked_points(arr[np.newaxis, :], name, d, 1, max_abs, dim_note), True


def vector(x, name: str, d: int, *, max_abs=None) -> np.ndarray:
    """``x`` as a new float array of shape (d,) of finite numbers, checked cheaply (the
    control loop calls this at every step).

    The array returned is never the caller's (a later edit of ``x`` does not
    reach it), so it may be stored.

    Raises
    ------
    InputError
        Not numbers, another shape, a NaN or an infinity, or a coordinate
        beyond ``max_abs``.
    """
    arr = _numeric(x, name, copy=True)
    if arr.shape != (d,):
        raise InputError(f"{name}: expected shape ({d},), got shape {arr.shape}")
    vals = arr.tolist()
    if not math.isfinite(sum(vals)):          # (a NaN or an inf makes the sum non-finite)
        if not all(map(math.isfinite, vals)):
            raise InputError(f"{name}: contains NaN or inf")
        largest = math.inf                    # finite entries whose sum overflows
    elif max_abs is None:
        return arr
    else:
        largest = max(map(abs, vals))
    if max_abs is not None and largest > max_abs:
        raise InputError(f"{name}: coordinates beyond {max_abs:g} in magnitude are refused")
    return arr


def same_shape(a: np.ndarray, b: np.ndarray, name: str, other: str) -> None:
    """InputError naming ``name`` unless ``a`` has the shape of ``b`` (named ``other``)."""
    if a.shape != b.shape:
        raise InputError(f"{name}: shape {a.shape} does not match {other}'s shape {b.shape}")


def labels(values, name: str, n: int) -> np.ndarray:
    """``values`` as an int array of shape (n,): one integer label per sample."""
    arr = np.asarray(values)
    if arr.shape != (n,):
        raise InputError(f"{name}: expected shape ({n},), one label per sample, got shape "
                         f"{arr.shape}")
    integral = arr.dtype.kind in "iu" or (
        arr.dtype.kind == "f" and bool(np.all(np.isfinite(arr))) and bool(np.all(arr == np.round(arr))))
    if not integral:
        raise InputError(f"{name}: expected integer labels, got {arr.dtype} values")
    return arr.astype(int)


def spd_matrix(value, name: str, n: int = 3) -> np.ndarray:
    """A scalar, an (n,) diagonal or an (n, n) matrix as a symmetric positive definite (n, n).

    Raises
    ------
    InputError
        Naming ``name``: another shape, not finite, not symmetric, or not
        positive definite.
    """
    arr = _numeric(value, name)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise InputError(f"{name}: expected a scalar, a ({n},) diagonal or a ({n}, {n}) matrix, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: must be finite")
    if not np.allclose(arr, arr.T, rtol=1e-9, atol=1e-12):
        raise InputError(f"{name}: must be symmetric")
    eigenvalues = np.linalg.eigvalsh(arr)
    if np.min(eigenvalues) <= 0.0:
        raise InputError(f"{name}: must be positive definite, eigenvalues {eigenvalues}")
    return 0.5 * (arr + arr.T)


def rotation_matrix(value, name: str) -> np.ndarray:
    """``value`` as a new (3, 3) rotation matrix, else InputError naming ``name``.

    Accepted: finite, orthonormal to :data:`ROTATION_TOLERANCE` (every entry
    of ``R R^T - I`` within 1e-6) and of determinant +1 (no reflection). The
    matrix is returned as given, not re-orthonormalised.
    """
    R = _numeric(value, name, copy=True)
    if R.shape != (3, 3):
        raise InputError(f"{name}: expected a (3, 3) rotation matrix, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise InputError(f"{name}: expected a (3, 3) rotation matrix, got NaN or inf entries")
    if np.max(np.abs(R @ R.T - np.eye(3))) > ROTATION_TOLERANCE or np.linalg.det(R) < 0:
        raise InputError(f"{name}: expected a (3, 3) rotation matrix (orthonormal to "
                         f"{ROTATION_TOLERANCE:g}, determinant +1)")
    return R


def square_matrix(value, name: str, m: int | None = None) -> np.ndarray:
    """``value`` as a new C-contiguous float array (m, m) of finite numbers (any m >= 1 if
    ``m`` is None), else InputError naming ``name``."""
    arr = _numeric(value, name, copy=True)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0 or \
            (m is not None and arr.shape[0] != m):
        size = "(m, m)" if m is None else f"({m}, {m})"
        raise InputError(f"{name}: expected a square {size} matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or inf")
    return np.ascontiguousarray(arr)


def box(lo, hi, d: int, name: str = "lo, hi") -> tuple[np.ndarray, np.ndarray]:
    """Opposite corners ``lo``, ``hi`` of a box as new float arrays (d,) with ``hi > lo`` in
    every coordinate, else InputError naming ``name``."""
    lo = _numeric(lo, name, copy=True).reshape(-1)
    hi = _numeric(hi, name, copy=True).reshape(-1)
    if lo.shape != (d,) or hi.shape != (d,):
        raise InputError(f"{name}: expected shape ({d},) (the field's dimension), "
                         f"got {lo.shape} and {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise InputError(f"{name}: the box corners must be finite")
    if not np.all(hi > lo):
        raise InputError(f"{name}: need hi > lo in every coordinate, got lo={lo}, hi={hi}")
    return lo, hi

"""The field's batch evaluation: weights, velocity (eq. 1) and acceleration at N points.

The formulas (docs/method.md, sections 1 and 4)::

    xdot_d(x)  = sum_k h_k(x) (A_k x + b_k)
    xddot_d(x) = sum_k [ (dh_k/dt) (A_k x + b_k) + h_k(x) A_k xdot ]

with the weights and their rates of :mod:`drake_flowfield.learning.weighting`.
:class:`FieldArrays` holds what the evaluation reads, computed once from the
learned arrays: the K precisions and local systems are stacked side by side,
so that ``x @ precisions_stacked`` (N, K d) has block k equal to ``S_k^-1 x``
(the precisions are symmetric) and ``x @ systems_stacked`` has block k equal
to ``A_k x``: one matrix product per term instead of K small ones.

The single point of the control loop goes through the compiled kernel
:func:`drake_flowfield.learning._field_kernel.field_point` instead, which
takes the same arrays.

:class:`FieldEvaluationMixin` is the public evaluation API of a fitted field
(``velocity``, ``acceleration``, ``weights``, ... of
:class:`~drake_flowfield.FlowField`), with the checks of its arguments and the
upkeep of the caches. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.utils.validation import check_is_fitted

from drake_flowfield import _numba, _validate
from drake_flowfield._validate import InputError
from drake_flowfield.learning._field_kernel import SCHEMES, field_point
from drake_flowfield.learning.rollout import integrate
from drake_flowfield.learning.weighting import (gate_constants, precisions_and_half_log_det,
                                                squared_mahalanobis, weights_and_parts,
                                                weights_rate)

__all__ = ["MAX_ABS_COORD", "FieldArrays", "FieldEvaluationMixin", "evaluate"]

#: Positions farther than this from the origin (in data units) are refused:
#: squares of such numbers approach float overflow, and no robot task lives
#: there (1e12 m is about seven times the Earth-Sun distance).
MAX_ABS_COORD = 1e12

# Points are evaluated in blocks of this many to bound memory (N x K x d).
_BLOCK = 8192


def _read_only(arr) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class FieldArrays:
    """The arrays the evaluation reads, derived from a field's learned arrays (read-only).

    Attributes
    ----------
    means : ndarray, shape (K, d)
        ``mu_k``.
    precisions : ndarray, shape (K, d, d)
        ``S_k^-1``.
    half_log_det : ndarray, shape (K,)
        ``log det(S_k)^(1/2)``.
    inv_c : ndarray, shape (K,)
        ``1 / c_k``.
    gate_r2 : tuple of float
        ``(r_in^2, r_out^2 - r_in^2)`` of the gate radii.
    precisions_stacked : ndarray, shape (d, K d)
        Column block k is ``S_k^-1``.
    precision_means : ndarray, shape (K, d)
        ``S_k^-1 mu_k``.
    systems_stacked : ndarray, shape (d, K d)
        Column block k is ``A_k^T``.
    offsets_stacked : ndarray, shape (K d,)
        The ``b_k`` one after the other.
    """

    means: np.ndarray
    precisions: np.ndarray
    half_log_det: np.ndarray
    inv_c: np.ndarray
    gate_r2: tuple
    precisions_stacked: np.ndarray
    precision_means: np.ndarray
    systems_stacked: np.ndarray
    offsets_stacked: np.ndarray

    @classmethod
    def from_learned(cls, means, covariances, A, b, component_c, gate_radii) -> "FieldArrays":
        """Compute the arrays from ``means_`` (K, d), ``covariances_`` (K, d, d), ``A_``
        (K, d, d), ``b_`` (K, d), ``component_c_`` (K,) and the gate radii (r_in, r_out)."""
        K, d = np.shape(means)
        precisions, half_log_det = precisions_and_half_log_det(covariances)
        A = np.asarray(A, dtype=float)
        return cls(
            means=means,
            precisions=_read_only(precisions),
            half_log_det=_read_only(half_log_det),
            inv_c=_read_only(1.0 / np.asarray(component_c, dtype=float)),
            gate_r2=gate_constants(gate_radii),
            precisions_stacked=_read_only(precisions.transpose(2, 0, 1).reshape(d, K * d)),
            precision_means=_read_only(np.einsum("kde,ke->kd", precisions, means)),
            systems_stacked=_read_only(A.transpose(2, 0, 1).reshape(d, K * d)),
            offsets_stacked=_read_only(np.asarray(b, dtype=float).reshape(K * d)))

    def kernel_arguments(self, weighting: str) -> tuple:
        """The arguments of :func:`~drake_flowfield.learning._field_kernel.field_point`
        after ``x, xdot, along_own``, for the scheme ``weighting``."""
        return (self.means, self.precisions_stacked, self.precision_means, self.systems_stacked,
                self.offsets_stacked, self.inv_c, self.half_log_det, *self.gate_r2,
                SCHEMES[weighting])


def evaluate(arrays: FieldArrays, weighting: str, X, Xdot=None, *, along_own=False):
    """Weights, velocity and acceleration at the points X.

    Parameters
    ----------
    arrays : FieldArrays
    weighting : {"independent", "gmm", "gated"}
    X : ndarray, shape (N, d)
        Positions, validated.
    Xdot : ndarray, shape (N, d), optional
        Velocities along which to differentiate.
    along_own : bool
        Differentiate along the field's own velocity instead (Xdot ignored).

    Returns
    -------
    H : ndarray, shape (N, K)
    V : ndarray, shape (N, d)
        [units of X per second].
    Acc : ndarray, shape (N, d), or None
        [units of X per second squared]; None unless ``Xdot`` is given or
        ``along_own``.
    """
    N, d = X.shape
    K = arrays.means.shape[0]
    H = np.empty((N, K))
    V = np.empty((N, d))
    want_acc = along_own or Xdot is not None
    Acc = np.empty((N, d)) if want_acc else None
    for start in range(0, N, _BLOCK):
        sl = slice(start, min(start + _BLOCK, N))
        x = X[sl]
        n = x.shape[0]
        diff = x[:, None, :] - arrays.means                                      # (n, K, d)
        Pd = (x @ arrays.precisions_stacked).reshape(n, K, d) - arrays.precision_means  # S^-1 (x - mu)
        r2 = np.einsum("nkd,nkd->nk", diff, Pd)
        f = (x @ arrays.systems_stacked + arrays.offsets_stacked).reshape(n, K, d)  # A_k x + b_k
        h, parts = weights_and_parts(r2, weighting, arrays.inv_c, arrays.half_log_det,
                                     arrays.gate_r2)
        v = np.matmul(h[:, None, :], f)[:, 0, :]
        H[sl] = h
        V[sl] = v
        if not want_acc:
            continue
        xd = v if along_own else Xdot[sl]
        dr2 = 2.0 * np.matmul(Pd, xd[:, :, None])[:, :, 0]                      # d(r2)/dt
        dh = weights_rate(h, parts, dr2, weighting, arrays.inv_c)
        Axd = (xd @ arrays.systems_stacked).reshape(n, K, d)
        Acc[sl] = np.matmul(dh[:, None, :], f)[:, 0, :] + np.matmul(h[:, None, :], Axd)[:, 0, :]
    return H, V, Acc


def _gate_key(gate_radii):
    """The gate radii as a tuple of floats (their values, not the object that holds them:
    an in-place edit of a list is noticed), or None if they are not numbers."""
    try:
        return tuple(float(r) for r in gate_radii)
    except (TypeError, ValueError):
        return None


class FieldEvaluationMixin:
    """The evaluation API of a fitted flow field, mixed into :class:`~drake_flowfield.FlowField`.

    It reads the learned arrays ``means_``, ``covariances_``, ``A_``, ``b_``,
    ``component_c_``, ``dim_``, the parameters ``weighting`` and
    ``gate_radii``, the fitted scheme ``weighting_`` and gate radii
    ``gate_radii_``, and the estimator's ``_check_params()``; :meth:`_prepare`
    computes the caches (:class:`FieldArrays`) from them.
    """

    # ------------------------------------------------------------- caches
    #: The learned arrays the evaluation caches are computed from.
    _CACHED_FROM = ("means_", "covariances_", "component_c_", "A_", "b_")

    def _prepare(self):
        """Compute the evaluation caches (:class:`FieldArrays`) from the learned arrays,
        and remember which arrays they came from: a reassigned array is noticed by
        identity (the learned arrays are made read-only, so they cannot change in place).

        Raises
        ------
        InputError
            If a parameter set after the fit is invalid, ``weighting`` is not
            the scheme the local systems were fitted under, or (gated scheme)
            ``gate_radii`` are not the radii they were fitted under.
        """
        self._check_params()          # (they may have been set after the fit)
        if self.weighting != self.weighting_:
            raise InputError(
                f"weighting: the local systems were fitted under {self.weighting_!r} weights "
                f"and do not carry over to {self.weighting!r} weights: fit the field again "
                f"with weighting={self.weighting!r}, or set weighting back to "
                f"{self.weighting_!r}")
        gate = _gate_key(self.gate_radii)
        fitted_gate = tuple(self.__dict__.get("gate_radii_", gate))
        if self.weighting_ == "gated" and gate != fitted_gate:
            raise InputError(
                f"gate_radii: the local systems were fitted under gated weights with gate "
                f"radii {fitted_gate} and do not carry over to {gate}: fit the field again "
                f"with gate_radii={gate}, or set gate_radii back to {fitted_gate}")
        self._freeze()
        self._arrays = FieldArrays.from_learned(
            self.means_, self.covariances_, self.A_, self.b_, self.component_c_,
            _validate.ordered_pair(self.gate_radii, "gate_radii"))
        self._kernel_arguments = self._arrays.kernel_arguments(self.weighting)
        self._prepared_for = self._current_arrays()
        # The caches also depend on these parameters (the scheme, the gate radii's values).
        self._prepared_params = (self.weighting, gate)

    def _is_prepared(self) -> bool:
        attrs = self.__dict__
        held = attrs.get("_prepared_for")
        if held is None:
            return False
        get = attrs.get          # (written out: this runs at every control step)
        return (held[0] is get("means_") and held[1] is get("covariances_")
                and held[2] is get("component_c_") and held[3] is get("A_")
                and held[4] is get("b_")
                and attrs.get("_prepared_params") == (self.weighting,
                                                      _gate_key(self.gate_radii)))

    def _current_arrays(self) -> tuple:
        """The arrays the caches were computed from, as they are now (None if unset)."""
        return tuple(self.__dict__.get(name) for name in self._CACHED_FROM)

    def __setstate__(self, state):
        """After a copy or unpickling: the learned arrays read-only again, the caches
        recomputed at the first evaluation.

        (numpy gives copies writable arrays, while the caches' identity check
        would still pass, so an in-place edit of a copy would go unnoticed.)
        """
        super().__setstate__(state)
        if "gate_radii_" not in self.__dict__ and "means_" in self.__dict__:
            self.gate_radii_ = _gate_key(self.gate_radii)     # pickled before gate_radii_
        self._freeze()
        self.__dict__.pop("_prepared_for", None)

    def _freeze(self):
        """Make the learned arrays read-only (edits must reassign them)."""
        for name in self._CACHED_FROM:
            arr = getattr(self, name, None)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)

    def _check_fitted(self):
        check_is_fitted(self, ["means_", "A_"])
        if not self._is_prepared():
            self._prepare()

    # ----------------------------------------------------------- evaluate
    def _squared_mahalanobis(self, X):
        return squared_mahalanobis(X, self.means_, self._arrays.precisions)

    def _evaluate(self, X, Xdot=None, *, along_own=False):
        """Weights (N, K), velocity (N, d), acceleration (N, d) or None, at validated X
        (:func:`~drake_flowfield.learning.evaluation.evaluate`)."""
        return evaluate(self._arrays, self.weighting, X, Xdot, along_own=along_own)

    def _points(self, X, name="X"):
        """Check fitted; X as validated points (N, d), and whether it was one point (d,)."""
        self._check_fitted()
        return _validate.points_or_point(X, name, self.dim_, max_abs=MAX_ABS_COORD,
                                         dim_note="the field's dimension")

    def velocity_acceleration_weights(self, x, xdot=None):
        """Velocity, acceleration and weights at one point: the control loop's path.

        Equal (to rounding) to ``velocity(x)``, ``acceleration(x, xdot)`` (or
        along ``velocity(x)`` when ``xdot`` is None) and ``weights(x)``, in one
        pass by the field kernel
        (:func:`drake_flowfield.learning._field_kernel.field_point`, compiled
        by numba; uncompiled where numba is missing or fails), with only a
        cheap check of the point.

        Parameters
        ----------
        x : array, shape (d,)
            Position.
        xdot : array, shape (d,), optional
            Velocity along which to differentiate; default the field's own
            velocity at x.

        Returns
        -------
        v : ndarray, shape (d,)
        a : ndarray, shape (d,)
        h : ndarray, shape (K,)

        Raises
        ------
        InputError
            If x or xdot is not a finite (d,) array, or a coordinate of x is
            beyond 1e12 in magnitude.
        """
        if not self._is_prepared():
            self._check_fitted()     # (the full check once; then only a cheap one)
        x = _validate.vector(x, "x", self.dim_, max_abs=MAX_ABS_COORD)
        along_own = xdot is None
        xd = x if along_own else _validate.vector(xdot, "xdot", self.dim_)
        return _numba.call(field_point, x, xd, along_own, *self._kernel_arguments)

    def weights(self, X):
        """The weights ``h_k(x)`` of the field's scheme.

        Parameters
        ----------
        X : array, shape (N, d) or (d,)

        Returns
        -------
        H : ndarray, shape (N, K) or (K,)
        """
        X, single = self._points(X)
        H = self._evaluate(X)[0]
        return H[0] if single else H

    def velocity(self, X):
        """The commanded velocity, eq. (1).

        Parameters
        ----------
        X : array, shape (N, d) or (d,)
            Positions.

        Returns
        -------
        Xdot : ndarray, shape (N, d) or (d,)
            Velocities [units of X per second].
        """
        X, single = self._points(X)
        V = self._evaluate(X)[1]
        return V[0] if single else V

    def acceleration(self, X, Xdot):
        """The exact time derivative of eq. (1) along the velocity ``Xdot``.

        Parameters
        ----------
        X : array, shape (N, d) or (d,)
            Positions.
        Xdot : array, same shape as X
            Velocities along which to differentiate (the field's own velocity
            for the acceleration of its flow).

        Returns
        -------
        Xddot : ndarray, shape (N, d) or (d,)
        """
        X, single = self._points(X)
        Xdot, _ = _validate.points_or_point(Xdot, "Xdot", self.dim_, max_abs=MAX_ABS_COORD,
                                            dim_note="the field's dimension")
        _validate.same_shape(Xdot, X, "Xdot", "X")
        A = self._evaluate(X, Xdot)[2]
        return A[0] if single else A

    def velocity_and_acceleration(self, X):
        """Velocity and the acceleration of the field's own flow (along itself).

        Returns
        -------
        V, Acc : ndarray, shape (N, d) or (d,) each
        """
        X, single = self._points(X)
        _, V, Acc = self._evaluate(X, along_own=True)
        return (V[0], Acc[0]) if single else (V, Acc)

    def mahalanobis(self, X):
        """Mahalanobis distance of each point to each component (covariances_).

        Returns
        -------
        R : ndarray, shape (N, K) or (K,)
        """
        X, single = self._points(X)
        R = np.sqrt(np.maximum(self._squared_mahalanobis(X), 0.0))
        return R[0] if single else R

    def rollout(self, x0, dt, n_steps, *, method="rk4"):
        """Integrate the field from ``x0`` with a fixed step
        (:func:`~drake_flowfield.learning.rollout.integrate`).

        Parameters
        ----------
        x0 : array, shape (d,)
            Start position.
        dt : float
            Step [s], > 0.
        n_steps : int
            Number of steps, >= 0.
        method : {"rk4", "euler"}
            Classical fourth-order Runge-Kutta (default) or explicit Euler.

        Returns
        -------
        path : ndarray, shape (n_steps + 1, d)
            ``path[0] = x0``. Coordinates are clipped to 1e12 in magnitude
            (a diverging gmm rollout stays finite).
        """
        x, _ = self._points(np.asarray(x0, dtype=float).reshape(-1), "x0")
        return integrate(lambda p: self._evaluate(p)[1], x, dt, n_steps, method,
                         bound=MAX_ABS_COORD)

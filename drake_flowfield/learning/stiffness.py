"""Stiffness and damping from the covariances of the active components.

The paper (section I, after Calinon et al. 2010, its reference [6]) notes that
the impedance can be taken from the covariances of the Gaussians: stiff where
the demonstrations agree, compliant where they vary. Its experiments, and the
default of this package, use constant gains; this module is the option.

For component k with covariance ``Sigma_k = U diag(lambda) U^T``::

    K_k = U diag(clip(k_max * lambda_min / lambda_i, k_min, k_max)) U^T

so K_k is ``k_max`` along the direction in which the demonstrations vary
least and softer (down to ``k_min``) along the directions in which they vary
more. At a point x with weights ``h_k(x)`` (any scheme), with
``a = min(sum_k h_k, 1)`` and ``w_k = h_k / sum_k h_k``::

    K(x) = (1 - a) K_0 + a sum_k w_k K_k
    D(x) = (D_0 / sqrt(K_0)) K(x)^(1/2)

K(x) is a convex combination of symmetric positive definite matrices, hence
symmetric positive definite, with eigenvalues in ``[min(k_min, K_0),
max(k_max, K_0)]``; far from every component (all weights zero) it is the
constant ``K_0``. D keeps the constant gains' damping ratio for a given mass
along each principal direction of K (``D = 2 zeta sqrt(K m)`` with ``zeta``
that of ``K_0``, ``D_0``), and is symmetric positive definite too.

numpy only (no Drake): :class:`drake_flowfield.robot.systems.FlowFieldSource`
evaluates it once per field period.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield._validate import InputError, positive_finite

__all__ = ["CovarianceGains", "component_stiffness"]


def component_stiffness(covariances, k_min: float, k_max: float) -> np.ndarray:
    """Per-component stiffness (K, d, d) [N/m] from covariances (K, d, d) [m^2].

    ``K_k = U diag(clip(k_max lambda_min / lambda_i, k_min, k_max)) U^T`` with
    ``Sigma_k = U diag(lambda) U^T``: symmetric, eigenvalues in [k_min, k_max].
    """
    k_min, k_max = positive_finite(k_min, "k_min"), positive_finite(k_max, "k_max")
    if k_min > k_max:
        raise InputError(f"k_min: must be <= k_max, got k_min={k_min} > k_max={k_max}")
    S = np.asarray(covariances, dtype=float)
    if S.ndim != 3 or S.shape[1] != S.shape[2]:
        raise InputError(f"covariances: expected shape (K, d, d), got {S.shape}")
    if not np.all(np.isfinite(S)):
        raise InputError("covariances: contain NaN or inf")
    lam, U = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
    if np.any(lam <= 0):
        raise InputError("covariances: must be positive definite")
    k = np.clip(k_max * lam[:, :1] / lam, k_min, k_max)
    K = np.einsum("kij,kj,klj->kil", U, k, U)
    return 0.5 * (K + np.swapaxes(K, 1, 2))


class CovarianceGains:
    """Translational stiffness and damping from a fitted field's covariances.

    Parameters
    ----------
    field : FlowField
        Fitted (``covariances_`` (K, 3, 3) [m^2]).
    k_min, k_max : float, default 500, 3000
        Softest and stiffest component stiffness [N/m].
    K_default, D_default : float, default 1500, 120
        The constant gains used where no component is active [N/m, N s/m]
        (the controller's defaults); they also set the damping ratio.

    Attributes
    ----------
    component_K_ : ndarray, shape (K, 3, 3)
        Per-component stiffness [N/m].
    """

    def __init__(self, field, k_min=500.0, k_max=3000.0, K_default=1500.0, D_default=120.0):
        cov = getattr(field, "covariances_", None)
        if cov is None:
            raise InputError("field: has no covariances_ (is the FlowField fitted?)")
        self.k_min, self.k_max = positive_finite(k_min, "k_min"), positive_finite(k_max, "k_max")
        self.K_default = positive_finite(K_default, "K_default")
        self.D_default = positive_finite(D_default, "D_default")
        self.component_K_ = component_stiffness(cov, self.k_min, self.k_max)
        if self.component_K_.shape[1] != 3:
            raise InputError(f"field: the covariances are {self.component_K_.shape[1]}-D, "
                             "the arm's task space is 3-D")
        self._K0 = self.K_default * np.eye(3)
        self._c = self.D_default / math.sqrt(self.K_default)

    @property
    def n_components(self) -> int:
        return int(self.component_K_.shape[0])

    def gains(self, weights):
        """K (3, 3) [N/m] and D (3, 3) [N s/m] for weights (K,) of one point.

        Raises
        ------
        InputError
            If weights is not a finite (K,) array of values >= 0.
        """
        h = np.asarray(weights, dtype=float).reshape(-1)
        if h.shape != (self.n_components,):
            raise InputError(f"weights: expected shape ({self.n_components},), got {h.shape}")
        if not math.isfinite(h.sum()) or np.any(h < 0):
            raise InputError("weights: must be finite and >= 0")
        total = float(h.sum())
        if total <= 0.0:
            K = self._K0
        else:
            a = min(total, 1.0)
            K = (1.0 - a) * self._K0 + (a / total) * np.tensordot(h, self.component_K_, 1)
            K = 0.5 * (K + K.T)
        lam, U = np.linalg.eigh(K)
        D = (U * (self._c * np.sqrt(lam))) @ U.T
        return K, 0.5 * (D + D.T)

"""Gaussian mixture regression (GMR), the classic baseline for flow fields.

A Gaussian mixture is fitted to the joint samples ``z = [x, xdot]`` (full
covariances, EM), and the velocity is its conditional mean given the
position (Calinon et al. 2007; Khansari-Zadeh and Billard 2011, eq. 7-10):

    xdot(x) = sum_k h_k(x) (mu_v,k + S_vx,k S_xx,k^-1 (x - mu_x,k))
    h_k(x)  = pi_k N(x; mu_x,k, S_xx,k) / sum_i pi_i N(x; mu_x,i, S_xx,i)

The responsibilities ``h_k`` are computed from log-densities with a
log-sum-exp, so they stay finite (and sum to one) kilometres away from the
data; there the field is the affine regression of the nearest component in
the Mahalanobis sense, and keeps moving. That is the behaviour the flow
field's independent and gated weights are designed to avoid.

No Drake import: the benchmark runs without it.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from drake_flowfield import _validate
from drake_flowfield.learning.mixture import (check_mixture_params, component_candidates,
                                              search_components)
from drake_flowfield.learning.rollout import integrate

__all__ = ["GMRField"]


class GMRField(BaseEstimator):
    """Velocity field by Gaussian mixture regression over ``[x, xdot]``.

    Parameters
    ----------
    n_components : int or "bic", default 8
        Number of Gaussians K, or ``"bic"`` to choose K in
        ``1..max_components`` by the Bayesian information criterion of the
        joint mixture.
    random_state : int, default 0
        Seed of EM's k-means initialisation.
    max_components : int, default 15
        Largest K searched when ``n_components="bic"``.
    reg_covar : float, default 1e-6
        Added to the diagonal of every joint covariance (data units squared).
    n_init : int, default 1
        EM restarts (the best likelihood is kept).
    max_iter : int, default 200
        EM iterations per restart.

    Attributes
    ----------
    n_components_ : int
        The K used.
    dim_ : int
        Dimension d of the position (and of the velocity).
    priors_ : array, shape (K,)
        Mixing weights pi_k.
    means_ : array, shape (K, d)
        Position means mu_x,k (units of x).
    covariances_ : array, shape (K, d, d)
        Position covariances S_xx,k (units of x squared): the position
        marginals, used by :meth:`mahalanobis`.
    velocity_means_ : array, shape (K, d)
        Velocity means mu_v,k (units of xdot).
    regression_ : array, shape (K, d, d)
        S_vx,k S_xx,k^-1 (units of xdot per unit of x).
    joint_means_ : array, shape (K, 2d)
    joint_covariances_ : array, shape (K, 2d, 2d)
    bic_ : float
        BIC of the chosen joint mixture.
    bic_scores_ : dict of int to float
        BIC of every K tried (only the chosen K when n_components is an int).
    """

    def __init__(
        self,
        n_components=8,
        random_state=0,
        max_components=15,
        reg_covar=1e-6,
        n_init=1,
        max_iter=200,
    ):
        self.n_components = n_components
        self.random_state = random_state
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.max_iter = max_iter

    # ------------------------------------------------------------------ fit
    def fit(self, X, Xdot):
        """Fit the joint mixture.

        Parameters
        ----------
        X : array, shape (N, d)
            Demonstration positions.
        Xdot : array, shape (N, d)
            Demonstration velocities at those positions.

        Returns
        -------
        self : GMRField
        """
        check_mixture_params(self.n_components, self.max_components, self.reg_covar,
                             self.n_init, self.max_iter)
        X = _validate.points(X, "X")
        Xdot = _validate.points(Xdot, "Xdot")
        _validate.same_shape(Xdot, X, "Xdot", "X")
        n, d = X.shape
        Z = np.hstack([X, Xdot])
        # (EM, scikit-learn's GaussianMixture batched: drake_flowfield.learning.mixture)
        gm, self.bic_scores_ = search_components(
            Z, component_candidates(self.n_components, self.max_components, n, per_component=1),
            reg_covar=self.reg_covar, n_init=self.n_init, max_iter=self.max_iter,
            random_state=self.random_state)
        k = gm.n_components
        self.bic_ = self.bic_scores_[k]
        self.n_components_ = k
        self.dim_ = d
        self.priors_ = gm.weights_.copy()
        self.joint_means_ = gm.means_.copy()
        self.joint_covariances_ = gm.covariances_.copy()
        self.means_ = gm.means_[:, :d].copy()
        self.velocity_means_ = gm.means_[:, d:].copy()
        S_xx = gm.covariances_[:, :d, :d]
        S_vx = gm.covariances_[:, d:, :d]
        self.covariances_ = S_xx.copy()
        # S_vx S_xx^-1 = (S_xx^-1 S_xv)^T, S_xx symmetric positive definite.
        self.regression_ = np.transpose(
            np.linalg.solve(S_xx, np.transpose(S_vx, (0, 2, 1))), (0, 2, 1)
        )
        L = np.linalg.cholesky(S_xx)
        self._chol_inv = np.linalg.inv(L)  # (K, d, d), L^-1
        self._log_norm = (
            np.log(self.priors_)
            - np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)
            - 0.5 * d * np.log(2.0 * np.pi)
        )
        return self

    # -------------------------------------------------------------- predict
    def _points(self, X, name="X") -> np.ndarray:
        """Check fitted; X as validated positions (N, d)."""
        if not hasattr(self, "n_components_"):
            raise NotFittedError("GMRField is not fitted yet: call fit(X, Xdot) first")
        return _validate.points(X, name, self.dim_)

    def mahalanobis(self, X) -> np.ndarray:
        """Mahalanobis distance of each point to each position marginal.

        Parameters
        ----------
        X : array, shape (N, d)
            Positions.

        Returns
        -------
        dist : array, shape (N, K)
            sqrt((x - mu_x,k)^T S_xx,k^-1 (x - mu_x,k)), dimensionless.
        """
        return np.sqrt(self._mahalanobis_sq(self._points(X)))

    def _mahalanobis_sq(self, X: np.ndarray, diff: np.ndarray | None = None) -> np.ndarray:
        if diff is None:
            diff = X[:, None, :] - self.means_[None, :, :]  # (N, K, d)
        white = np.einsum("kij,nkj->nki", self._chol_inv, diff)
        return np.sum(white * white, axis=2)

    def weights(self, X) -> np.ndarray:
        """Responsibilities h_k(x) of the position marginals.

        Parameters
        ----------
        X : array, shape (N, d)
            Positions.

        Returns
        -------
        h : array, shape (N, K)
            Non-negative, each row sums to one (also far from the data).
        """
        return self._weights(self._points(X))

    def _weights(self, X: np.ndarray, diff: np.ndarray | None = None) -> np.ndarray:
        log_p = self._log_norm[None, :] - 0.5 * self._mahalanobis_sq(X, diff)
        # Log-sum-exp normalisation: subtract the row maximum before exp, so
        # the largest term is exp(0) = 1 however far the point is.
        log_p -= np.max(log_p, axis=1, keepdims=True)
        h = np.exp(log_p)
        h /= np.sum(h, axis=1, keepdims=True)
        return h

    def velocity(self, X) -> np.ndarray:
        """Conditional mean velocity E[xdot | x].

        Parameters
        ----------
        X : array, shape (N, d)
            Positions.

        Returns
        -------
        Xdot : array, shape (N, d)
            Velocities (units of the training velocities).
        """
        return self._velocity(self._points(X))

    def _velocity(self, X: np.ndarray) -> np.ndarray:
        diff = X[:, None, :] - self.means_[None, :, :]
        h = self._weights(X, diff)
        local = self.velocity_means_[None] + np.einsum("kij,nkj->nki", self.regression_, diff)
        return np.einsum("nk,nki->ni", h, local)

    def rollout(self, x0, dt, n_steps) -> np.ndarray:
        """Integrate the field with explicit Euler steps.

        Parameters
        ----------
        x0 : array, shape (d,)
            Start position.
        dt : float
            Step [s], > 0.
        n_steps : int
            Number of steps, >= 0.

        Returns
        -------
        path : array, shape (n_steps + 1, d)
            ``path[0] = x0``, ``path[i+1] = path[i] + dt * xdot(path[i])``.
        """
        x0 = self._points(np.reshape(np.asarray(x0, dtype=float), (1, -1)), "x0")
        return integrate(self._velocity, x0, dt, n_steps, "euler")

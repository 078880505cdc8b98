"""Gaussian mixture EM with full covariances, batched over the components.

The algorithm of scikit-learn's ``GaussianMixture(covariance_type="full")``,
step for step: the k-means initialisation (``sklearn.cluster.KMeans``, one
run, the same random stream), the same E and M steps, the same ``reg_covar``
on the diagonals, the same stopping rule (the change of the mean
log-likelihood below ``tol``), the best of ``n_init`` runs, and the same BIC.
What differs is the arithmetic, written for the low dimensions of flow fields
(d = 2 to 6) and thousands of samples. Each sample's quadratic features
``phi(z) = [z z^T, z, 1]`` (N, d^2 + d + 1) are formed once per fit; then

- the E step is one matrix product ``phi @ Q`` (Q holds every component's
  precision, precision times mean and log-normaliser), giving all N x K
  weighted log-densities at once, and one exponential of that array (the
  responsibilities and the log-likelihood both come from it);
- the M step is one matrix product ``resp^T @ phi``: every component's count,
  first and second moments, hence its mean and covariance
  ``E[z z^T] - mu mu^T``.

sklearn loops over the K components in both steps. The moment form rounds
differently from sklearn's centred sums, by about ``eps |mu_k|^2
trace(S_k^-1)`` relative to a covariance (moments about the data's mean);
where that could exceed about 1e-10 (a tight component far from the others)
an iteration uses centred sums, batched the same way; so the results are
scikit-learn's to rounding, with the same iteration counts (the tests compare
them). Like sklearn, a best run that did not converge gives a
``ConvergenceWarning``.

:func:`search_components` fits every candidate K and keeps the one of least
BIC; :func:`component_candidates` and :func:`check_mixture_params` are the
checks the estimators built on it share.

No Drake import.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils import check_random_state

from drake_flowfield import _validate
from drake_flowfield._validate import InputError

__all__ = ["GaussianMixtureFit", "check_mixture_params", "component_candidates",
           "fit_gaussian_mixture", "search_components"]

_LOG_2PI = math.log(2.0 * math.pi)

_ILL_DEFINED = (
    "Fitting the mixture model failed because some components have ill-defined empirical "
    "covariance (for instance caused by singleton or collapsed samples). Try to decrease "
    "the number of components, increase reg_covar, or scale the input data.")


@dataclass(frozen=True)
class GaussianMixtureFit:
    """A fitted Gaussian mixture (full covariances), as :func:`fit_gaussian_mixture` returns it.

    Attributes
    ----------
    weights_ : ndarray, shape (K,)
        Mixing proportions (sum 1).
    means_ : ndarray, shape (K, d)
    covariances_ : ndarray, shape (K, d, d)
        Symmetric positive definite, ``reg_covar`` included.
    precisions_cholesky_ : ndarray, shape (K, d, d)
        ``L_k^-T`` where ``covariances_[k] = L_k L_k^T``.
    lower_bound_ : float
        Mean log-likelihood per sample at the last E step of the best run.
    n_iter_ : int
        EM iterations of the best run.
    converged_ : bool
        Whether the best run met ``tol`` within ``max_iter``.
    """

    weights_: np.ndarray
    means_: np.ndarray
    covariances_: np.ndarray
    precisions_cholesky_: np.ndarray
    lower_bound_: float
    n_iter_: int
    converged_: bool

    @property
    def n_components(self) -> int:
        return int(self.means_.shape[0])

    def _e_step(self, Z):
        """log p(z_n) (N,) and the responsibilities (K, N) of samples Z (N, d)."""
        Z = _validate.points(Z, "Z", self.means_.shape[1])
        c = self.weights_ @ self.means_              # (moments about the mixture's mean)
        means = self.means_ - c
        exact = _needs_centred_sums(means, self.precisions_cholesky_)
        Zc = Z - c
        return _e_step(Zc, None if exact else _features(Zc), self.weights_, means,
                       self.precisions_cholesky_, exact)

    def score_samples(self, Z) -> np.ndarray:
        """Log-density (N,) of each sample under the mixture."""
        return self._e_step(Z)[0]

    def predict_proba(self, Z) -> np.ndarray:
        """Responsibilities (N, K): the posterior probability of each component for each sample."""
        return self._e_step(Z)[1].T

    def score(self, Z) -> float:
        """Mean log-density per sample (sklearn's ``GaussianMixture.score``)."""
        return float(np.mean(self.score_samples(Z)))

    def n_parameters(self) -> int:
        """Free parameters: K d (d + 1) / 2 covariance, K d mean, K - 1 weight."""
        K, d = self.means_.shape
        return int(K * d * (d + 1) // 2 + K * d + K - 1)

    def bic(self, Z) -> float:
        """Bayesian information criterion on Z: ``-2 N score(Z) + n_parameters log N``."""
        Z = _validate.points(Z, "Z", self.means_.shape[1])
        n = Z.shape[0]
        return float(-2.0 * self.score(Z) * n + self.n_parameters() * math.log(n))


def fit_gaussian_mixture(Z, n_components: int, *, reg_covar: float = 1e-6, n_init: int = 1,
                         max_iter: int = 100, tol: float = 1e-3,
                         random_state=None) -> GaussianMixtureFit:
    """EM for a K-component Gaussian mixture with full covariances.

    Same parameters and defaults as scikit-learn's ``GaussianMixture`` with
    ``covariance_type="full"`` and ``init_params="kmeans"``; the same fit to
    rounding for the same ``random_state``.

    Parameters
    ----------
    Z : array, shape (N, d)
        Samples, finite; N >= max(2, n_components).
    n_components : int
        K >= 1.
    reg_covar : float, default=1e-6
        Added to every covariance's diagonal (>= 0).
    n_init : int, default=1
        Runs from successive k-means initialisations; the one with the largest
        final lower bound is kept.
    max_iter : int, default=100
        EM iterations per run (>= 0; 0 keeps the k-means start, as sklearn).
    tol : float, default=1e-3
        Stop when the mean log-likelihood changes by less than this (>= 0).
    random_state : int, RandomState or None
        Seeds the k-means initialisations.

    Returns
    -------
    GaussianMixtureFit

    Raises
    ------
    InputError
        For bad arguments, or a covariance that is not positive definite
        during EM (collapsed components), with scikit-learn's message.
    """
    K = _validate.integer(n_components, "n_components", 1)
    n_init = _validate.integer(n_init, "n_init", 1)
    max_iter = _validate.integer(max_iter, "max_iter", 0)
    reg_covar = _validate.nonnegative_finite(reg_covar, "reg_covar")
    tol = _validate.nonnegative_finite(tol, "tol")
    Z = _validate.points(Z, "Z")
    n = Z.shape[0]
    if n < 2 or n < K:
        raise InputError(f"Z: {n} samples are too few for {K} components "
                         f"(need at least max(2, n_components))")
    rng = check_random_state(random_state)
    # Moments about the data's mean (EM is shift-equivariant): the moment form
    # of the covariances then rounds like a centred sum, wherever the data lie.
    center = Z.mean(axis=0)
    Zc = Z - center
    phi = _features(Zc)
    best = None
    for _ in range(n_init):
        labels = KMeans(n_clusters=K, n_init=1, random_state=rng).fit(Z).labels_  # as sklearn
        resp_T = np.zeros((K, n))
        resp_T[labels, np.arange(n)] = 1.0
        nk, means, covariances = _m_step(Zc, phi, resp_T, reg_covar, exact=True)
        weights = nk / n
        prec_chol = _precision_cholesky(covariances)
        lower_bound = -math.inf
        converged = False
        n_iter = 0
        for n_iter in range(1, max_iter + 1):
            previous = lower_bound
            exact = _needs_centred_sums(means, prec_chol)
            log_prob_norm, resp_T = _e_step(Zc, phi, weights, means, prec_chol, exact)
            nk, means, covariances = _m_step(Zc, phi, resp_T, reg_covar, exact)
            weights = nk / nk.sum()
            prec_chol = _precision_cholesky(covariances)
            lower_bound = float(np.mean(log_prob_norm))
            if abs(lower_bound - previous) < tol:
                converged = True
                break
        # (sklearn keeps the last run when max_iter = 0, the best otherwise)
        if best is None or max_iter == 0 or lower_bound > best.lower_bound_:
            best = GaussianMixtureFit(weights, means + center, covariances, prec_chol,
                                      lower_bound, n_iter, converged)
    if not best.converged_ and max_iter > 0:
        warnings.warn("Best performing initialization did not converge. Try different init "
                      "parameters, or increase max_iter, tol, or check for degenerate data.",
                      ConvergenceWarning, stacklevel=2)
    return best


# ------------------------------------------------------------------ steps
def _features(Z):
    """phi (N, d^2 + d + 1): each sample's ``[vec(z z^T), z, 1]``."""
    n, d = Z.shape
    return np.hstack([(Z[:, :, None] * Z[:, None, :]).reshape(n, d * d), Z, np.ones((n, 1))])


#: Above this ``max_k |mu_k|^2 trace(S_k^-1)`` (means about the data's mean),
#: the moment form would lose more than about 1e-10 of a covariance to
#: rounding (a tight component far from the others): centred sums instead.
_CANCELLATION_LIMIT = 1e6


def _needs_centred_sums(means, prec_chol) -> bool:
    trace_prec = np.einsum("kij,kij->k", prec_chol, prec_chol)        # trace(S_k^-1)
    return bool(np.max(np.einsum("kd,kd->k", means, means) * trace_prec) > _CANCELLATION_LIMIT)


def _e_step(Zc, phi, weights, means, prec_chol, exact):
    """log p(z_n) (N,) and the responsibilities (K, N), by features or by centred residuals."""
    if not exact:
        return _log_prob_norm_and_resp(phi, weights, means, prec_chol)
    # sklearn's form, batched: the whitened residuals (z - mu_k) L_k^-T of every component.
    K, d = means.shape
    n = Zc.shape[0]
    P = prec_chol.transpose(1, 0, 2).reshape(d, K * d)
    Y = (Zc @ P).reshape(n, K, d) - np.einsum("kd,kde->ke", means, prec_chol)
    log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)
    weighted = (-0.5 * (d * _LOG_2PI + np.einsum("nkd,nkd->kn", Y, Y))
                + (log_det + np.log(weights))[:, None])
    top = weighted.max(axis=0)
    E = np.exp(weighted - top)
    total = E.sum(axis=0)
    return np.log(total) + top, E / total


def _m_step(Zc, phi, resp_T, reg_covar, exact):
    """M step from the responsibilities, transposed (K, N): counts nk (K,), means (K, d),
    covariances (K, d, d); by moments (one product with phi) or by centred sums."""
    K, d = resp_T.shape[0], Zc.shape[1]
    if exact:
        nk = resp_T.sum(axis=1) + 10.0 * np.finfo(float).eps
        means = (resp_T @ Zc) / nk[:, None]
        diff = Zc[None, :, :] - means[:, None, :]                      # (K, N, d)
        covariances = np.matmul((diff * resp_T[:, :, None]).transpose(0, 2, 1), diff) \
            / nk[:, None, None]
    else:
        moments = resp_T @ phi                  # (K, d^2 + d + 1): sum r zz^T, sum r z, sum r
        nk = moments[:, -1] + 10.0 * np.finfo(float).eps
        means = moments[:, d * d:d * d + d] / nk[:, None]
        covariances = moments[:, :d * d].reshape(K, d, d) / nk[:, None, None] \
            - means[:, :, None] * means[:, None, :]
    covariances[:, np.arange(d), np.arange(d)] += reg_covar
    return nk, means, covariances


def _precision_cholesky(covariances):
    """``L_k^-T`` (K, d, d) for ``covariances[k] = L_k L_k^T``."""
    try:
        L = np.linalg.cholesky(covariances)
    except np.linalg.LinAlgError:
        raise InputError(_ILL_DEFINED) from None
    eye = np.broadcast_to(np.eye(covariances.shape[1]), covariances.shape)
    return np.linalg.solve(L, eye).transpose(0, 2, 1)


def _log_prob_norm_and_resp(phi, weights, means, prec_chol):
    """E step: log p(z_n) (N,) and the responsibilities, transposed (K, N).

    ``log(w_k N(z; mu_k, S_k)) = phi(z) . q_k`` with q_k holding
    ``-S_k^-1 / 2``, ``S_k^-1 mu_k`` and ``-mu_k^T S_k^-1 mu_k / 2 -
    d log(2 pi) / 2 + log det(L_k^-T) + log w_k``.
    """
    K, d = means.shape
    precision = prec_chol @ prec_chol.transpose(0, 2, 1)                  # S_k^-1
    prec_mu = np.einsum("kde,ke->kd", precision, means)
    log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)
    Q = np.empty((d * d + d + 1, K))
    Q[:d * d] = -0.5 * precision.reshape(K, d * d).T
    Q[d * d:d * d + d] = prec_mu.T
    Q[-1] = (-0.5 * np.einsum("kd,kd->k", means, prec_mu) - 0.5 * d * _LOG_2PI + log_det
             + np.log(weights))
    # (K, N): the reductions over the components then run along whole rows.
    weighted = Q.T @ phi.T
    top = weighted.max(axis=0)
    E = np.exp(weighted - top)
    total = E.sum(axis=0)
    return np.log(total) + top, E / total


# ------------------------------------------------------------- K by BIC
def check_mixture_params(n_components, max_components, reg_covar, n_init, max_iter,
                         words=("bic",)) -> None:
    """The checks of an estimator's mixture parameters (InputError naming the bad one).

    ``n_components`` an int >= 1 or ``"bic"``, ``max_components`` and
    ``n_init`` ints >= 1, ``max_iter`` an int >= 0, ``reg_covar`` a finite
    number >= 0.
    """
    _validate.n_components(n_components, words=words)
    _validate.integer(max_components, "max_components", 1)
    _validate.nonnegative_finite(reg_covar, "reg_covar")
    _validate.integer(n_init, "n_init", 1)
    _validate.integer(max_iter, "max_iter", 0)


def component_candidates(n_components, max_components: int, n_samples: int,
                         per_component: int) -> list[int]:
    """The numbers of components K to try: ``[n_components]``, or ``1 .. max_components`` for
    ``"bic"``, none with fewer than ``per_component`` samples per component.

    Raises
    ------
    InputError
        If the samples are too few for the K asked for, or for one component.
    """
    if n_components == "bic":
        k_max = min(int(max_components), n_samples // per_component)
        if k_max < 1:
            raise InputError(f"X: {n_samples} samples are too few to fit even one component "
                             f"(need >= {per_component})")
        return list(range(1, k_max + 1))
    k = int(n_components)
    if n_samples < per_component * k:
        raise InputError(f"X: {n_samples} samples are too few for n_components={k} (need at "
                         f"least {per_component * k}, {per_component} per component)")
    return [k]


def search_components(Z, candidates, *, quiet: bool = False, **fit_params):
    """Fit a mixture for each K of ``candidates``; keep the one of least BIC.

    Parameters
    ----------
    Z : ndarray, shape (N, d)
        Samples.
    candidates : sequence of int
        The numbers of components to try.
    quiet : bool, default=False
        Do not warn when EM does not converge.
    **fit_params
        Passed to :func:`fit_gaussian_mixture`.

    Returns
    -------
    best : GaussianMixtureFit
        The first candidate of least BIC.
    bic_scores : dict of int to float
        The BIC on Z of every candidate.
    """
    best, scores = None, {}
    for k in candidates:
        with warnings.catch_warnings():
            if quiet:
                warnings.simplefilter("ignore", ConvergenceWarning)
            gm = fit_gaussian_mixture(Z, k, **fit_params)
        scores[k] = float(gm.bic(Z))
        if best is None or scores[k] < scores[best.n_components]:
            best = gm
    return best, scores

"""The weights ``h_k(x)`` of the three schemes and their time derivatives, vectorised.

For N points and K components, from the squared Mahalanobis distances
``r2[n, k] = (x_n - mu_k)^T S_k^-1 (x_n - mu_k)`` (docs/method.md, section 1):

``"independent"`` (eq. 4)
    ``h_k = exp(-r2_k / (2 c_k))``, in [0, 1], 1 at ``mu_k``; it depends on
    component k alone.
``"gmm"`` (eq. 2, without mixing priors, as printed)
    ``h_k = N(x; mu_k, S_k) / sum_i N(x; mu_i, S_i)``, computed from
    ``log N = -r2 / 2 - log det(S)^(1/2)`` (+ a constant) with the row's
    maximum subtracted first, so the weights stay finite and sum to 1 however
    far the point is.
``"gated"``
    ``h_k = h_k^gmm g`` with the gate ``g = 1 - prod_k (1 - s_k)``;
    ``s_k = 1 - smoothstep5((r2_k - r_in^2) / (r_out^2 - r_in^2))`` is 1
    within ``r_in`` and 0 beyond ``r_out`` Mahalanobis units of component k,
    and C2 in between.

The time derivative along a velocity ``xdot`` needs only
``dr2_k/dt = 2 (S_k^-1 (x - mu_k)) . xdot`` (docs/method.md, section 4).

The single-point form of the same formulas, in loops that numba compiles, is
:func:`drake_flowfield.learning._field_kernel.field_point`; both take the
smoothstep from :mod:`drake_flowfield._smoothstep`. numpy only (no Drake import).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield import _libm
from drake_flowfield._smoothstep import smoothstep_array
from drake_flowfield._validate import InputError

__all__ = ["WEIGHTINGS", "gate", "gate_constants", "precisions_and_half_log_det",
           "smoothstep5", "squared_mahalanobis", "weights", "weights_and_parts", "weights_rate"]

#: The weighting schemes of a flow field.
WEIGHTINGS = ("independent", "gmm", "gated")


# ------------------------------------------------------------ geometry
def precisions_and_half_log_det(covariances):
    """Precisions ``S_k^-1`` (K, d, d) and ``log det(S_k)^(1/2)`` (K,) of covariances (K, d, d).

    Raises
    ------
    InputError
        If a covariance is not symmetric positive definite.
    """
    cov = np.asarray(covariances, dtype=float)
    try:
        L = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise InputError("covariances_: a covariance is not symmetric positive definite") from None
    eye = np.broadcast_to(np.eye(cov.shape[1]), cov.shape)
    Linv = np.linalg.solve(L, eye)
    precisions = np.einsum("kji,kjl->kil", Linv, Linv)            # S_k^-1 = L^-T L^-1
    precisions = 0.5 * (precisions + np.swapaxes(precisions, 1, 2))
    return precisions, np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)


def squared_mahalanobis(X, means, precisions):
    """``r2[n, k] = (x_n - mu_k)^T S_k^-1 (x_n - mu_k)``, shape (N, K), of points X (N, d)."""
    diff = X[:, None, :] - means[None, :, :]
    return np.einsum("nkd,kde,nke->nk", diff, precisions, diff)


# ---------------------------------------------------------------- gate
def gate_constants(gate_radii) -> tuple[float, float]:
    """``(r_in^2, r_out^2 - r_in^2)`` from the gate radii ``(r_in, r_out)`` [Mahalanobis units]."""
    r_in, r_out = gate_radii
    return r_in ** 2, r_out ** 2 - r_in ** 2


#: ``smoothstep5(u) -> (s, ds)``: the quintic (C2) smoothstep ``6u^5 - 15u^4 + 10u^3`` of
#: u clipped to [0, 1], and its derivative, elementwise
#: (:func:`drake_flowfield._smoothstep.smoothstep_array`).
smoothstep5 = smoothstep_array


def gate(r2, gate_r2):
    """The gate and what its derivative needs, from r2 (N, K).

    Parameters
    ----------
    r2 : ndarray, shape (N, K)
    gate_r2 : tuple of float
        :func:`gate_constants` of the gate radii.

    Returns
    -------
    g : ndarray, shape (N,)
        ``1 - prod_k (1 - s_k)``.
    ds_dr2 : ndarray, shape (N, K)
        ``ds_k / d(r2_k)``.
    one_minus_s : ndarray, shape (N, K)
        ``1 - s_k``.
    """
    a2, span = gate_r2
    one_minus_s, dstep = smoothstep5((r2 - a2) / span)
    g = 1.0 - np.prod(one_minus_s, axis=1)
    return g, -dstep / span, one_minus_s


# ------------------------------------------------------------- weights
def weights_and_parts(r2, weighting, inv_c, half_log_det, gate_r2):
    """The weights h (N, K) of a scheme, and what :func:`weights_rate` needs.

    Parameters
    ----------
    r2 : ndarray, shape (N, K)
    weighting : {"independent", "gmm", "gated"}
    inv_c : ndarray, shape (K,)
        ``1 / c_k`` (the independent scheme).
    half_log_det : ndarray, shape (K,)
        ``log det(S_k)^(1/2)`` (the gmm and gated schemes).
    gate_r2 : tuple of float
        :func:`gate_constants` (the gated scheme).

    Returns
    -------
    h : ndarray, shape (N, K)
    parts : None, ndarray or tuple
        None (independent), the gmm weights (gmm), or the gmm weights, the
        gate (N, 1), ``ds_k/d(r2_k)`` and ``1 - s_k`` (gated).
    """
    if weighting == "independent":
        return _libm.exp(-0.5 * r2 * inv_c), None
    logp = -0.5 * r2 - half_log_det
    logp -= logp.max(axis=-1, keepdims=True)
    hg = _libm.exp(logp)
    hg /= hg.sum(axis=-1, keepdims=True)
    if weighting == "gmm":
        return hg, hg
    g, ds_dr2, one_minus_s = gate(r2, gate_r2)
    g = g[:, None]
    return hg * g, (hg, g, ds_dr2, one_minus_s)


def weights(r2, weighting, inv_c, half_log_det, gate_r2):
    """The weights h (N, K) alone (see :func:`weights_and_parts`)."""
    return weights_and_parts(r2, weighting, inv_c, half_log_det, gate_r2)[0]


def weights_rate(h, parts, dr2, weighting, inv_c):
    """The time derivative dh/dt (N, K) of the weights along a motion.

    Parameters
    ----------
    h, parts :
        What :func:`weights_and_parts` returned.
    dr2 : ndarray, shape (N, K)
        ``d(r2_k)/dt``.
    weighting : {"independent", "gmm", "gated"}
    inv_c : ndarray, shape (K,)

    Notes
    -----
    gmm: ``dh_k = h_k (dlogp_k - sum_j h_j dlogp_j)`` with ``dlogp = -dr2 / 2``.
    gated: ``dg = sum_k ds_k prod_{j != k} (1 - s_j)``, the products without
    k from prefix and suffix cumulative products (no division by 1 - s_k).
    """
    if weighting == "independent":
        return -0.5 * h * dr2 * inv_c
    dlogp = -0.5 * dr2
    if weighting == "gmm":
        return h * (dlogp - np.sum(h * dlogp, axis=-1, keepdims=True))
    hg, g, ds_dr2, one_minus_s = parts
    dhg = hg * (dlogp - np.sum(hg * dlogp, axis=-1, keepdims=True))
    ones = np.ones((one_minus_s.shape[0], 1))
    prefix = np.cumprod(np.hstack([ones, one_minus_s[:, :-1]]), axis=1)
    suffix = np.cumprod(np.hstack([ones, one_minus_s[:, :0:-1]]), axis=1)[:, ::-1]
    dg = np.sum((ds_dr2 * dr2) * prefix * suffix, axis=1)
    return dhg * g + hg * dg[:, None]

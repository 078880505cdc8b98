"""The flow field's formulas written plainly: the reference the fast forms are tested against.

One einsum per term, the gate's derivative by a product over the other
components (docs/method.md, sections 1 and 4); slow, and written apart from
the package's evaluation, which shares only the precisions of the covariances.
"""

import numpy as np

from drake_flowfield.learning.weighting import precisions_and_half_log_det


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (6.0 * u ** 2 - 15.0 * u + 10.0), 30.0 * u ** 2 * (u - 1.0) ** 2


def evaluate_reference(field, X, Xdot=None):
    """Weights (N, K), velocity (N, d) and, if Xdot (N, d) is given, acceleration (N, d).

    ``field`` is a fitted FlowField; X (N, d) positions.
    """
    X = np.asarray(X, dtype=float)
    prec, half_log_det = precisions_and_half_log_det(field.covariances_)
    inv_c = 1.0 / field.component_c_
    diff = X[:, None, :] - field.means_[None, :, :]                     # (N, K, d)
    Pd = np.einsum("kde,nke->nkd", prec, diff)                          # S^-1 (x - mu)
    r2 = np.einsum("nkd,nkd->nk", diff, Pd)
    f = np.einsum("kde,ne->nkd", field.A_, X) + field.b_[None]          # A_k x + b_k
    if field.weighting == "independent":
        h = np.exp(-0.5 * r2 * inv_c)
    else:
        logp = -0.5 * r2 - half_log_det[None, :]
        hg = np.exp(logp - logp.max(axis=1, keepdims=True))
        hg /= hg.sum(axis=1, keepdims=True)
        h = hg
        if field.weighting == "gated":
            r_in, r_out = field.gate_radii
            span = r_out ** 2 - r_in ** 2
            step, dstep = _smoothstep((r2 - r_in ** 2) / span)          # 1 - s_k, and its slope
            g = 1.0 - np.prod(step, axis=1)
            ds_dr2 = -dstep / span
            h = hg * g[:, None]
    V = np.einsum("nk,nkd->nd", h, f)
    if Xdot is None:
        return h, V, None
    dr2 = 2.0 * np.einsum("nkd,nd->nk", Pd, np.asarray(Xdot, dtype=float))  # d(r2)/dt
    if field.weighting == "independent":
        dh = -0.5 * h * dr2 * inv_c
    else:
        dlogp = -0.5 * dr2
        dhg = hg * (dlogp - np.sum(hg * dlogp, axis=1, keepdims=True))
        dh = dhg
        if field.weighting == "gated":
            # g = 1 - prod_k (1 - s_k): dg = sum_k ds_k prod_{j != k} (1 - s_j).
            K = r2.shape[1]
            others = np.stack([np.prod(np.delete(step, k, axis=1), axis=1) for k in range(K)],
                              axis=1)
            dg = np.sum(ds_dr2 * dr2 * others, axis=1)
            dh = dhg * g[:, None] + hg * dg[:, None]
    Axd = np.einsum("kde,ne->nkd", field.A_, np.asarray(Xdot, dtype=float))
    return h, V, np.einsum("nk,nkd->nd", dh, f) + np.einsum("nk,nkd->nd", h, Axd)

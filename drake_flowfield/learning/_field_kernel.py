"""The flow field at one point, compiled by numba: the control loop's field evaluation.

The formulas of :class:`drake_flowfield.learning.flowfield.FlowField`'s stacked
evaluation (all three weighting schemes), in loops that numba compiles; see
:mod:`drake_flowfield._numba` for when the compiled version runs. No Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import register_warmup

__all__ = ["SCHEMES", "field_point"]

#: Weighting scheme codes of :func:`field_point`.
SCHEMES = {"independent": 0, "gmm": 1, "gated": 2}


@_jit
def field_point(x, xd_in, along_own, means, P_cat, Pmu, A_cat, b_flat, inv_c, half_logdet,
                a2, span, scheme):
    """v (d,), a (d,), h (K,) at x: the formulas of FlowField's stacked evaluation.

    ``x`` (d,), ``xd_in`` (d,) the velocity to differentiate along (ignored if
    ``along_own``); the rest are the field's caches (``_P_cat`` (d, K d),
    ``_Pmu`` (K, d), ``_A_cat`` (d, K d), ``_b_flat`` (K d,), ``_inv_c``,
    ``_half_logdet`` (K,), the gate's ``a2`` and ``span``) and the scheme code.
    """
    K, d = means.shape
    Pd = np.empty((K, d))
    f = np.empty((K, d))
    r2 = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(d):
            p = -Pmu[k, i]
            q = b_flat[k * d + i]
            for j in range(d):
                p += x[j] * P_cat[j, k * d + i]
                q += x[j] * A_cat[j, k * d + i]
            Pd[k, i] = p
            f[k, i] = q
            acc += (x[i] - means[k, i]) * p
        r2[k] = acc
    h = np.empty(K)
    hg = np.empty(K)
    one_minus = np.empty(K)
    ds_dr2 = np.empty(K)
    g = 1.0
    if scheme == 0:
        for k in range(K):
            h[k] = math.exp(-0.5 * r2[k] * inv_c[k])
    else:
        top = -np.inf
        for k in range(K):
            hg[k] = -0.5 * r2[k] - half_logdet[k]
            if hg[k] > top:
                top = hg[k]
        total = 0.0
        for k in range(K):
            hg[k] = math.exp(hg[k] - top)
            total += hg[k]
        for k in range(K):
            hg[k] /= total
        if scheme == 2:
            prod = 1.0
            for k in range(K):
                u = min(max((r2[k] - a2) / span, 0.0), 1.0)
                one_minus[k] = u * u * u * (u * (6.0 * u - 15.0) + 10.0)
                ds_dr2[k] = -30.0 * u * u * (u - 1.0) * (u - 1.0) / span
                prod *= one_minus[k]
            g = 1.0 - prod
        for k in range(K):
            h[k] = hg[k] * g
    v = np.zeros(d)
    for k in range(K):
        for i in range(d):
            v[i] += h[k] * f[k, i]
    xd = v if along_own else xd_in
    dr2 = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(d):
            acc += Pd[k, i] * xd[i]
        dr2[k] = 2.0 * acc
    dh = np.empty(K)
    if scheme == 0:
        for k in range(K):
            dh[k] = -0.5 * h[k] * dr2[k] * inv_c[k]
    else:
        mean_dlogp = 0.0
        for k in range(K):
            mean_dlogp += hg[k] * (-0.5 * dr2[k])
        if scheme == 1:
            for k in range(K):
                dh[k] = hg[k] * (-0.5 * dr2[k] - mean_dlogp)
        else:
            dg = 0.0
            for k in range(K):
                others = 1.0
                for j in range(K):
                    if j != k:
                        others *= one_minus[j]
                dg += ds_dr2[k] * dr2[k] * others
            for k in range(K):
                dh[k] = hg[k] * (-0.5 * dr2[k] - mean_dlogp) * g + hg[k] * dg
    a = np.zeros(d)
    for k in range(K):
        for i in range(d):
            Axd = 0.0
            for j in range(d):
                Axd += xd[j] * A_cat[j, k * d + i]
            a[i] += dh[k] * f[k, i] + h[k] * Axd
    return v, a, h


@register_warmup
def _warmup():
    """Call the kernel once on small arrays laid out as its callers pass them."""
    K, d = 2, 3
    z = np.zeros
    means = z((K, d))
    means.setflags(write=False)      # the learned arrays are read-only
    for scheme in (0, 1, 2):
        field_point(z(d), z(d), True, means, z((d, K * d)), z((K, d)),
                    z((d, K * d)), z(K * d), np.ones(K), z(K), 9.0, 16.0, scheme)

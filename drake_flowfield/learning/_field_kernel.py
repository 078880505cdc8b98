"""The flow field at one point: the control loop's evaluation, in loops that numba compiles.

The one single-point form of the field's formulas (all three weighting schemes;
docs/method.md, sections 1 and 4): the same arithmetic as the batch evaluation
:func:`drake_flowfield.learning.evaluation.evaluate`, point by point and
component by component. :func:`drake_flowfield._numba.call` runs the compiled
version, or this same function uncompiled (``field_point.py_func``) where numba
is missing or fails. No Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import register_warmup
from drake_flowfield._smoothstep import smoothstep, smoothstep_slope

__all__ = ["SCHEMES", "field_point"]

#: Weighting scheme codes of :func:`field_point`.
SCHEMES = {"independent": 0, "gmm": 1, "gated": 2}


@_jit
def field_point(x, xd_in, along_own, means, precisions_stacked, precision_means,
                systems_stacked, offsets_stacked, inv_c, half_log_det, a2, span, scheme):
    """Velocity, acceleration and weights at one point.

    Parameters
    ----------
    x : ndarray, shape (d,)
        Position.
    xd_in : ndarray, shape (d,)
        Velocity along which to differentiate (ignored if ``along_own``).
    along_own : bool
        Differentiate along the field's own velocity at x.
    means, precisions_stacked, precision_means, systems_stacked, offsets_stacked, inv_c,
    half_log_det : ndarray
        The field's :class:`~drake_flowfield.learning.evaluation.FieldArrays`
        of the same names: (K, d), (d, K d), (K, d), (d, K d), (K d,), (K,), (K,).
    a2, span : float
        The gate's ``r_in^2`` and ``r_out^2 - r_in^2``.
    scheme : int
        :data:`SCHEMES` code of the weighting.

    Returns
    -------
    v : ndarray, shape (d,)
    a : ndarray, shape (d,)
    h : ndarray, shape (K,)
    """
    K, d = means.shape
    Pd = np.empty((K, d))
    f = np.empty((K, d))
    r2 = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(d):
            p = -precision_means[k, i]                  # S_k^-1 (x - mu_k)
            q = offsets_stacked[k * d + i]              # A_k x + b_k
            for j in range(d):
                p += x[j] * precisions_stacked[j, k * d + i]
                q += x[j] * systems_stacked[j, k * d + i]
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
            hg[k] = -0.5 * r2[k] - half_log_det[k]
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
                u = (r2[k] - a2) / span
                one_minus[k] = smoothstep(u)
                ds_dr2[k] = -smoothstep_slope(u) / span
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
                Axd += xd[j] * systems_stacked[j, k * d + i]
            a[i] += dh[k] * f[k, i] + h[k] * Axd
    return v, a, h


@register_warmup
def _warmup():
    """Call the kernel once on small arrays laid out as its callers pass them."""
    K, d = 2, 3

    def read_only(shape, value=0.0):     # (the field's arrays are read-only)
        arr = np.full(shape, value)
        arr.setflags(write=False)
        return arr

    arrays = (read_only((K, d)), read_only((d, K * d)), read_only((K, d)), read_only((d, K * d)),
              read_only(K * d), read_only(K, 1.0), read_only(K))
    for scheme in (0, 1, 2):
        field_point(np.zeros(d), np.zeros(d), True, *arrays, 9.0, 16.0, scheme)

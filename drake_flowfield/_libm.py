"""Elementwise ``exp`` and ``tanh`` of float64 arrays, rounded as the C library rounds them.

numpy's float64 ``exp`` and ``tanh`` take SIMD paths of their own on CPUs with
AVX-512 and call the C library's functions elsewhere; the two round
differently in the last bit. The gated weights sum to 1 within rounding and
the leash tests ``activation < 1`` (docs/method.md, section 11), so such a bit
can move a whole run by a fraction of a millimetre: the demo's gated run
differed by 0.5 mm between an AVX-512 machine and one without. The field's
batch evaluation (:mod:`drake_flowfield.learning.weighting`) and the speed
bound (:func:`drake_flowfield.learning.safety.saturate`) call these instead,
so a run is the same, bit for bit, on every x86-64 CPU that the compiled
kernels' ``math.exp`` (the C library's) runs on. Compiled with numba where it
is used (:mod:`drake_flowfield._numba`), else a loop over :mod:`math`. No
Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._numba import register_warmup

__all__ = ["exp", "tanh"]


@_numba.jit
def _exp_into(x, out):
    for i in range(x.size):
        out[i] = math.exp(x[i])


@_numba.jit
def _tanh_into(x, out):
    for i in range(x.size):
        out[i] = math.tanh(x[i])


def _apply(kernel, x):
    x = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(x).reshape(-1)
    out = np.empty(flat.size)
    _numba.call(kernel, flat, out)
    return out.reshape(x.shape)


def exp(x) -> np.ndarray:
    """``exp(x)`` elementwise (array of any shape; a new float64 array of that shape)."""
    return _apply(_exp_into, x)


def tanh(x) -> np.ndarray:
    """``tanh(x)`` elementwise (array of any shape; a new float64 array of that shape)."""
    return _apply(_tanh_into, x)


@register_warmup
def _warmup():
    x = np.zeros(2)
    for kernel in (_exp_into, _tanh_into):
        kernel(x, np.empty(2))

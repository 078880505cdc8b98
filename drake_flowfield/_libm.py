"""Elementwise ``exp`` of float64 arrays, rounded as the C library rounds it.

numpy's float64 ``exp`` and ``tanh`` take SIMD paths of their own on CPUs with
AVX-512 and call the C library's functions elsewhere; the two round
differently in the last bit. The gated weights sum to 1 within rounding and
the leash tests ``activation < 1`` (docs/method.md, section 11), so such a bit
can move a whole run by a fraction of a millimetre: the demo's gated run
differed by 0.5 mm between an AVX-512 machine and one without. The field's
batch evaluation (:mod:`drake_flowfield.learning.weighting`) calls this
instead (the speed bound, :mod:`drake_flowfield.learning.safety`, calls
``math.tanh`` in its own kernels), so a run is the same, bit for bit, on every
x86-64 CPU that the compiled kernels' ``math.exp`` (the C library's) runs on. Compiled with numba where it
is used (:mod:`drake_flowfield._numba`), else a loop over :mod:`math`. No
Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._numba import register_warmup

__all__ = ["exp"]


@_numba.jit
def _exp_into(x, out):
    for i in range(x.size):
        out[i] = math.exp(x[i])


def exp(x) -> np.ndarray:
    """``exp(x)`` elementwise (array of any shape; a new float64 array of that shape)."""
    return _numba.elementwise(_exp_into, x)


@register_warmup
def _warmup():
    _exp_into(np.zeros(2), np.empty(2))

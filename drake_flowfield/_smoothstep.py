"""The C2 smoothstep, written once: ``S(u) = u^3 (10 - 15 u + 6 u^2)`` on [0, 1], 0 below, 1 above.

S rises from 0 to 1 with zero first and second derivatives at both ends; its
slope is ``S'(u) = 30 u^2 (u - 1)^2`` on [0, 1], 0 outside. It shapes the
field's gate (:mod:`drake_flowfield.learning.weighting`, and the single-point
kernel :mod:`drake_flowfield.learning._field_kernel`), the field's activation
(:mod:`drake_flowfield.learning.activation`), the energy tank's gate and the
drag (:mod:`drake_flowfield.robot._law_kernel`,
:mod:`drake_flowfield.robot.systems.flow_source`) and the scripted hand's
minimum-jerk motion (:func:`drake_flowfield.robot.systems.min_jerk`).

:func:`smoothstep` and :func:`smoothstep_slope` take a float. A call from
Python runs them as written; a numba-compiled kernel that calls them compiles
them inline (:func:`drake_flowfield._numba.jitable`), with the same result to
the last bit. :func:`smoothstep_array` applies both to every element of an
array, compiled, or uncompiled where the kernels are off
(:func:`drake_flowfield._numba.call`).

S is evaluated as ``u u u (10 + u (-15 + 6 u))`` and bounded by 1: just below
u = 1 that rounding exceeds 1 by up to a few units in the last place. No
Drake import.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield import _numba
from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import jitable as _jitable
from drake_flowfield._numba import register_warmup

__all__ = ["smoothstep", "smoothstep_array", "smoothstep_slope"]


@_jitable
def smoothstep(u):
    """S(u) in [0, 1] of a float u: 0 for u <= 0, 1 for u >= 1, ``u^3 (10 - 15 u + 6 u^2)``
    between (NaN for NaN)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return min(u * u * u * (10.0 + u * (-15.0 + 6.0 * u)), 1.0)   # (rounds above 1 near u = 1)


@_jitable
def smoothstep_slope(u):
    """dS/du of a float u: ``30 u^2 (u - 1)^2`` for 0 < u < 1, else 0 (NaN for NaN)."""
    if u <= 0.0 or u >= 1.0:
        return 0.0
    return 30.0 * u * u * (u - 1.0) * (u - 1.0)


@_jit
def _smoothstep_and_slope(u):
    """S and dS/du (n,) of every element of u (n,)."""
    s = np.empty(u.size)
    ds = np.empty(u.size)
    for i in range(u.size):
        s[i] = smoothstep(u[i])
        ds[i] = smoothstep_slope(u[i])
    return s, ds


def smoothstep_array(u):
    """S and dS/du of every element of u.

    Parameters
    ----------
    u : array_like of float, any shape

    Returns
    -------
    s, ds : ndarray, shape of ``u``
        :func:`smoothstep` and :func:`smoothstep_slope` elementwise.
    """
    u = np.asarray(u, dtype=float)
    s, ds = _numba.call(_smoothstep_and_slope, np.ascontiguousarray(u).reshape(-1))
    return s.reshape(u.shape), ds.reshape(u.shape)


@register_warmup
def _warmup():
    """Compile the elementwise kernel for the 1-D arrays :func:`smoothstep_array` passes."""
    _smoothstep_and_slope(np.linspace(-0.5, 1.5, 5))

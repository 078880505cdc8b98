"""The activation of a flow field: how much of a skill is active at a point, in [0, 1].

The controller schedules its translational stiffness and damping by it
(docs/method.md, section 11): full inside a skill's region, free space
outside. It is a function of the weights ``h_k(x)`` the field computes
anyway (eq. 2-4), through their sum ``s = sum_k h_k``:

``"smoothstep"`` (default)
    ``a = S(s / full)`` with the C2 step ``S(u) = u^3 (10 - 15 u + 6 u^2)`` clipped to
    [0, 1] (:func:`drake_flowfield._smoothstep.smoothstep`):
    0 where no weight is active, 1 where the weights sum to ``full`` or
    more, with zero first and second derivatives at both ends, so the gains
    have no kink where a region begins or where it is full.
``"linear"``
    ``a = min(s / full, 1)``: continuous, with a kink at ``s = full``.
``"constant"``
    ``a = 1`` everywhere: the constant gains of the paper's experiments.

Under gated weights ``s`` is the gate itself (the gmm weights sum to 1), 1
within 3 and 0 beyond 5 Mahalanobis units of every component; under
independent weights it fades like the weights, and ``full`` is 0.25 by
default (:func:`full_sum`: their sum dips well below 1 inside the region,
where the skill still needs its gains); under gmm weights it is 1
everywhere, so the gmm scheme keeps the full gains everywhere. A field
without weights (``n_components_ = 0``, the analytic fields) is active
everywhere (``a = 1``). :func:`activation_of_sum` and :func:`weights_sum` are the
formula and the sum as the compiled sampler kernel
(:mod:`drake_flowfield.robot._command_kernel`) calls them: equal to the last bit to
:func:`activation`. numpy and numba only (no Drake import).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._numba import jitable as _jitable
from drake_flowfield._smoothstep import smoothstep
from drake_flowfield._validate import choice, positive_finite

__all__ = ["ACTIVATIONS", "FULL_SUM", "activation", "activation_of_sum", "check_activation",
           "full_sum", "weights_sum"]

#: The activation functions by name (see the module docstring).
ACTIVATIONS = ("smoothstep", "linear", "constant")
#: The sum of the weights at which the activation is full, by weighting scheme: the
#: independent weights sum to well below 1 between components and near a skill's ends
#: (docs/method.md, section 8: on the demo's letters a quarter of the demonstration
#: points have a sum below 0.63, 5 % below 0.2), so they reach full gains at 0.25.
FULL_SUM = {"independent": 0.25}


def full_sum(field) -> float:
    """The ``full`` of :func:`activation` for a field: :data:`FULL_SUM` of its weighting
    (looked up through a wrapper's ``field``, e.g. a BoundedField), else 1."""
    weighting = getattr(field, "weighting", None)
    if weighting is None:
        weighting = getattr(getattr(field, "field", None), "weighting", None)
    return FULL_SUM.get(weighting, 1.0) if isinstance(weighting, str) else 1.0


def check_activation(kind, full):
    """``(kind, full)`` validated: a name of :data:`ACTIVATIONS` and a sum of weights > 0."""
    return choice(kind, "activation", ACTIVATIONS, "activation function"), \
        positive_finite(full, "activation_full")


@_jitable
def activation_of_sum(s, code, full):
    """The activation in [0, 1] of a sum of weights ``s`` [-], >= 0, for the function
    ``ACTIVATIONS[code]`` (0 smoothstep, 1 linear, 2 constant) full at ``full`` [-]."""
    if code == 2:
        return 1.0
    u = s / full
    if code == 1:
        return min(max(u, 0.0), 1.0)
    return smoothstep(u)


@_jitable
def _block_sum(w, first, n):
    """numpy's pairwise sum of ``w[first:first + n]`` for n <= 128 (one block)."""
    if n < 8:
        total = 0.0
        for i in range(first, first + n):
            total += w[i]
        return total
    r0, r1, r2, r3 = w[first], w[first + 1], w[first + 2], w[first + 3]
    r4, r5, r6, r7 = w[first + 4], w[first + 5], w[first + 6], w[first + 7]
    i = 8
    while i < n - n % 8:
        j = first + i
        r0, r1, r2, r3 = r0 + w[j], r1 + w[j + 1], r2 + w[j + 2], r3 + w[j + 3]
        r4, r5, r6, r7 = r4 + w[j + 4], r5 + w[j + 5], r6 + w[j + 6], r7 + w[j + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += w[first + i]
        i += 1
    return total


@_jitable
def weights_sum(w):
    """The sum of ``w`` (n,), added in numpy's order.

    numpy's float64 sum is pairwise: below 8 terms in turn, up to 128 in eight
    running sums combined as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``
    then the rest in turn, above 128 the two halves (the first a multiple of 8)
    summed so and added. This is that order (the halves on a stack, not by
    recursion, which numba's disk cache does not link), so it equals ``np.sum`` to
    the last bit (tests/test_interaction.py), where a plain loop does not.
    """
    n = w.shape[0]
    if n <= 128:
        return _block_sum(w, 0, n)
    first = np.empty(64, np.int64)     # the pending halves: start, size, what is done
    size = np.empty(64, np.int64)
    done = np.empty(64, np.int64)
    sums = np.empty(64)
    top, k = 0, 0
    first[0], size[0], done[0] = 0, n, 0
    while top >= 0:
        m = size[top]
        if m <= 128:
            sums[k] = _block_sum(w, first[top], m)
            k += 1
            top -= 1
            continue
        half = m // 2 - (m // 2) % 8
        if done[top] == 2:                 # both halves summed: add them
            sums[k - 2] = sums[k - 2] + sums[k - 1]
            k -= 1
            top -= 1
            continue
        lo = first[top] + (half if done[top] == 1 else 0)
        n_part = m - half if done[top] == 1 else half
        done[top] += 1
        top += 1
        first[top], size[top], done[top] = lo, n_part, 0
    return sums[0]


def activation(weights, kind: str = "smoothstep", full: float = 1.0) -> float:
    """The activation in [0, 1] of the weights (K,) at one point.

    Parameters
    ----------
    weights : array, shape (K,)
        The field's weights ``h_k(x)`` [-], >= 0; K may be 0 (then 1.0).
    kind : {"smoothstep", "linear", "constant"}, default="smoothstep"
    full : float, default=1.0
        The sum of the weights at and above which the activation is 1.

    Returns
    -------
    float
    """
    if len(weights) == 0:
        return 1.0
    return activation_of_sum(float(np.sum(weights)), ACTIVATIONS.index(kind), full)

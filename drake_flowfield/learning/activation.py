"""The activation of a flow field: how much of a skill is active at a point, in [0, 1].

The controller schedules its translational stiffness and damping by it
(docs/method.md, section 11): full inside a skill's region, free space
outside. It is a function of the weights ``h_k(x)`` the field computes
anyway (eq. 2-4), through their sum ``s = sum_k h_k``:

``"smoothstep"`` (default)
    ``a = S(min(s / full, 1))`` with the C2 step ``S(u) = u^3 (10 - 15 u + 6 u^2)``:
    0 where no weight is active, 1 where the weights sum to ``full`` or
    more, with zero first and second derivatives at both ends, so the gains
    have no kink where a region begins or where it is full.
``"linear"``
    ``a = min(s / full, 1)``: continuous, with a kink at ``s = full``.
``"constant"``
    ``a = 1`` everywhere: the constant gains of the paper's experiments.

Under gated weights ``s`` is the gate itself (the gmm weights sum to 1), 1
within 3 and 0 beyond 5 Mahalanobis units of every component; under
independent weights it fades like the weights; under gmm weights it is 1
everywhere, so the gmm scheme keeps the full gains everywhere. A field
without weights (``n_components_ = 0``, the analytic fields) is active
everywhere (``a = 1``). numpy only.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._validate import choice, positive_finite

__all__ = ["ACTIVATIONS", "activation", "check_activation"]

#: The activation functions by name (see the module docstring).
ACTIVATIONS = ("smoothstep", "linear", "constant")


def check_activation(kind, full):
    """``(kind, full)`` validated: a name of :data:`ACTIVATIONS` and a sum of weights > 0."""
    return choice(kind, "activation", ACTIVATIONS, "activation function"), \
        positive_finite(full, "activation_full")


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
    if kind == "constant" or len(weights) == 0:
        return 1.0
    u = min(max(float(np.sum(weights)) / full, 0.0), 1.0)
    if kind == "linear":
        return u
    return min(u * u * u * (10.0 + u * (-15.0 + 6.0 * u)), 1.0)   # (rounding just below 1)

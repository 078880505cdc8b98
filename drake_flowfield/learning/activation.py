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
everywhere (``a = 1``). numpy only (no Drake import).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._smoothstep import smoothstep
from drake_flowfield._validate import choice, positive_finite

__all__ = ["ACTIVATIONS", "FULL_SUM", "activation", "check_activation", "full_sum"]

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
    u = float(np.sum(weights)) / full
    if kind == "linear":
        return min(max(u, 0.0), 1.0)
    return smoothstep(u)

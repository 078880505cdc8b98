"""Fixed-step integration of a velocity field: the rollouts of the learned fields.

numpy only.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield import _validate

__all__ = ["METHODS", "integrate"]

#: Integration methods of :func:`integrate`.
METHODS = ("rk4", "euler")


def integrate(velocity, x0, dt, n_steps, method="rk4", bound=None) -> np.ndarray:
    """Integrate ``xdot = velocity(x)`` from ``x0`` with a fixed step.

    Parameters
    ----------
    velocity : callable
        Maps validated points (1, d) to velocities (1, d).
    x0 : ndarray, shape (1, d)
        Start position, validated.
    dt : float
        Step [s], > 0.
    n_steps : int
        Number of steps, >= 0.
    method : {"rk4", "euler"}
        Classical fourth-order Runge-Kutta or explicit Euler.
    bound : float, optional
        Clip every coordinate to ``[-bound, bound]`` after each step (keeps a
        diverging field's path finite).

    Returns
    -------
    path : ndarray, shape (n_steps + 1, d)
        ``path[0] = x0``.
    """
    dt = _validate.positive_finite(dt, "dt")
    n_steps = _validate.integer(n_steps, "n_steps", 0)
    _validate.choice(method, "method", METHODS, "integration method")
    x = x0
    out = np.empty((n_steps + 1, x.shape[1]))
    out[0] = x[0]
    for i in range(n_steps):
        if method == "euler":
            x = x + dt * velocity(x)
        else:
            k1 = velocity(x)
            k2 = velocity(x + 0.5 * dt * k1)
            k3 = velocity(x + 0.5 * dt * k2)
            k4 = velocity(x + dt * k3)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if bound is not None:
            x = np.clip(x, -bound, bound)
        out[i + 1] = x[0]
    return out

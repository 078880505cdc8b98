"""The desired motion's smoothing filter of a FlowFieldSource (docs/method.md, section 11).

A field is sampled every field period (10 ms); between two samples the
source presents the held velocity ``v_k + tau a_k``, which jumps at every
update by what the field changed along the tip's actual motion. Where the
field changes fast along a hand's path (gmm weights far from the data, whose
posterior switches), those jumps put a 100 Hz ripple into the commanded force.
:class:`SmoothingFilter` passes the held velocity, and separately the held
acceleration, through a chain of ``order`` equal first-order lags of rate
``w = order / delay`` (critically damped, no overshoot, unit gain), stepped
exactly (matrix exponential, the ramp of the held velocity included) at the
source's anchor period: the presented velocity has ``order - 1`` continuous
derivatives and lags a ramp by ``delay``. numpy/scipy only.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from drake_flowfield import _validate

__all__ = ["SmoothingFilter"]


def _chain(order: int, w: float, ramp: bool) -> np.ndarray:
    """The state matrix of ``order`` lags of rate w [1/s] driven by an input u (and u')."""
    n = order + (2 if ramp else 1)
    A = np.zeros((n, n))
    for m in range(order):
        A[m, m] = -w
        A[m, order if m == 0 else m - 1] = w
    if ramp:
        A[order, order + 1] = 1.0
    return A


class SmoothingFilter:
    """``order`` lags of rate ``order / delay`` on a velocity (3,) and an acceleration (3,).

    The state is ``6 * order`` floats: the velocity chain's stages (order, 3)
    then the acceleration chain's (order, 3), row-major.

    Parameters
    ----------
    delay : float
        The lag of a ramp through the chain [s], ``order / w``; > 0.
    order : int
        Number of stages, 1 to 6.
    step : float
        The period [s] at which :meth:`step` is called; > 0.
    """

    def __init__(self, delay: float, order: int, step: float):
        self.delay = _validate.positive_finite(delay, "smoothing_time")
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or \
                not 1 <= order <= 6:
            raise _validate.InputError(
                f"smoothing_order: must be a whole number from 1 to 6, got {order!r}")
        self.order = int(order)
        self.h = _validate.positive_finite(step, "step")
        self.rate = self.order / self.delay
        self._Phi_v = scipy.linalg.expm(_chain(self.order, self.rate, True) * self.h)
        self._Phi_a = scipy.linalg.expm(_chain(self.order, self.rate, False) * self.h)

    @property
    def size(self) -> int:
        """Floats of state."""
        return 6 * self.order

    def reset(self, v, a) -> np.ndarray:
        """The state (size,) at rest on the velocity v (3,) [m/s] and acceleration a (3,) [m/s^2]."""
        n = self.order
        return np.concatenate([np.tile(np.asarray(v, float), n), np.tile(np.asarray(a, float), n)])

    def step(self, z, v, v_rate, a) -> np.ndarray:
        """The state one step later: the velocity chain driven by ``v + t v_rate``
        (v [m/s] at the step's start, its rate v_rate [m/s^2]), the acceleration chain by a."""
        n = self.order
        zv = np.empty((n + 2, 3))
        zv[:n] = np.reshape(z[:3 * n], (n, 3))
        zv[n], zv[n + 1] = v, v_rate
        za = np.empty((n + 1, 3))
        za[:n] = np.reshape(z[3 * n:], (n, 3))
        za[n] = a
        return np.concatenate([(self._Phi_v[:n] @ zv).ravel(), (self._Phi_a[:n] @ za).ravel()])

    def advance(self, z, v_k, a_k, tau: float, period: float) -> np.ndarray:
        """One step on a source's held command: the velocity ``v_k + tau a_k`` (tau [s]
        since the field update at the step's start, held at ``tau = period`` beyond it)
        and the acceleration ``a_k``."""
        ramp = a_k if tau < period - 1e-12 else np.zeros(3)
        return self.step(z, v_k + min(max(tau, 0.0), period) * a_k, ramp, a_k)

    def output(self, z, v, a, s: float) -> list:
        """[v (3), a (3)] presented s [s] after the last step (the last stage, extrapolated
        along its derivative), for the inputs v, a then applied."""
        n, w = self.order, self.rate
        z = np.asarray(z)
        yv, ya = z[3 * (n - 1):3 * n], z[6 * n - 3:]
        pv = np.asarray(v) if n == 1 else z[3 * (n - 2):3 * (n - 1)]
        pa = np.asarray(a) if n == 1 else z[3 * (2 * n - 2):3 * (2 * n - 1)]
        k = s * w
        return (yv + k * (pv - yv)).tolist() + (ya + k * (pa - ya)).tolist()

"""Analytic flow fields with exact accelerations, for tests and examples.

Each class follows the field protocol that :class:`~drake_flowfield.robot.systems.
FlowFieldSource` consumes (the same as :class:`drake_flowfield.FlowField`'s):

- ``n_components_`` : int, the number K of weights (0 here),
- ``dim_`` : int, the task-space dimension d (3 here),
- ``velocity(x)`` : (3,) -> (3,), the commanded velocity xdot_d(x) [m/s],
- ``acceleration(x, xdot)`` : (3,), (3,) -> (3,), the exact time derivative
  of ``velocity`` along the motion ``xdot``, i.e. ``dv/dx @ xdot`` [m/s^2],
- ``weights(x)`` : (3,) -> (K,).

No Drake import here.
"""

from __future__ import annotations

import numpy as np

from drake_flowfield._validate import InputError, positive_finite, vector

__all__ = ["CircleField", "ConstantField", "ZeroField"]


def _read_only(arr: np.ndarray) -> np.ndarray:
    """``arr`` (the field's own copy) made read-only: a field's parameters do not change."""
    arr.setflags(write=False)
    return arr


class _AnalyticField:
    """Shared protocol plumbing: d = 3, K = 0."""

    n_components_ = 0
    dim_ = 3

    def weights(self, x) -> np.ndarray:
        """No mixture components: an empty (0,) array."""
        vector(x, "x", 3)
        return np.zeros(0)

    def jacobian(self, x) -> np.ndarray:
        """dv/dx at ``x``: (3, 3) [1/s]."""
        raise NotImplementedError

    def acceleration(self, x, xdot) -> np.ndarray:
        """Exact time derivative of :meth:`velocity` along ``xdot``.

        Parameters
        ----------
        x : array, shape (3,)
            Position in the world frame [m].
        xdot : array, shape (3,)
            Velocity along which to differentiate [m/s].

        Returns
        -------
        ndarray, shape (3,)
            ``dv/dx(x) @ xdot`` [m/s^2].
        """
        return self.jacobian(x) @ vector(xdot, "xdot", 3)


class ZeroField(_AnalyticField):
    """The field that commands no motion anywhere: v = 0, a = 0."""

    def velocity(self, x) -> np.ndarray:
        """Zero velocity, (3,) [m/s]."""
        vector(x, "x", 3)
        return np.zeros(3)

    def jacobian(self, x) -> np.ndarray:
        vector(x, "x", 3)
        return np.zeros((3, 3))


class ConstantField(_AnalyticField):
    """A uniform flow ``v(x) = v_W`` (acceleration zero).

    Parameters
    ----------
    v_W : array, shape (3,)
        The commanded velocity in the world frame [m/s].
    """

    def __init__(self, v_W):
        self.v_W = _read_only(vector(v_W, "v_W", 3))

    def velocity(self, x) -> np.ndarray:
        """The constant velocity, (3,) [m/s]."""
        vector(x, "x", 3)
        return self.v_W.copy()

    def jacobian(self, x) -> np.ndarray:
        vector(x, "x", 3)
        return np.zeros((3, 3))


class CircleField(_AnalyticField):
    """A stable limit cycle: a circle of given radius in a plane.

    With ``r = x - center``, ``z = n . r`` (out-of-plane offset), ``r_p = r - z n``
    (in-plane offset, ``rho = |r_p|``)::

        v(x) = (speed / radius) n x r_p                    # rotation about n
               + (gain / 2) (1 - rho^2 / radius^2) r_p     # radial attraction
               - gain z n                                  # out-of-plane attraction

    The field is a polynomial in x (smooth everywhere, also at the centre). On
    the circle the velocity is tangential with magnitude ``speed`` and the motion
    runs counter-clockwise about ``normal``; both the radial distance to the
    circle and the out-of-plane offset decay at the rate ``gain`` [1/s]
    (linearised), so the circle attracts every point off its axis.

    Parameters
    ----------
    center : array, shape (3,)
        Centre of the circle in the world frame [m].
    normal : array, shape (3,)
        Normal of the circle's plane (normalised here); the motion is
        counter-clockwise about it.
    radius : float
        Radius [m], > 0.
    speed : float
        Tangential speed on the circle [m/s], > 0.
    gain : float, default=5.0
        Convergence rate to the circle [1/s], > 0.
    """

    def __init__(self, center, normal, radius, speed, gain=5.0):
        self.center = _read_only(vector(center, "center", 3))
        normal = vector(normal, "normal", 3)
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            raise InputError("normal: must be a nonzero vector")
        self.normal = _read_only(normal / norm)
        self.radius = positive_finite(radius, "radius")
        self.speed = positive_finite(speed, "speed")
        self.gain = positive_finite(gain, "gain")
        n = self.normal
        self._P = np.eye(3) - np.outer(n, n)  # projector onto the plane
        self._Nx = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])

    def _split(self, x):
        r = vector(x, "x", 3) - self.center
        z = float(self.normal @ r)
        r_p = r - z * self.normal
        return r_p, z

    def velocity(self, x) -> np.ndarray:
        """The commanded velocity at ``x``.

        Parameters
        ----------
        x : array, shape (3,)
            Position in the world frame [m].

        Returns
        -------
        ndarray, shape (3,)
            Velocity in the world frame [m/s].
        """
        r_p, z = self._split(x)
        rho2 = float(r_p @ r_p)
        w = self.speed / self.radius
        return (w * (self._Nx @ r_p)
                + 0.5 * self.gain * (1.0 - rho2 / self.radius**2) * r_p
                - self.gain * z * self.normal)

    def jacobian(self, x) -> np.ndarray:
        """dv/dx at ``x``, (3, 3) [1/s]."""
        r_p, _ = self._split(x)
        rho2 = float(r_p @ r_p)
        w = self.speed / self.radius
        R2 = self.radius**2
        return (w * self._Nx @ self._P
                + 0.5 * self.gain * ((1.0 - rho2 / R2) * self._P
                                     - (2.0 / R2) * np.outer(r_p, r_p))
                - self.gain * np.outer(self.normal, self.normal))

    def distance(self, x) -> np.ndarray:
        """Euclidean distance of points to the circle.

        Parameters
        ----------
        x : array, shape (N, 3) or (3,)
            Points in the world frame [m].

        Returns
        -------
        ndarray, shape (N,) or ()
            Distance [m].
        """
        X = np.asarray(x, dtype=float)
        r = X - self.center
        z = r @ self.normal
        r_p = r - z[..., None] * self.normal
        rho = np.linalg.norm(r_p, axis=-1)
        return np.hypot(rho - self.radius, z)

"""Safety envelope: a bounded flow field and a computed report of commanded speeds.

:class:`BoundedField` wraps any object of the field protocol (``velocity(X)``,
``acceleration(X, Xdot)``, ``weights(X)``, ``n_components_``, ``dim_``) and
bounds what it commands:

Speed
    The velocity keeps its direction; its magnitude ``r = |v|`` is replaced by
    the smooth saturation ::

        s(r) = r                                   for r <= a = knee * max_speed
        s(r) = a + (m - a) tanh((r - a) / (m - a))  for r >  a,   m = max_speed

    which is C2 at the knee (``s' = 1``, ``s'' = 0`` on both sides), strictly
    increasing, and at most ``m`` for every finite ``r`` (strictly below it
    until ``tanh`` rounds to 1, about ``r > a + 19 (m - a)``). Below the knee
    the field is untouched.
Acceleration
    First the exact time derivative of the bounded velocity along the given
    ``Xdot`` (chain rule on ``v_b = v s(r) / r`` with the wrapped field's own
    exact acceleration ``a = dv/dt``)::

        a_b = phi a + v phi'(r) (v . a) / r,     phi = s(r) / r

    so eq. (6) stays the derivative of what eq. (1) commands. Then the same
    saturation (knee ``knee * max_acceleration``, limit ``max_acceleration``)
    is applied to the magnitude of ``a_b``. Where that second saturation is
    active (``|a_b| > knee * max_acceleration``) the commanded acceleration is
    smaller than, and no longer the exact derivative of, the commanded
    velocity: the controller's damping then absorbs the difference.

The saturation is written once, for one magnitude (:func:`_saturate_one`,
:func:`_scale_one`, with the C library's ``tanh``); arrays apply it element by
element and one point is bounded in one compiled pass (:func:`_bound_point`,
the control loop's path), compiled by numba (:mod:`drake_flowfield._numba`) or
run as plain Python, with the same result to the last bit. numpy, scipy and
numba; no Drake import.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from drake_flowfield import _numba
from drake_flowfield._numba import jit as _jit
from drake_flowfield._numba import jitable as _jitable
from drake_flowfield._numba import register_warmup
from drake_flowfield._validate import InputError, box, fraction, integer, positive_finite

__all__ = ["BoundedField", "max_commanded_speed", "saturate", "speed_report"]

#: ISO 10218-1 reduced speed for collaborative operation [m/s].
DEFAULT_MAX_SPEED = 0.25
#: Default bound on the commanded acceleration [m/s^2].
DEFAULT_MAX_ACCELERATION = 2.0
#: Default knee, as a fraction of the bound, below which nothing is changed.
DEFAULT_KNEE = 0.8


@_jitable
def _saturate_one(r, limit, knee):
    """``s(r)`` and ``s'(r)`` of one magnitude r >= 0 (the law above; NaN stays NaN)."""
    a = knee * limit
    if r > a:
        w = limit - a
        t = math.tanh((r - a) / w)
        return a + w * t, 1.0 - t * t
    return r, 1.0


@_jitable
def _scale_one(r, limit, knee):
    """``phi(r) = s(r) / r`` and ``phi'(r) / r`` of one magnitude r >= 0 (so that
    ``phi' r_dot = (phi' / r) (v . a)``); 1 and 0 at and below the knee."""
    if r > knee * limit:
        s, ds = _saturate_one(r, limit, knee)
        phi = s / r
        # phi' = (s' r - s) / r^2; times r_dot = (v . a) / r gives (s' - phi) (v . a) / r^2.
        return phi, (ds - phi) / (r * r)
    return 1.0, 0.0


@_jit
def _saturate_into(r, limit, knee, s, ds):
    for i in range(r.size):
        s[i], ds[i] = _saturate_one(r[i], limit, knee)


@_jit
def _scale_into(r, limit, knee, phi, dphi_r):
    for i in range(r.size):
        phi[i], dphi_r[i] = _scale_one(r[i], limit, knee)


def saturate(r, limit: float, knee: float):
    """The smooth (C2) saturation ``s(r)`` of a magnitude and its derivative.

    Parameters
    ----------
    r : array, shape (...)
        Magnitudes >= 0 (a speed [m/s] or an acceleration [m/s^2]).
    limit : float
        The bound m (> 0), in the unit of r.
    knee : float
        In (0, 1): identity below ``a = knee * limit``.

    Returns
    -------
    s, ds : ndarray, shape (...)
        ``s(r)`` (<= limit for finite r) and ``s'(r)`` (in [0, 1]).
    """
    return _numba.elementwise(_saturate_into, r, float(limit), float(knee), outputs=2)


def _scale(r, limit, knee):
    """phi(r) = s(r) / r and (phi'(r) / r), elementwise (...,) (:func:`_scale_one`)."""
    return _numba.elementwise(_scale_into, r, float(limit), float(knee), outputs=2)


@_jit
def _bound_point(v, a, along_own, max_speed, max_acceleration, knee, v_out, a_out):
    """The bounded velocity and acceleration of one point into ``v_out``, ``a_out`` (d,),
    as :meth:`BoundedField.velocity_acceleration_weights` computes them for arrays, in
    the same order of operations (numpy sums fewer than 8 terms in turn).

    ``a`` is the wrapped field's acceleration along its own velocity (``along_own``:
    then along the bounded one is ``phi a``) or along a given velocity. Returns 0, or
    1 if v, 2 if a is not finite (then nothing is written).
    """
    d = v.shape[0]
    for i in range(d):
        if not math.isfinite(v[i]):
            return 1
    for i in range(d):
        if not math.isfinite(a[i]):
            return 2
    r2 = 0.0
    for i in range(d):
        r2 += v[i] * v[i]
    phi, dphi_r = _scale_one(math.sqrt(r2), max_speed, knee)
    vda = 0.0
    for i in range(d):
        a_out[i] = phi * a[i] if along_own else a[i]
        vda += v[i] * a_out[i]
    rho2 = 0.0
    for i in range(d):
        a_out[i] = phi * a_out[i] + v[i] * (dphi_r * vda)
        rho2 += a_out[i] * a_out[i]
    psi, _ = _scale_one(math.sqrt(rho2), max_acceleration, knee)
    for i in range(d):
        v_out[i] = v[i] * phi
        a_out[i] = a_out[i] * psi
    return 0


@register_warmup
def _warmup():
    z = np.zeros
    _saturate_into(z(1), 1.0, 0.8, z(1), z(1))
    _scale_into(z(1), 1.0, 0.8, z(1), z(1))
    _bound_point(z(3), z(3), True, 0.25, 2.0, 0.8, z(3), z(3))


def _finite_or_raise(arr, what: str) -> np.ndarray:
    arr = np.asarray(arr, dtype=float)
    if not np.all(np.isfinite(arr)):
        # FloatingPointError is an ArithmeticError: FlowFieldSource turns it
        # into a fault (zero command) instead of commanding a wrong value.
        raise FloatingPointError(f"BoundedField: the wrapped field returned a non-finite {what}")
    return arr


class BoundedField:
    """A flow field whose commanded speed and acceleration are smoothly bounded.

    Parameters
    ----------
    field : object with the field protocol
        ``velocity(X)``, ``acceleration(X, Xdot)``, ``weights(X)``,
        ``n_components_`` and optionally ``dim_``; e.g. a fitted
        :class:`drake_flowfield.FlowField` or a field of
        :mod:`drake_flowfield.learning.fields`. Single points (d,) and, if the wrapped
        field accepts them, batches (N, d) are passed through unchanged.
    max_speed : float, default=0.25
        Bound on the commanded speed [m/s] (ISO 10218-1 reduced speed).
    max_acceleration : float, default=2.0
        Bound on the commanded acceleration magnitude [m/s^2].
    knee : float, default=0.8
        In (0, 1): speeds below ``knee * max_speed`` and accelerations below
        ``knee * max_acceleration`` are passed unchanged.

    Notes
    -----
    The bounds hold for every finite output of the wrapped field:
    ``|velocity| <= max_speed`` and ``|acceleration| <= max_acceleration``
    (up to rounding, relative 1e-15). A non-finite output of the wrapped field
    raises ``FloatingPointError`` (an ``ArithmeticError``), which
    :class:`~drake_flowfield.robot.systems.FlowFieldSource` treats as a fault.
    """

    def __init__(self, field, max_speed=DEFAULT_MAX_SPEED,
                 max_acceleration=DEFAULT_MAX_ACCELERATION, knee=DEFAULT_KNEE):
        for name in ("velocity", "acceleration", "weights"):
            if not callable(getattr(field, name, None)):
                raise InputError(f"field: has no method {name}() (not a flow field: "
                                 f"{type(field).__name__})")
        if not hasattr(field, "n_components_"):
            raise InputError(f"field: has no n_components_ (is it fitted? "
                             f"{type(field).__name__})")
        self.max_speed = positive_finite(max_speed, "max_speed")
        self.max_acceleration = positive_finite(max_acceleration, "max_acceleration")
        self.knee = fraction(knee, "knee")
        self.field = field

    # ------------------------------------------------------- pass-throughs
    @property
    def n_components_(self) -> int:
        """K, the number of weights of the wrapped field."""
        return self.field.n_components_

    @property
    def dim_(self) -> int:
        """d, the task-space dimension of the wrapped field."""
        return getattr(self.field, "dim_", 3)

    @property
    def means_(self):
        """The wrapped field's component means, (K, d) [m]."""
        return self.field.means_

    @property
    def covariances_(self):
        """The wrapped field's component covariances, (K, d, d) [m^2]."""
        return self.field.covariances_

    def weights(self, X):
        """The wrapped field's weights, (K,) or (N, K) (not changed by the bound)."""
        return self.field.weights(X)

    def mahalanobis(self, X):
        """The wrapped field's Mahalanobis distances, (K,) or (N, K)."""
        return self.field.mahalanobis(X)

    # ------------------------------------------------------------ bounding
    def _bound_velocity(self, v):
        """v (..., d) -> (v_b, phi, dphi/r) with v_b = phi v."""
        r = np.linalg.norm(v, axis=-1)
        phi, dphi_r = _scale(r, self.max_speed, self.knee)
        return v * phi[..., None], phi, dphi_r

    def _bound_acceleration(self, v, a, phi, dphi_r):
        """Exact d(v_b)/dt from v, its derivative a; then saturated in magnitude."""
        vda = np.sum(v * a, axis=-1)
        a_b = phi[..., None] * a + v * (dphi_r * vda)[..., None]
        rho = np.linalg.norm(a_b, axis=-1)
        psi, _ = _scale(rho, self.max_acceleration, self.knee)
        return a_b * psi[..., None]

    def unsaturated_acceleration(self, X, Xdot):
        """The exact time derivative of :meth:`velocity` along ``Xdot``, before the
        acceleration bound.

        Parameters
        ----------
        X : array, shape (d,) or (N, d)
            Positions [m].
        Xdot : array, same shape as X
            Velocities along which to differentiate [m/s].

        Returns
        -------
        ndarray, same shape as X
            [m/s^2].
        """
        v = _finite_or_raise(self.field.velocity(X), "velocity")
        a = _finite_or_raise(self.field.acceleration(X, Xdot), "acceleration")
        _, phi, dphi_r = self._bound_velocity(v)
        vda = np.sum(v * a, axis=-1)
        return phi[..., None] * a + v * (dphi_r * vda)[..., None]

    def velocity(self, X):
        """The bounded velocity command.

        Parameters
        ----------
        X : array, shape (d,) or (N, d)
            Positions [m] (world frame on the robot).

        Returns
        -------
        ndarray, same shape as X
            The wrapped velocity [m/s], its magnitude saturated below
            ``max_speed``, its direction kept.
        """
        v = _finite_or_raise(self.field.velocity(X), "velocity")
        return self._bound_velocity(v)[0]

    def acceleration(self, X, Xdot):
        """The bounded acceleration command along ``Xdot``.

        Parameters
        ----------
        X : array, shape (d,) or (N, d)
            Positions [m].
        Xdot : array, same shape as X
            Velocities along which to differentiate [m/s] (the bounded
            field's own velocity for the acceleration of its flow).

        Returns
        -------
        ndarray, same shape as X
            [m/s^2]: the exact derivative of :meth:`velocity` along ``Xdot``
            where its magnitude is below ``knee * max_acceleration``, smoothly
            saturated below ``max_acceleration`` above that.
        """
        v = _finite_or_raise(self.field.velocity(X), "velocity")
        a = _finite_or_raise(self.field.acceleration(X, Xdot), "acceleration")
        _, phi, dphi_r = self._bound_velocity(v)
        return self._bound_acceleration(v, a, phi, dphi_r)

    def velocity_and_acceleration(self, X):
        """Bounded velocity and the bounded acceleration along it (the field's own flow).

        Parameters
        ----------
        X : array, shape (d,) or (N, d)
            Positions [m].

        Returns
        -------
        V, Acc : ndarray, same shape as X each
            [m/s] and [m/s^2]. ``Acc`` is taken along the bounded ``V``
            (what the tip is asked to do), not along the wrapped field's
            unbounded velocity.
        """
        v = _finite_or_raise(self.field.velocity(X), "velocity")
        v_b, phi, dphi_r = self._bound_velocity(v)
        a = _finite_or_raise(self.field.acceleration(X, v_b), "acceleration")
        return v_b, self._bound_acceleration(v, a, phi, dphi_r)

    def velocity_acceleration_weights(self, x, xdot=None):
        """The bounded velocity, the bounded acceleration and the weights at one point, in
        one evaluation of the wrapped field where it has this method (a FlowField's
        compiled kernel), else through its three calls.

        Parameters
        ----------
        x : array, shape (d,)
            Position [m].
        xdot : array, shape (d,), optional
            Velocity along which to differentiate [m/s]; default: the bounded velocity
            (the field's own flow, as :meth:`velocity_and_acceleration`).

        Returns
        -------
        v, a, h : ndarray, shapes (d,), (d,), (K,)
            [m/s], [m/s^2], [-].
        """
        fast = getattr(self.field, "velocity_acceleration_weights", None)
        if not callable(fast):
            v_b = self.velocity(x)
            return v_b, self.acceleration(x, v_b if xdot is None else xdot), self.weights(x)
        v, a, h = fast(x, xdot)
        v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
        v_b, a_b = np.empty(v.shape), np.empty(v.shape)
        bad = _numba.call(_bound_point, v, a, xdot is None, self.max_speed,
                          self.max_acceleration, self.knee, v_b, a_b)
        if bad:
            _finite_or_raise(v if bad == 1 else a, "velocity" if bad == 1 else "acceleration")
        return v_b, a_b, h

    def __repr__(self) -> str:
        return (f"BoundedField({type(self.field).__name__}, max_speed={self.max_speed:g}, "
                f"max_acceleration={self.max_acceleration:g}, knee={self.knee:g})")


# --------------------------------------------------------------- reports
def _speeds(field, P):
    """|velocity| at points P (N, d); batched if the field accepts it."""
    try:
        V = np.asarray(field.velocity(P), dtype=float)
        if V.shape == P.shape:
            return np.linalg.norm(V, axis=1)
    except ValueError:
        pass
    return np.array([np.linalg.norm(np.asarray(field.velocity(p), dtype=float)) for p in P])


def max_commanded_speed(field, lo, hi, n=21, n_starts=5) -> dict:
    """The largest commanded speed of a field over a box, computed.

    A dense grid of ``n`` points per axis (``n ** d`` points) is evaluated;
    from the ``n_starts`` best grid points a bounded local maximisation
    (``scipy.optimize.minimize``, L-BFGS-B with finite-difference gradients)
    refines the maximum. The report is a lower bound of the true supremum
    that is exact when the grid resolves the basin of the maximum (grid
    spacing below the field's length scale, the components' standard
    deviations).

    Parameters
    ----------
    field : object with the field protocol
    lo, hi : array, shape (d,)
        Opposite corners of the box [m], ``hi > lo``.
    n : int, default=21
        Grid points per axis (>= 2).
    n_starts : int, default=5
        Local refinements (>= 1).

    Returns
    -------
    dict
        ``max_speed`` (float, [m/s]), ``argmax`` (ndarray (d,), [m]),
        ``grid_max_speed`` and ``grid_argmax`` (the best grid point before
        refinement), ``lo``, ``hi`` (ndarray (d,)), ``n`` (int),
        ``n_evaluations`` (int, velocity evaluations used).
    """
    d = int(getattr(field, "dim_", 3))
    lo, hi = box(lo, hi, d)
    n, n_starts = integer(n, "n", 2), integer(n_starts, "n_starts", 1)
    if n ** d > 5_000_000:
        raise InputError(f"n: {n}**{d} grid points is too many (at most 5e6)")
    axes = [np.linspace(lo[i], hi[i], n) for i in range(d)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    S = _speeds(field, P)
    if not np.all(np.isfinite(S)):
        bad = P[~np.isfinite(S)][0]
        raise FloatingPointError(f"field: non-finite velocity at {bad.tolist()}")
    n_eval = len(P)
    order = np.argsort(S)[::-1]
    best_i = int(order[0])
    best_p, best_s = P[best_i].copy(), float(S[best_i])
    grid_p, grid_s = best_p.copy(), best_s
    width = hi - lo
    counter = [0]

    def neg_speed(z):
        counter[0] += 1
        p = lo + z * width
        return -float(np.linalg.norm(np.asarray(field.velocity(p), dtype=float)))

    for i in order[:n_starts]:
        z0 = (P[i] - lo) / width
        res = minimize(neg_speed, z0, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                       options={"maxiter": 200, "ftol": 1e-15, "gtol": 1e-12, "eps": 1e-8})
        p = lo + np.clip(res.x, 0.0, 1.0) * width
        s = -neg_speed(np.clip(res.x, 0.0, 1.0))
        if np.isfinite(s) and s > best_s:
            best_p, best_s = p, s
    return {"max_speed": best_s, "argmax": best_p, "grid_max_speed": grid_s,
            "grid_argmax": grid_p, "lo": lo, "hi": hi, "n": int(n),
            "n_evaluations": n_eval + counter[0]}


def _default_box(field, margin):
    means = np.asarray(field.means_, dtype=float)
    std = np.sqrt(np.stack([np.diag(S) for S in np.asarray(field.covariances_, dtype=float)]))
    return (means - margin * std).min(axis=0), (means + margin * std).max(axis=0)


def speed_report(field, lo=None, hi=None, *, margin=5.0, n=21) -> str:
    """A text report of a skill's maximum commanded speed.

    Parameters
    ----------
    field : object with the field protocol
        A :class:`BoundedField` is reported with and without its bound.
    lo, hi : array, shape (d,), optional
        The box [m]; default the components' means plus and minus ``margin``
        standard deviations (per axis), which needs ``means_`` and
        ``covariances_``. Beyond about 5 standard deviations the independent
        and gated schemes command nothing; the gmm scheme never stops, so its
        maximum grows with the box.
    margin : float, default=5.0
        [standard deviations].
    n : int, default=21
        Grid points per axis.

    Returns
    -------
    str
        Several lines: the box, the maximum and where it is, and for a
        BoundedField the bound and the wrapped field's maximum.
    """
    margin = positive_finite(margin, "margin")
    if lo is None or hi is None:
        if not (hasattr(field, "means_") and hasattr(field, "covariances_")):
            raise InputError("lo, hi: required for a field without means_ and covariances_")
        dlo, dhi = _default_box(field, margin)
        lo = dlo if lo is None else lo
        hi = dhi if hi is None else hi
    fmt = lambda p: "(" + ", ".join(f"{x:.4f}" for x in p) + ")"  # noqa: E731
    rep = max_commanded_speed(field, lo, hi, n=n)
    lines = [f"box: lo {fmt(rep['lo'])} m, hi {fmt(rep['hi'])} m; grid {n}^{len(rep['lo'])}",
             f"max commanded speed: {rep['max_speed']:.4f} m/s at {fmt(rep['argmax'])} m "
             f"(grid: {rep['grid_max_speed']:.4f} m/s)"]
    if isinstance(field, BoundedField):
        raw = max_commanded_speed(field.field, lo, hi, n=n)
        lines.append(f"bound: max_speed {field.max_speed:g} m/s, max_acceleration "
                     f"{field.max_acceleration:g} m/s^2, knee {field.knee:g}")
        lines.append(f"unbounded field: {raw['max_speed']:.4f} m/s at {fmt(raw['argmax'])} m")
    return "\n".join(lines)

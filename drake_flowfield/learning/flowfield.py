"""The flow field: a Gaussian mixture whose components carry local affine systems.

The commanded velocity at a position ``x`` is eq. (1) of Pistillo, Calinon and
Caldwell (IROS 2011)::

    xdot_d(x) = sum_k h_k(x) (A_k x + b_k)

with one of three weighting schemes ``h_k``:

``"independent"`` (eq. 4, the paper's contribution)
    ``h_k(x) = exp(-0.5 (x - mu_k)^T (c S_k)^-1 (x - mu_k))``: the Gaussian of
    covariance ``c S_k`` divided by its own peak. Each weight lies in [0, 1],
    equals 1 at ``mu_k``, depends on component k alone and fades to 0 away
    from the data. ``c`` minimises ``L(c) = sum_i (sum_k h_k(x_i) - 1)^2``,
    the corrected eq. (5) (see ``notes/method.md`` section 2).
``"gmm"`` (eq. 2)
    ``h_k(x) = N(x; mu_k, S_k) / sum_i N(x; mu_i, S_i)`` (no mixing priors,
    as printed). The weights sum to 1 everywhere, so the field never stops.
``"gated"`` (not in the paper)
    ``h_k(x) = h_k^gmm(x) g(x)`` with the gate
    ``g(x) = 1 - prod_k (1 - s(r_k(x)))``, where ``r_k`` is the Mahalanobis
    distance to component k and ``s`` is a quintic smoothstep (C2) in
    ``r_k^2``, equal to 1 for ``r_k <= gate_radii[0]`` and 0 for
    ``r_k >= gate_radii[1]``. So ``g = 1`` within ``gate_radii[0]`` standard
    deviations of some component, ``g = 0`` exactly beyond ``gate_radii[1]``
    of every component: the gmm scheme's accuracy inside the region, no
    command outside it.

The acceleration is the exact time derivative of eq. (1) along a velocity
``xdot`` (the corrected eq. 6, ``notes/method.md`` section 4)::

    xddot_d = sum_k [ (grad h_k(x) . xdot) (A_k x + b_k) + h_k(x) A_k xdot ]

Units are those of the data (metres on the robot); time is in seconds.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.base import BaseEstimator
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from drake_flowfield import _numba
from drake_flowfield._files import atomic_write_text
from drake_flowfield.learning._field_kernel import SCHEMES, field_point
from drake_flowfield.learning.mixture import fit_gaussian_mixture

__all__ = ["FlowField", "WEIGHTINGS", "FORMAT_NAME", "FORMAT_VERSION"]

#: The weighting schemes :class:`FlowField` offers.
WEIGHTINGS = ("independent", "gmm", "gated")

#: The ``format`` field of a saved model file and its current version.
FORMAT_NAME = "drake_flowfield.FlowField"
FORMAT_VERSION = 1

# Positions farther than this from the origin (in data units) are refused:
# squares of such numbers approach float overflow, and no robot task lives
# there (1e12 m is about seven times the Earth-Sun distance).
_MAX_ABS_COORD = 1e12

# Points are evaluated in blocks of this many to bound memory (N x K x d).
_BLOCK = 8192


def _as_points(X, name: str, dim: int | None = None) -> tuple[np.ndarray, bool]:
    """Validate ``X`` as points; return (array (N, d), was_single_point)."""
    try:
        arr = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected an array of numbers ({err})") from None
    single = False
    if arr.ndim == 1:
        if dim is None:
            raise ValueError(f"{name}: expected a 2-D array of shape (N, d), got shape {arr.shape}")
        if arr.shape[0] != dim:
            raise ValueError(
                f"{name}: a single point must have shape ({dim},), got shape {arr.shape}; "
                f"pass several points as an array of shape (N, {dim})")
        arr = arr[np.newaxis, :]
        single = True
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected shape (N, d), got an array with {arr.ndim} dimensions")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{name}: the array is empty (shape {arr.shape})")
    if dim is not None and arr.shape[1] != dim:
        raise ValueError(f"{name}: expected {dim} columns (the field's dimension), got {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name}: contains NaN or inf (first at row {bad[0]}, column {bad[1]})")
    if np.max(np.abs(arr)) > _MAX_ABS_COORD:
        raise ValueError(f"{name}: coordinates beyond {_MAX_ABS_COORD:g} in magnitude are refused")
    return arr, single


def _smoothstep5(u):
    """Quintic smoothstep 6u^5 - 15u^4 + 10u^3 on [0, 1] and its derivative."""
    u = np.clip(u, 0.0, 1.0)
    s = u * u * u * (u * (6.0 * u - 15.0) + 10.0)
    ds = 30.0 * u * u * (u - 1.0) * (u - 1.0)
    return s, ds


class FlowField(BaseEstimator):
    """A learned flow field ``xdot = sum_k h_k(x) (A_k x + b_k)``.

    Parameters
    ----------
    n_components : int or "bic", default=8
        Number of Gaussian components K, or ``"bic"`` to choose K in
        ``1 .. max_components`` by the Bayesian information criterion of the
        position mixture. The mixtures are fitted by scikit-learn's
        ``GaussianMixture`` EM (full covariances, k-means start), batched over
        the components (:func:`drake_flowfield.learning.mixture.fit_gaussian_mixture`,
        equal to sklearn's fit to about 1e-9), and scored by its BIC.
    weighting : {"independent", "gmm", "gated"}, default="independent"
        The weighting scheme (see the module docstring).
    random_state : int, default=0
        Seed of the EM initialisation.
    max_components : int, default=15
        Upper end of the BIC search.
    reg_covar : float, default=1e-4
        Added to the diagonal of each covariance, relative to the data's
        variance (the data are scaled to unit variance for EM). Keeps
        degenerate data (points on a line) well conditioned.
    ridge : float, default=1e-3
        Ridge factor of the weighted least squares for ``A_k``: the penalty is
        ``ridge * trace(Cxx_k) / d`` with ``Cxx_k`` the weighted position
        scatter of component k.
    c_bounds : tuple of float, default=(0.05, 20.0)
        Search interval of the scale factor c of the independent weights.
    gate_radii : tuple of float, default=(3.0, 5.0)
        Inner and outer Mahalanobis radius of the gate of the gated scheme.
    min_std : float, default=0.0
        Absolute floor on every component's standard deviation, in data
        units: ``min_std**2`` is added to the diagonal of each learned
        covariance. On the robot, where demonstrations drawn on a board form a
        thin sheet, a floor of about 1 cm keeps the region from being thinner
        than the arm's tracking error.
    n_init : int, default=1
        EM restarts.
    max_iter : int, default=200
        EM iterations.

    Attributes
    ----------
    n_components_ : int
        K.
    dim_ : int
        d, the dimension of the task space.
    means_ : ndarray, shape (K, d)
    covariances_ : ndarray, shape (K, d, d)
        Full covariances of the position mixture.
    A_ : ndarray, shape (K, d, d)
    b_ : ndarray, shape (K, d)
        Local affine systems, ``xdot = A_k x + b_k``.
    c_ : float
        Scale factor of the independent weights (eq. 4), fitted for every
        scheme (only ``"independent"`` uses it). For a :meth:`union` of skills
        with different factors it is the array ``component_c_``.
    component_c_ : ndarray, shape (K,)
        The scale factor of each component.
    component_skill_ : ndarray of int, shape (K,)
        Index into ``skill_names_`` of the skill each component belongs to.
    skill_names_ : list of str
    """

    def __init__(self, n_components=8, weighting="independent", *, random_state=0,
                 max_components=15, reg_covar=1e-4, ridge=1e-3, c_bounds=(0.05, 20.0),
                 gate_radii=(3.0, 5.0), min_std=0.0, n_init=1, max_iter=200):
        self.n_components = n_components
        self.weighting = weighting
        self.random_state = random_state
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.ridge = ridge
        self.c_bounds = c_bounds
        self.gate_radii = gate_radii
        self.min_std = min_std
        self.n_init = n_init
        self.max_iter = max_iter

    # ------------------------------------------------------------------ fit
    def _check_params(self):
        if self.weighting not in WEIGHTINGS:
            raise ValueError(
                f"weighting: unknown scheme {self.weighting!r}; choose one of {', '.join(WEIGHTINGS)}")
        k = self.n_components
        if isinstance(k, str):
            if k != "bic":
                raise ValueError(f"n_components: expected an int >= 1 or 'bic', got {k!r}")
        elif isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            raise ValueError(f"n_components: expected an int >= 1 or 'bic', got {k!r}")
        elif k < 1:
            raise ValueError(f"n_components: must be >= 1, got {k}")
        if not isinstance(self.max_components, (int, np.integer)) or self.max_components < 1:
            raise ValueError(f"max_components: must be an int >= 1, got {self.max_components!r}")
        for name in ("reg_covar", "ridge", "min_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        lo, hi = self._pair("c_bounds")
        if not 0 < lo < hi:
            raise ValueError(f"c_bounds: need 0 < low < high, got {self.c_bounds!r}")
        r_in, r_out = self._pair("gate_radii")
        if not 0 < r_in < r_out:
            raise ValueError(f"gate_radii: need 0 < inner < outer, got {self.gate_radii!r}")

    def _pair(self, name):
        v = getattr(self, name)
        try:
            lo, hi = (float(t) for t in v)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a pair of numbers, got {v!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"{name}: must be finite, got {v!r}")
        return lo, hi

    def fit(self, X, Xdot):
        """Learn the field from demonstration positions and velocities.

        Parameters
        ----------
        X : array, shape (N, d)
            Stacked demonstration positions.
        Xdot : array, shape (N, d)
            The velocities at those positions [units of X per second].

        Returns
        -------
        self : FlowField
        """
        self._check_params()
        X, _ = _as_points(X, "X")
        Xdot, _ = _as_points(Xdot, "Xdot")
        if Xdot.shape != X.shape:
            raise ValueError(f"Xdot: shape {Xdot.shape} does not match X's shape {X.shape}")
        n, d = X.shape
        center = X.mean(axis=0)
        scale = float(np.sqrt(np.mean(np.var(X, axis=0))))
        if not scale > 1e-12 * max(1.0, float(np.max(np.abs(X)))):
            raise ValueError("X: all positions are equal; a flow field needs positions that vary")
        Z = (X - center) / scale

        if self.n_components == "bic":
            k_max = min(int(self.max_components), n // 2)
            if k_max < 1:
                raise ValueError(f"X: {n} samples are too few to fit even one component (need >= 2)")
            candidates = range(1, k_max + 1)
        else:
            k = int(self.n_components)
            if n < 2 * k:
                raise ValueError(
                    f"X: {n} samples are too few for n_components={k} (need at least {2 * k}, "
                    "two per component)")
            candidates = [k]
        # One BLAS/OpenMP thread: the matrices of EM here are d x d (d <= 3) and
        # (N, K); several threads only contend (on a loaded 2-core machine
        # they made the BIC search of a LASA motion six times slower).
        with threadpool_limits(limits=1):
            best = self._search_components(Z, candidates)
        gm = best[1]
        for name in ("A_", "b_"):      # a previous fit's systems (another K or d)
            self.__dict__.pop(name, None)
        self.n_components_ = int(gm.n_components)
        self.dim_ = d
        self.means_ = center + scale * gm.means_
        self.covariances_ = scale ** 2 * gm.covariances_ + float(self.min_std) ** 2 * np.eye(d)
        self.bic_ = float(best[0]) if len(candidates) > 1 else None
        self.component_skill_ = np.zeros(self.n_components_, dtype=int)
        self.skill_names_ = ["skill"]
        self._set_geometry()
        r2 = self._r2(X)
        self.c_ = self._fit_c(r2)
        self.component_c_ = np.full(self.n_components_, self.c_)
        self._prepare()
        self.A_, self.b_ = self._fit_affine(X, Xdot, self._weights_from_r2(r2))
        self._prepare()
        return self

    def _search_components(self, Z, candidates):
        """Fit a Gaussian mixture for each candidate K; return (score, best mixture).

        The EM of scikit-learn's GaussianMixture (full covariances, k-means
        start), batched over the components (:mod:`drake_flowfield.learning.mixture`).
        """
        best = None
        for k in candidates:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                gm = fit_gaussian_mixture(Z, k, reg_covar=self.reg_covar + 1e-9,
                                          random_state=self.random_state, n_init=self.n_init,
                                          max_iter=self.max_iter)
            score = gm.bic(Z) if len(candidates) > 1 else 0.0
            if best is None or score < best[0]:
                best = (score, gm)
        return best

    def c_criterion(self, c, X=None):
        """The corrected eq. (5): ``L(c) = sum_i (sum_k exp(-r_ik^2 / (2c)) - 1)^2``.

        Parameters
        ----------
        c : float or array, shape (M,)
            Scale factors to evaluate.
        X : array, shape (N, d), optional
            Positions; the training positions' Mahalanobis distances are not
            stored, so X is required.

        Returns
        -------
        float or ndarray, shape (M,)
        """
        self._check_fitted()
        if X is None:
            raise ValueError("X: the positions at which to evaluate the criterion are required")
        X, _ = _as_points(X, "X", self.dim_)
        return self._criterion(self._r2(X), c)

    @staticmethod
    def _criterion(r2, c):
        c_arr = np.atleast_1d(np.asarray(c, dtype=float))
        out = np.array([np.sum((np.exp(-0.5 * r2 / ci).sum(axis=1) - 1.0) ** 2) for ci in c_arr])
        return out if np.ndim(c) else float(out[0])

    def _fit_c(self, r2) -> float:
        lo, hi = self._pair("c_bounds")
        grid = np.geomspace(lo, hi, 41)
        values = self._criterion(r2, grid)
        i = int(np.argmin(values))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        res = minimize_scalar(lambda lc: self._criterion(r2, math.exp(lc)),
                              bounds=(math.log(a), math.log(b)), method="bounded",
                              options={"xatol": 1e-6})
        c = float(math.exp(res.x))
        return c if self._criterion(r2, c) <= values[i] else float(grid[i])

    def _fit_affine(self, X, Xdot, H):
        """Weighted ridge least squares of each ``xdot = A_k x + b_k``."""
        n, d = X.shape
        K = H.shape[1]
        A = np.zeros((K, d, d))
        b = np.zeros((K, d))
        for k in range(K):
            w = H[:, k]
            W = w.sum()
            if W <= 1e-12:
                # A component no training point activates commands nothing.
                continue
            mx = w @ X / W
            mv = w @ Xdot / W
            dx = X - mx
            dv = Xdot - mv
            Cxx = (dx * w[:, None]).T @ dx / W
            Cvx = (dv * w[:, None]).T @ dx / W
            lam = self.ridge * max(np.trace(Cxx) / d, np.trace(self.covariances_[k]) / d * 1e-6)
            A[k] = np.linalg.solve(Cxx + lam * np.eye(d), Cvx.T).T
            b[k] = mv - A[k] @ mx
        return A, b

    # ------------------------------------------------------------ geometry
    def _set_geometry(self):
        """Precompute precisions and log-determinants from means_/covariances_."""
        cov = np.asarray(self.covariances_, dtype=float)
        try:
            L = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise ValueError("covariances_: a covariance is not symmetric positive definite") from None
        eye = np.broadcast_to(np.eye(cov.shape[1]), cov.shape)
        Linv = np.linalg.solve(L, eye)
        self._prec = np.einsum("kji,kjl->kil", Linv, Linv)        # S_k^-1
        self._prec = 0.5 * (self._prec + np.swapaxes(self._prec, 1, 2))
        self._half_logdet = np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)

    #: The learned arrays the evaluation caches are computed from.
    _CACHED_FROM = ("means_", "covariances_", "component_c_", "A_", "b_")

    def _prepare(self):
        """Compute the evaluation caches (precisions, gate, stacked systems) from the
        learned arrays, and remember which arrays they came from: a reassigned
        array is noticed by identity (the learned arrays are made read-only, so
        they cannot change in place)."""
        self._check_params()          # (they may have been set after the fit)
        self._freeze()
        self._set_geometry()
        self._inv_c = 1.0 / np.asarray(self.component_c_, dtype=float)
        r_in, r_out = self._pair("gate_radii")
        self._gate = (r_in ** 2, r_out ** 2 - r_in ** 2)
        self._stack()
        self._prepared_for = self._current_arrays()
        # The caches also depend on these parameters (the gate, the scheme).
        self._prepared_params = (self.weighting, self.gate_radii)

    def _is_prepared(self) -> bool:
        attrs = self.__dict__
        held = attrs.get("_prepared_for")
        if held is None:
            return False
        get = attrs.get          # (written out: this runs at every control step)
        return (held[0] is get("means_") and held[1] is get("covariances_")
                and held[2] is get("component_c_") and held[3] is get("A_")
                and held[4] is get("b_")
                and attrs.get("_prepared_params") == (self.weighting, self.gate_radii))

    def _current_arrays(self) -> tuple:
        """The arrays the caches were computed from, as they are now (None if unset)."""
        return tuple(self.__dict__.get(name) for name in self._CACHED_FROM)

    def __setstate__(self, state):
        """After a copy or unpickling: the learned arrays read-only again.

        (numpy gives copies writable arrays, while the caches' identity check
        would still pass, so an in-place edit of a copy would go unnoticed.)
        """
        super().__setstate__(state)
        self._freeze()

    def _freeze(self):
        """Make the learned arrays read-only (edits must reassign them)."""
        for name in self._CACHED_FROM:
            arr = getattr(self, name, None)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)

    def _stack(self):
        """Stack the K precisions and local systems side by side for one matrix product.

        ``x @ _P_cat`` is (N, K d) with block k equal to ``S_k^-1 x`` (the
        precisions are symmetric) and ``x @ _A_cat`` has block k equal to
        ``A_k x``: one GEMM instead of K small products or an einsum.
        """
        K, d = np.shape(self.means_)
        A = np.asarray(self.A_, dtype=float) if hasattr(self, "A_") else np.zeros((K, d, d))
        b = np.asarray(self.b_, dtype=float) if hasattr(self, "b_") else np.zeros((K, d))
        self._P_cat = np.ascontiguousarray(self._prec.transpose(2, 0, 1).reshape(d, K * d))
        self._Pmu = np.einsum("kde,ke->kd", self._prec, self.means_)        # S_k^-1 mu_k
        self._A_cat = np.ascontiguousarray(A.transpose(2, 0, 1).reshape(d, K * d))
        self._b_flat = b.reshape(K * d).copy()
        # Single points: [S_k^-1 (x - mu_k) | A_k x + b_k] in one product.
        self._PA_cat = np.ascontiguousarray(np.hstack([self._P_cat, self._A_cat]))
        self._PA_off = np.concatenate([-self._Pmu.reshape(K * d), self._b_flat])
        self._neg_half_inv_c = -0.5 * self._inv_c
        self._neg_inv_c = -self._inv_c

    def _r2(self, X):
        diff = X[:, None, :] - self.means_[None, :, :]
        return np.einsum("nkd,kde,nke->nk", diff, self._prec, diff)

    def _weights_from_r2(self, r2):
        if self.weighting == "independent":
            return np.exp(-0.5 * r2 * self._inv_c)
        logp = -0.5 * r2 - self._half_logdet[None, :]
        logp -= logp.max(axis=1, keepdims=True)
        h = np.exp(logp)
        h /= h.sum(axis=1, keepdims=True)
        if self.weighting == "gated":
            h *= self._gate_terms(r2)[0][:, None]
        return h

    def _gate_terms(self, r2):
        """The gate g (N,), and s_k (N, K), ds_k/d(r2) (N, K), 1 - s_k (N, K)."""
        a2, span = self._gate
        u = (r2 - a2) / span
        step, dstep = _smoothstep5(u)
        s = 1.0 - step                      # 1 inside r_in, 0 beyond r_out
        one_minus = step
        g = 1.0 - np.prod(one_minus, axis=1)
        ds_dr2 = -dstep / span
        return g, s, ds_dr2, one_minus

    # ----------------------------------------------------------- evaluate
    def _check_fitted(self):
        check_is_fitted(self, ["means_", "A_"])
        if not self._is_prepared():
            self._prepare()

    def _evaluate_reference(self, X, Xdot=None):
        """Weights (N, K), velocity (N, d) and, if Xdot is given, acceleration.

        The readable reference implementation (einsum per term), kept to test
        the optimised :meth:`_evaluate` and :meth:`velocity_acceleration_weights`
        against (``tests/test_perf.py``).
        """
        N, d = X.shape
        K = self.n_components_
        H = np.empty((N, K))
        V = np.empty((N, d))
        Acc = np.empty((N, d)) if Xdot is not None else None
        for start in range(0, N, _BLOCK):
            sl = slice(start, min(start + _BLOCK, N))
            x = X[sl]
            diff = x[:, None, :] - self.means_[None, :, :]              # (n, K, d)
            Pd = np.einsum("kde,nke->nkd", self._prec, diff)              # S^-1 (x - mu)
            r2 = np.einsum("nkd,nkd->nk", diff, Pd)
            f = np.einsum("kde,ne->nkd", self.A_, x) + self.b_[None]     # A_k x + b_k
            if self.weighting == "independent":
                h = np.exp(-0.5 * r2 * self._inv_c)
            else:
                logp = -0.5 * r2 - self._half_logdet[None, :]
                logp -= logp.max(axis=1, keepdims=True)
                hg = np.exp(logp)
                hg /= hg.sum(axis=1, keepdims=True)
                if self.weighting == "gated":
                    g, s, ds_dr2, one_minus = self._gate_terms(r2)
                    h = hg * g[:, None]
                else:
                    h = hg
            H[sl] = h
            V[sl] = np.einsum("nk,nkd->nd", h, f)
            if Xdot is None:
                continue
            xd = Xdot[sl]
            dr2 = 2.0 * np.einsum("nkd,nd->nk", Pd, xd)                   # d(r2)/dt
            if self.weighting == "independent":
                dh = -0.5 * h * dr2 * self._inv_c
            else:
                dlogp = -0.5 * dr2
                dhg = hg * (dlogp - np.sum(hg * dlogp, axis=1, keepdims=True))
                if self.weighting == "gated":
                    # g = 1 - prod_k (1 - s_k), so dg = sum_k ds_k prod_{j != k} (1 - s_j).
                    n_, K_ = one_minus.shape
                    ones = np.ones((n_, 1))
                    prefix = np.cumprod(np.hstack([ones, one_minus[:, :-1]]), axis=1)
                    suffix = np.cumprod(np.hstack([ones, one_minus[:, :0:-1]]), axis=1)[:, ::-1]
                    dg = np.sum((ds_dr2 * dr2) * prefix * suffix, axis=1)
                    dh = dhg * g[:, None] + hg * dg[:, None]
                else:
                    dh = dhg
            Axd = np.einsum("kde,ne->nkd", self.A_, xd)
            Acc[sl] = np.einsum("nk,nkd->nd", dh, f) + np.einsum("nk,nkd->nd", h, Axd)
        return H, V, Acc

    def _weights_parts(self, r2):
        """Weights h (n, K) (or (K,)) from r2, and what their rate needs (see _weights_rate)."""
        if self.weighting == "independent":
            return np.exp(-0.5 * r2 * self._inv_c), None
        logp = -0.5 * r2 - self._half_logdet
        logp -= logp.max(axis=-1, keepdims=True)
        hg = np.exp(logp)
        hg /= hg.sum(axis=-1, keepdims=True)
        if self.weighting == "gmm":
            return hg, hg
        g, _, ds_dr2, one_minus = self._gate_terms(np.atleast_2d(r2))
        g = g.reshape(r2.shape[:-1] + (1,))
        return hg * g, (hg, g, ds_dr2, one_minus)

    def _weights_rate(self, h, parts, dr2):
        """dh/dt (as h) from the weights, their parts and dr2 = d(r2)/dt."""
        if self.weighting == "independent":
            return -0.5 * h * dr2 * self._inv_c
        dlogp = -0.5 * dr2
        if self.weighting == "gmm":
            return h * (dlogp - np.sum(h * dlogp, axis=-1, keepdims=True))
        hg, g, ds_dr2, one_minus = parts
        dhg = hg * (dlogp - np.sum(hg * dlogp, axis=-1, keepdims=True))
        ones = np.ones((one_minus.shape[0], 1))
        prefix = np.cumprod(np.hstack([ones, one_minus[:, :-1]]), axis=1)
        suffix = np.cumprod(np.hstack([ones, one_minus[:, :0:-1]]), axis=1)[:, ::-1]
        dg = np.sum((ds_dr2 * np.atleast_2d(dr2)) * prefix * suffix, axis=1)
        return dhg * g + hg * dg.reshape(g.shape)

    def _evaluate(self, X, Xdot=None, *, along_own=False):
        """Weights (N, K), velocity (N, d) and acceleration (N, d) or None.

        The acceleration is taken along ``Xdot`` if given, along the field's
        own velocity if ``along_own``, else not computed. Same formulas as
        :meth:`_evaluate_reference`; the K precisions and local systems are
        stacked (:meth:`_stack`) so that each term is one matrix product, and
        intermediate terms are shared between velocity and acceleration.
        """
        N, d = X.shape
        K = self.n_components_
        H = np.empty((N, K))
        V = np.empty((N, d))
        want_acc = along_own or Xdot is not None
        Acc = np.empty((N, d)) if want_acc else None
        for start in range(0, N, _BLOCK):
            sl = slice(start, min(start + _BLOCK, N))
            x = X[sl]
            n = x.shape[0]
            diff = x[:, None, :] - self.means_                              # (n, K, d)
            Pd = (x @ self._P_cat).reshape(n, K, d) - self._Pmu             # S^-1 (x - mu)
            r2 = np.einsum("nkd,nkd->nk", diff, Pd)
            f = (x @ self._A_cat + self._b_flat).reshape(n, K, d)           # A_k x + b_k
            h, parts = self._weights_parts(r2)
            v = np.matmul(h[:, None, :], f)[:, 0, :]
            H[sl] = h
            V[sl] = v
            if not want_acc:
                continue
            xd = v if along_own else Xdot[sl]
            dr2 = 2.0 * np.matmul(Pd, xd[:, :, None])[:, :, 0]             # d(r2)/dt
            dh = self._weights_rate(h, parts, dr2)
            Axd = (xd @ self._A_cat).reshape(n, K, d)
            Acc[sl] = np.matmul(dh[:, None, :], f)[:, 0, :] + np.matmul(h[:, None, :], Axd)[:, 0, :]
        return H, V, Acc

    def velocity_acceleration_weights(self, x, xdot=None):
        """Velocity, acceleration and weights at one point: the control loop's fast path.

        Equal (to rounding) to ``velocity(x)``, ``acceleration(x, xdot)`` (or
        along ``velocity(x)`` when ``xdot`` is None) and ``weights(x)``, in one
        pass without the per-call validation of arrays of points. With numba
        installed (the ``fast`` extra) the arithmetic is a compiled kernel
        (:func:`drake_flowfield.learning._field_kernel.field_point`), equal to this numpy
        code to rounding.

        Parameters
        ----------
        x : array, shape (d,)
            Position.
        xdot : array, shape (d,), optional
            Velocity along which to differentiate; default the field's own
            velocity at x.

        Returns
        -------
        v : ndarray, shape (d,)
        a : ndarray, shape (d,)
        h : ndarray, shape (K,)

        Raises
        ------
        ValueError
            If x or xdot is not a finite (d,) array, or a coordinate of x is
            beyond 1e12 in magnitude.
        """
        if not self._is_prepared():
            self._check_fitted()     # (the full check once; then only a cheap one)
        d, K = self.dim_, self.n_components_
        x = self._point(x, "x")
        if _numba.ENABLED and _numba.ready():
            along_own = xdot is None
            xd = x if along_own else self._point(xdot, "xdot", check_range=False)
            a2, span = self._gate
            try:
                return field_point(x, xd, along_own, self.means_, self._P_cat,
                                            self._Pmu, self._A_cat, self._b_flat, self._inv_c,
                                            self._half_logdet, a2, span,
                                            SCHEMES[self.weighting])
            except Exception as err:     # a numba failure: numpy from now on
                _numba.disable(err)
        Pd, f = (x @ self._PA_cat + self._PA_off).reshape(2, K, d)   # S_k^-1 (x - mu_k), A_k x + b_k
        r2 = np.add.reduce((x - self.means_) * Pd, axis=1)
        if self.weighting == "independent":
            # As _weights_parts and _weights_rate, with their constants folded.
            h = np.exp(r2 * self._neg_half_inv_c)
            v = h @ f
            xd = v if xdot is None else self._point(xdot, "xdot", check_range=False)
            dh = (Pd @ xd) * (h * self._neg_inv_c)
        else:
            h, parts = self._weights_parts(r2)
            v = h @ f
            xd = v if xdot is None else self._point(xdot, "xdot", check_range=False)
            dh = self._weights_rate(h, parts, 2.0 * (Pd @ xd))
        a = dh @ f + h @ (xd @ self._A_cat).reshape(K, d)
        return v, a, h

    def _point(self, x, name, check_range=True):
        """A single point as a float (d,) array, validated cheaply."""
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name}: expected an array of numbers ({err})") from None
        if arr.shape != (self.dim_,):
            raise ValueError(f"{name}: a single point must have shape ({self.dim_},), "
                             f"got shape {arr.shape}")
        vals = arr.tolist()
        if not math.isfinite(sum(vals)):        # (a NaN or inf makes the sum non-finite)
            if not all(map(math.isfinite, vals)):
                raise ValueError(f"{name}: contains NaN or inf")
            m = math.inf                       # finite entries whose sum overflows
        else:
            m = max(map(abs, vals))
        if check_range and m > _MAX_ABS_COORD:
            raise ValueError(f"{name}: coordinates beyond {_MAX_ABS_COORD:g} in magnitude are refused")
        return arr

    def weights(self, X):
        """The weights ``h_k(x)`` of the field's scheme.

        Parameters
        ----------
        X : array, shape (N, d) or (d,)

        Returns
        -------
        H : ndarray, shape (N, K) or (K,)
        """
        self._check_fitted()
        X, single = _as_points(X, "X", self.dim_)
        H = self._evaluate(X)[0]
        return H[0] if single else H

    def velocity(self, X):
        """The commanded velocity, eq. (1).

        Parameters
        ----------
        X : array, shape (N, d) or (d,)
            Positions.

        Returns
        -------
        Xdot : ndarray, shape (N, d) or (d,)
            Velocities [units of X per second].
        """
        self._check_fitted()
        X, single = _as_points(X, "X", self.dim_)
        V = self._evaluate(X)[1]
        return V[0] if single else V

    def acceleration(self, X, Xdot):
        """The exact time derivative of eq. (1) along the velocity ``Xdot``.

        Parameters
        ----------
        X : array, shape (N, d) or (d,)
            Positions.
        Xdot : array, same shape as X
            Velocities along which to differentiate (the field's own velocity
            for the acceleration of its flow).

        Returns
        -------
        Xddot : ndarray, shape (N, d) or (d,)
        """
        self._check_fitted()
        X, single = _as_points(X, "X", self.dim_)
        Xdot, single_v = _as_points(Xdot, "Xdot", self.dim_)
        if Xdot.shape != X.shape:
            raise ValueError(f"Xdot: shape {Xdot.shape} does not match X's shape {X.shape}")
        A = self._evaluate(X, Xdot)[2]
        return A[0] if single else A

    def velocity_and_acceleration(self, X):
        """Velocity and the acceleration of the field's own flow (along itself).

        Returns
        -------
        V, Acc : ndarray, shape (N, d) or (d,) each
        """
        self._check_fitted()
        X, single = _as_points(X, "X", self.dim_)
        _, V, Acc = self._evaluate(X, along_own=True)
        return (V[0], Acc[0]) if single else (V, Acc)

    def mahalanobis(self, X):
        """Mahalanobis distance of each point to each component (covariances_).

        Returns
        -------
        R : ndarray, shape (N, K) or (K,)
        """
        self._check_fitted()
        X, single = _as_points(X, "X", self.dim_)
        R = np.sqrt(np.maximum(self._r2(X), 0.0))
        return R[0] if single else R

    def rollout(self, x0, dt, n_steps, *, method="rk4"):
        """Integrate the field from ``x0`` with a fixed step.

        Parameters
        ----------
        x0 : array, shape (d,)
            Start position.
        dt : float
            Step [s], > 0.
        n_steps : int
            Number of steps, >= 0.
        method : {"rk4", "euler"}
            Classical fourth-order Runge-Kutta (default) or explicit Euler.

        Returns
        -------
        path : ndarray, shape (n_steps + 1, d)
            ``path[0] = x0``.
        """
        self._check_fitted()
        x, _ = _as_points(np.asarray(x0, dtype=float).reshape(-1), "x0", self.dim_)
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: must be a finite number > 0, got {dt!r}")
        if isinstance(n_steps, (bool, np.bool_)) or not isinstance(n_steps, (int, np.integer)) \
                or n_steps < 0:
            raise ValueError(f"n_steps: must be an int >= 0, got {n_steps!r}")
        if method not in ("rk4", "euler"):
            raise ValueError(f"method: expected 'rk4' or 'euler', got {method!r}")
        out = np.empty((n_steps + 1, self.dim_))
        out[0] = x[0]
        f = lambda p: self._evaluate(p)[1]  # noqa: E731
        for i in range(n_steps):
            if method == "euler":
                x = x + dt * f(x)
            else:
                k1 = f(x)
                k2 = f(x + 0.5 * dt * k1)
                k3 = f(x + 0.5 * dt * k2)
                k4 = f(x + dt * k3)
                x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            # Keep a diverging gmm rollout finite instead of overflowing.
            x = np.clip(x, -_MAX_ABS_COORD, _MAX_ABS_COORD)
            out[i + 1] = x[0]
        return out

    # -------------------------------------------------------------- union
    @classmethod
    def union(cls, fields, *, names=None, weighting=None):
        """Pool the components of separately fitted fields into one field.

        The union's weights per scheme:

        - ``independent``: each component keeps its own ``c S_k``, so each
          weight is exactly the weight it had in its own skill; the union's
          region is the union of the skills' regions.
        - ``gmm``: the likelihoods are renormalised over all K components, so
          skills compete and one of them is active everywhere.
        - ``gated``: the gmm weights of the union times the gate over all
          components: 1 near any skill, 0 beyond ``gate_radii[1]`` of all.

        Parameters
        ----------
        fields : sequence of FlowField
            Fitted fields of the same dimension (and gate radii).
        names : sequence of str, optional
            One name per field (default ``skill0``, ``skill1``, ...).
        weighting : str, optional
            Scheme of the union; default: the fields' common scheme.

        Returns
        -------
        FlowField
        """
        fields = list(fields)
        if not fields:
            raise ValueError("fields: need at least one fitted FlowField")
        for i, f in enumerate(fields):
            if not isinstance(f, FlowField):
                raise ValueError(f"fields[{i}]: expected a FlowField, got {type(f).__name__}")
            f._check_fitted()
        dims = {f.dim_ for f in fields}
        if len(dims) != 1:
            raise ValueError(f"fields: dimensions differ ({sorted(dims)})")
        if weighting is None:
            schemes = {f.weighting for f in fields}
            if len(schemes) != 1:
                raise ValueError(f"fields: weighting schemes differ ({sorted(schemes)}); pass weighting=")
            weighting = schemes.pop()
        radii = {tuple(map(float, f.gate_radii)) for f in fields}
        if len(radii) != 1:
            raise ValueError(f"fields: gate_radii differ ({sorted(radii)})")
        if names is None:
            names = [f"skill{i}" for i in range(len(fields))]
        names = [str(n) for n in names]
        if len(names) != len(fields):
            raise ValueError(f"names: {len(names)} names for {len(fields)} fields")
        skill_names, skill_index = [], []
        for f, base in zip(fields, names):
            own = f.skill_names_ if len(fields) == 1 else [base] if len(f.skill_names_) == 1 else \
                [f"{base}.{s}" for s in f.skill_names_]
            offset = len(skill_names)
            skill_names += own
            skill_index.append(np.asarray(f.component_skill_) + offset)
        params = fields[0].get_params()
        params.update(weighting=weighting, n_components=int(sum(f.n_components_ for f in fields)))
        out = cls(**params)
        out._set_fitted(
            means=np.concatenate([f.means_ for f in fields]),
            covariances=np.concatenate([f.covariances_ for f in fields]),
            A=np.concatenate([f.A_ for f in fields]),
            b=np.concatenate([f.b_ for f in fields]),
            component_c=np.concatenate([f.component_c_ for f in fields]),
            component_skill=np.concatenate(skill_index),
            skill_names=skill_names)
        return out

    def _set_fitted(self, *, means, covariances, A, b, component_c, component_skill, skill_names):
        self.means_ = np.array(means, dtype=float)
        self.covariances_ = np.array(covariances, dtype=float)
        self.A_ = np.array(A, dtype=float)
        self.b_ = np.array(b, dtype=float)
        self.n_components_, self.dim_ = self.means_.shape
        self.component_c_ = np.array(component_c, dtype=float)
        self.c_ = float(self.component_c_[0]) if np.all(self.component_c_ == self.component_c_[0]) \
            else self.component_c_.copy()
        self.component_skill_ = np.array(component_skill, dtype=int)
        self.skill_names_ = list(skill_names)
        self.bic_ = None
        self._prepare()

    # ---------------------------------------------------------- save/load
    def to_dict(self) -> dict:
        """The model as plain JSON-compatible data (see :meth:`save`)."""
        self._check_fitted()
        params = self.get_params()
        params["c_bounds"] = [float(v) for v in self.c_bounds]
        params["gate_radii"] = [float(v) for v in self.gate_radii]
        for key in ("random_state",):
            if isinstance(params[key], np.integer):
                params[key] = int(params[key])
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "params": params,
            "fitted": {
                "means": self.means_.tolist(),
                "covariances": self.covariances_.tolist(),
                "A": self.A_.tolist(),
                "b": self.b_.tolist(),
                "component_c": self.component_c_.tolist(),
                "component_skill": self.component_skill_.tolist(),
                "skill_names": list(self.skill_names_),
            },
        }

    def save(self, path) -> Path:
        """Write the model to a JSON file (written to a temporary file, then renamed).

        Format (version 1): a JSON object with ``"format":
        "drake_flowfield.FlowField"``, ``"version": 1``, ``"params"`` (the
        constructor's keyword arguments) and ``"fitted"`` with ``means`` (K, d),
        ``covariances`` (K, d, d), ``A`` (K, d, d), ``b`` (K, d),
        ``component_c`` (K,), ``component_skill`` (K,) and ``skill_names``.
        Floats are written with Python's shortest round-trip repr, so loading
        gives bit-identical arrays. Nothing in the file is ever executed.
        """
        data = self.to_dict()
        path = Path(path)
        if not path.parent.is_dir():
            raise ValueError(f"path: the folder {str(path.parent)!r} does not exist")
        text = json.dumps(data, indent=1, allow_nan=False)
        return atomic_write_text(path, text)

    @classmethod
    def load(cls, path) -> "FlowField":
        """Read a model written by :meth:`save`.

        Raises
        ------
        ValueError
            If the file is not a FlowField file (corrupt, truncated, binary,
            another format), is of a newer format version, or holds arrays of
            inconsistent shapes or non-finite values.
        FileNotFoundError
            If the file does not exist.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"path: no model file at {str(path)!r}")
        raw = path.read_bytes()
        try:
            data = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a FlowField model file (binary content, not JSON text; "
                             "pickles and other binary formats are never loaded)") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not a valid FlowField model file (corrupt or truncated JSON: "
                             f"{err.msg} at line {err.lineno})") from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data, *, source="data") -> "FlowField":
        """Build a model from :meth:`to_dict`'s output, validating everything."""
        if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
            raise ValueError(f"{source}: not a FlowField model (missing format {FORMAT_NAME!r})")
        version = data.get("version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise ValueError(f"{source}: the format version is missing or not an integer")
        if version > FORMAT_VERSION:
            raise ValueError(f"{source}: format version {version} is newer than this "
                             f"drake_flowfield reads (<= {FORMAT_VERSION}); upgrade drake_flowfield")
        if version < 1:
            raise ValueError(f"{source}: invalid format version {version}")
        params, fitted = data.get("params"), data.get("fitted")
        if not isinstance(params, dict) or not isinstance(fitted, dict):
            raise ValueError(f"{source}: 'params' and 'fitted' must be objects")
        known = set(cls().get_params())
        unknown = set(params) - known
        if unknown:
            raise ValueError(f"{source}: unknown parameters {sorted(unknown)}")
        try:
            model = cls(**params)
            model._check_params()
        except (TypeError, ValueError) as err:
            raise ValueError(f"{source}: invalid parameters ({err})") from None

        def arr(key, ndim, dtype=float):
            if key not in fitted:
                raise ValueError(f"{source}: fitted.{key} is missing")
            try:
                a = np.array(fitted[key], dtype=dtype)
            except (TypeError, ValueError):
                raise ValueError(f"{source}: fitted.{key} is not a numeric array") from None
            if a.ndim != ndim:
                raise ValueError(f"{source}: fitted.{key} must have {ndim} dimensions, got {a.ndim}")
            if dtype is float and not np.all(np.isfinite(a)):
                raise ValueError(f"{source}: fitted.{key} contains NaN or inf")
            return a

        means = arr("means", 2)
        K, d = means.shape
        if K < 1 or d < 1:
            raise ValueError(f"{source}: fitted.means is empty")
        shapes = {"covariances": (K, d, d), "A": (K, d, d), "b": (K, d), "component_c": (K,),
                  "component_skill": (K,)}
        values = {}
        for key, shape in shapes.items():
            a = arr(key, len(shape), int if key == "component_skill" else float)
            if a.shape != shape:
                raise ValueError(f"{source}: fitted.{key} has shape {a.shape}, expected {shape}")
            values[key] = a
        names = fitted.get("skill_names")
        if not isinstance(names, list) or not all(isinstance(s, str) for s in names):
            raise ValueError(f"{source}: fitted.skill_names must be a list of strings")
        if np.any(values["component_c"] <= 0):
            raise ValueError(f"{source}: fitted.component_c must be > 0")
        if np.any(values["component_skill"] < 0) or np.any(values["component_skill"] >= len(names)):
            raise ValueError(f"{source}: fitted.component_skill indexes outside skill_names")
        model._set_fitted(means=means, covariances=values["covariances"], A=values["A"],
                          b=values["b"], component_c=values["component_c"],
                          component_skill=values["component_skill"], skill_names=names)
        return model

    # ------------------------------------------------------------ report
    def describe(self) -> str:
        """A short human-readable summary of the fitted field."""
        self._check_fitted()
        c = self.c_ if np.ndim(self.c_) == 0 else "per component"
        return (f"FlowField(weighting={self.weighting!r}, K={self.n_components_}, d={self.dim_}, "
                f"c={c if isinstance(c, str) else f'{c:.3f}'}, skills={self.skill_names_})")

"""The flow field: a Gaussian mixture whose components carry local affine systems.

The commanded velocity at a position ``x`` is eq. (1) of Pistillo, Calinon and
Caldwell (IROS 2011)::

    xdot_d(x) = sum_k h_k(x) (A_k x + b_k)

with one of three weighting schemes ``h_k`` (docs/method.md, section 1):

``"independent"`` (eq. 4, the paper's contribution)
    ``h_k(x) = exp(-0.5 (x - mu_k)^T (c S_k)^-1 (x - mu_k))``: the Gaussian of
    covariance ``c S_k`` divided by its own peak. Each weight lies in [0, 1],
    equals 1 at ``mu_k``, depends on component k alone and fades to 0 away
    from the data. ``c`` minimises ``L(c) = sum_i (sum_k h_k(x_i) - 1)^2``,
    the corrected eq. (5) (docs/method.md, section 2).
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
``xdot`` (the corrected eq. 6, docs/method.md, section 4)::

    xddot_d = sum_k [ (grad h_k(x) . xdot) (A_k x + b_k) + h_k(x) A_k xdot ]

Units are those of the data (metres on the robot); time is in seconds.

The estimator (its parameters and the fit) is here; its parts are in their
own modules: the weights (:mod:`~drake_flowfield.learning.weighting`), the fit
of c and of the local systems (:mod:`~drake_flowfield.learning.fitting`), the
evaluation API and the batch evaluation
(:mod:`~drake_flowfield.learning.evaluation`), the single point of the control
loop (:mod:`~drake_flowfield.learning._field_kernel`), the union of skills
(:mod:`~drake_flowfield.learning.union`) and the file format
(:mod:`~drake_flowfield.learning.model_file`).
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from drake_flowfield import _validate
from drake_flowfield._validate import InputError
from drake_flowfield.learning import chain, fitting, model_file
from drake_flowfield.learning import refine as _refine
from drake_flowfield.learning import union as _union
from drake_flowfield.learning.evaluation import MAX_ABS_COORD, FieldEvaluationMixin
from drake_flowfield.learning.mixture import (check_mixture_params, component_candidates,
                                              search_components)
from drake_flowfield.learning.model_file import FORMAT_NAME, FORMAT_VERSION
from drake_flowfield.learning.weighting import (WEIGHTINGS, gate_constants,
                                                precisions_and_half_log_det,
                                                squared_mahalanobis, weights)

__all__ = ["DYNAMICS", "FlowField", "WEIGHTINGS", "FORMAT_NAME", "FORMAT_VERSION"]

#: How the local systems are fitted (:class:`FlowField`'s ``dynamics``).
DYNAMICS = ("free", "chained")


class FlowField(FieldEvaluationMixin, BaseEstimator):
    """A learned flow field ``xdot = sum_k h_k(x) (A_k x + b_k)``.

    Parameters
    ----------
    n_components : int, "bic" or "auto", default=8
        Number of Gaussian components K, or ``"bic"`` to choose K in
        ``1 .. max_components`` by the Bayesian information criterion of the
        position mixture (of the positions and the arc coordinate for
        ``"chained"`` dynamics), or, for ``"chained"`` dynamics, ``"auto"``:
        one component per 0.3 lookahead distances of the demonstrations' mean
        arc length (at most 60). The mixtures are fitted by scikit-learn's
        ``GaussianMixture`` EM (full covariances, k-means start), batched over
        the components (:func:`drake_flowfield.learning.mixture.fit_gaussian_mixture`,
        the same fit to rounding).
    weighting : {"independent", "gmm", "gated"}, default="independent"
        The weighting scheme (see the module docstring). The local systems
        are fitted under it: to evaluate the field under another scheme, set
        it and fit again (a field whose ``weighting`` is not ``weighting_``
        refuses to evaluate).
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
        The gated local systems are fitted under them: a gated field refuses
        to evaluate under other radii until it is fitted again.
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
    dynamics : {"free", "chained"}, default="free"
        How the local systems are fitted. ``"free"``: the paper's weighted
        least squares of each ``A_k, b_k`` on its own (docs/method.md,
        section 3). ``"chained"``: every local system contracts towards an
        attractor ahead along the demonstrations, the last ones towards the
        demonstrations' end (:mod:`~drake_flowfield.learning.chain`,
        docs/method.md, section 10), so a tip released anywhere in the region
        completes the skill and comes to rest at its end. It needs the
        demonstrations' order: pass ``groups`` to :meth:`fit`.
    lookahead_time : float, default=0.3
        ``"chained"`` only: the attractors lie this long ahead [s] at the
        demonstrations' mean speed (the lookahead distance).
    contraction : float, default=0.5
        ``"chained"`` only: each local system contracts at least at this
        fraction, in [0, 1], of the rate at which the demonstrations approach
        its attractor.
    across_contraction : float, default=0.0
        ``"chained"`` only: across the component's direction of motion each
        local system contracts at least at this multiple of that rate (0, or
        not above ``contraction``: no more than ``contraction`` asks), so
        that a tip pushed off the path comes back while it moves on
        (docs/method.md, section 10).
    min_width : float or "auto", default=0.0
        ``"chained"`` only: the region's smallest standard deviation across
        the direction of motion [units of X]: ``min_width**2`` is added to each
        covariance the weights use (``c S_k`` for independent weights, ``S_k``
        otherwise) across its component's mean velocity, so that planar or
        line-like demonstrations make a tube, not a sheet. ``"auto"``: 5 % of
        the data's extent (their largest range over the coordinates).

    Attributes
    ----------
    n_components_ : int
        K.
    dim_ : int
        d, the dimension of the task space.
    weighting_ : str
        The scheme the local systems were fitted under.
    gate_radii_ : tuple of float
        The gate radii ``(inner, outer)`` at the fit: a gated field whose
        ``gate_radii`` differ from them refuses to evaluate (fit it again).
    means_ : ndarray, shape (K, d)
    covariances_ : ndarray, shape (K, d, d)
        Full covariances of the position mixture.
    A_ : ndarray, shape (K, d, d)
    b_ : ndarray, shape (K, d)
        Local affine systems, ``xdot = A_k x + b_k``.
    component_c_ : ndarray, shape (K,)
        The scale factor of the independent weights (eq. 4) of each
        component, fitted for every scheme (only ``"independent"`` uses it).
    c_ : float
        The scale factor shared by all components. A :meth:`union` of skills
        with different factors has none: reading ``c_`` then raises an
        AttributeError that points to ``component_c_``.
    bic_ : float
        BIC of the chosen position mixture (on the positions scaled to unit
        variance); NaN for a union and for a field read from a version-1 file.
    bic_scores_ : dict of int to float
        BIC of every K tried (only the chosen K when ``n_components`` is an
        int); empty where ``bic_`` is NaN.
    component_skill_ : ndarray of int, shape (K,)
        Index into ``skill_names_`` of the skill each component belongs to.
    skill_names_ : list of str
    start_points_ : ndarray, shape (n_skills, d)
        Each skill's mean first demonstration position (see :meth:`fit`); a
        row of NaN where not known (a version-1 file).
    end_points_ : ndarray, shape (n_skills, d)
        Each skill's mean last demonstration position, likewise.
    reference_paths_ : ndarray, shape (n_skills, 100, d)
        Each skill's mean demonstration path (the demonstrations resampled
        at the same fractions of their arc length, averaged); NaN where not
        known.
    demonstration_paths_ : list of ndarray, each shape (n_demonstrations, 100, d)
        Each skill's demonstrations, resampled at 100 fractions of their arc
        length (none where not known).
    durations_ : ndarray, shape (n_skills,)
        Each skill's mean demonstration duration [s], estimated from the
        samples' spacing and velocities; NaN where not known.
    attractors_ : ndarray, shape (K, d)
        ``"chained"`` dynamics: the point each local system contracts towards
        (``b_k = -A_k x*_k``); NaN rows for ``"free"`` local systems.
    lookahead_ : float
        ``"chained"``: the lookahead distance used [units of X]; NaN otherwise.
    min_width_ : float
        ``"chained"``: the region's minimum width used [units of X]; NaN otherwise.
    """

    def __init__(self, n_components=8, weighting="independent", *, random_state=0,
                 max_components=15, reg_covar=1e-4, ridge=1e-3, c_bounds=(0.05, 20.0),
                 gate_radii=(3.0, 5.0), min_std=0.0, n_init=1, max_iter=200,
                 dynamics="free", lookahead_time=0.3, contraction=0.5, min_width=0.0,
                 across_contraction=0.0):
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
        self.dynamics = dynamics
        self.lookahead_time = lookahead_time
        self.contraction = contraction
        self.min_width = min_width
        self.across_contraction = across_contraction

    # ------------------------------------------------------------------ fit
    def _check_params(self):
        _validate.choice(self.weighting, "weighting", WEIGHTINGS, "scheme")
        _validate.choice(self.dynamics, "dynamics", DYNAMICS, "kind of local systems")
        chained = self.dynamics == "chained"
        check_mixture_params(self.n_components, self.max_components, self.reg_covar,
                             self.n_init, self.max_iter,
                             words=("bic", "auto") if chained else ("bic",))
        _validate.positive_finite(self.lookahead_time, "lookahead_time")
        if _validate.nonnegative_finite(self.contraction, "contraction") > 1.0:
            raise InputError(f"contraction: must lie in [0, 1], got {self.contraction!r}")
        _validate.nonnegative_finite(self.across_contraction, "across_contraction")
        if not (isinstance(self.min_width, str) and self.min_width == "auto"):
            _validate.nonnegative_finite(self.min_width, "min_width")
        for name in ("ridge", "min_std"):
            _validate.nonnegative_finite(getattr(self, name), name)
        _validate.ordered_pair(self.c_bounds, "c_bounds")
        _validate.ordered_pair(self.gate_radii, "gate_radii", ("inner", "outer"))

    def fit(self, X, Xdot, groups=None):
        """Learn the field from demonstration positions and velocities.

        Parameters
        ----------
        X : array, shape (N, d)
            Stacked demonstration positions, in time order within each
            demonstration.
        Xdot : array, shape (N, d)
            The velocities at those positions [units of X per second].
        groups : array of int, shape (N,), optional
            The demonstration each sample belongs to (e.g. from
            ``demonstrations_to_xy(..., return_groups=True)``); without it
            the samples are taken as one demonstration. ``start_points_``,
            ``end_points_``, ``reference_paths_`` and ``durations_``
            summarise the demonstrations; the ``"chained"`` dynamics need
            their order.

        Returns
        -------
        self : FlowField
        """
        self._check_params()
        X = _validate.points(X, "X", max_abs=MAX_ABS_COORD)
        Xdot = _validate.points(Xdot, "Xdot", max_abs=MAX_ABS_COORD)
        _validate.same_shape(Xdot, X, "Xdot", "X")
        if groups is not None:
            groups = _validate.labels(groups, "groups", X.shape[0])
        n, d = X.shape
        if not float(np.sqrt(np.mean(np.var(X, axis=0)))) > 1e-12 * max(1.0, float(np.max(np.abs(X)))):
            raise InputError("X: all positions are equal; a flow field needs positions that vary")
        if self.dynamics == "chained":
            return self._fit_chained(X, Xdot, groups)
        center = X.mean(axis=0)
        scale = float(np.sqrt(np.mean(np.var(X, axis=0))))
        Z = (X - center) / scale
        candidates = component_candidates(self.n_components, self.max_components, n,
                                          per_component=2)
        # One BLAS/OpenMP thread: the matrices of EM here are d x d (d <= 3) and
        # (N, K); on a loaded machine several threads only contend.
        with threadpool_limits(limits=1):
            gm, bic_scores = search_components(
                Z, candidates, quiet=True, reg_covar=self.reg_covar + 1e-9,
                random_state=self.random_state, n_init=self.n_init, max_iter=self.max_iter)
        means = center + scale * gm.means_
        covariances = scale ** 2 * gm.covariances_ + float(self.min_std) ** 2 * np.eye(d)
        precisions, half_log_det = precisions_and_half_log_det(covariances)
        r2 = squared_mahalanobis(X, means, precisions)
        c = fitting.fit_c(r2, *_validate.ordered_pair(self.c_bounds, "c_bounds"))
        component_c = np.full(gm.n_components, c)
        H = weights(r2, self.weighting, 1.0 / component_c, half_log_det,
                    gate_constants(_validate.ordered_pair(self.gate_radii, "gate_radii")))
        A, b = fitting.fit_local_systems(X, Xdot, H, covariances, float(self.ridge))
        start, end, path, paths, duration = fitting.demonstration_summary(X, Xdot, groups)
        self._set_fitted(means=means, covariances=covariances, A=A, b=b, component_c=component_c,
                         component_skill=np.zeros(gm.n_components, dtype=int),
                         skill_names=["skill"], start_points=start[None], end_points=end[None],
                         reference_paths=path[None], durations=[duration],
                         demonstration_paths=[paths],
                         weighting=self.weighting, bic=bic_scores[gm.n_components],
                         bic_scores=bic_scores)
        return self

    def _fit_chained(self, X, Xdot, groups):
        """The ``"chained"`` fit (:mod:`~drake_flowfield.learning.chain`): the mixture on the
        positions and the arc coordinate, the region widened across the motion, c, then the
        contracting local systems."""
        n, d = X.shape
        speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        if not speed > 0.0:
            raise InputError("Xdot: all velocities are zero; a skill needs motion")
        lookahead = float(self.lookahead_time) * speed
        Zx, mean_arc = chain.phase_features(X, groups)
        k_auto = chain.auto_component_count(mean_arc, lookahead)
        candidates = component_candidates(k_auto if self.n_components == "auto" else
                                          self.n_components, self.max_components, n,
                                          per_component=2)
        center = Zx.mean(axis=0)
        scale = float(np.sqrt(np.mean(np.var(Zx, axis=0))))
        Z = (Zx - center) / scale
        with threadpool_limits(limits=1):
            gm, bic_scores = search_components(
                Z, candidates, quiet=True, reg_covar=self.reg_covar + 1e-9,
                random_state=self.random_state, n_init=self.n_init, max_iter=self.max_iter)
        order = np.argsort(gm.means_[:, d], kind="stable")           # along the path
        resp = gm.predict_proba(Z)[:, order]
        means = center[:d] + scale * gm.means_[order, :d]
        covariances = scale ** 2 * gm.covariances_[order][:, :d, :d] \
            + float(self.min_std) ** 2 * np.eye(d)
        min_width = chain.auto_min_width(X) if self.min_width == "auto" else float(self.min_width)
        raw, directions = covariances, resp.T @ Xdot
        covariances = chain.transverse_floor(raw, directions, min_width)
        precisions, half_log_det = precisions_and_half_log_det(covariances)
        r2 = squared_mahalanobis(X, means, precisions)
        K = len(order)
        c = fitting.fit_c(r2, *_validate.ordered_pair(self.c_bounds, "c_bounds"))
        component_c = np.full(K, c)
        if self.weighting == "independent":
            # The independent weights use c S_k: the floor goes on that, so that their
            # region is min_width wide across the motion whatever c is.
            covariances = chain.transverse_floor(raw, directions, min_width / math.sqrt(c))
            precisions, half_log_det = precisions_and_half_log_det(covariances)
            r2 = squared_mahalanobis(X, means, precisions)
        H = weights(r2, self.weighting, 1.0 / component_c, half_log_det,
                    gate_constants(_validate.ordered_pair(self.gate_radii, "gate_radii")))
        targets, target_phase = chain.lookahead_targets(X, groups, lookahead)
        attractors = chain.chained_attractors(H, targets, target_phase,
                                              center[d] + scale * gm.means_[order, d], means)
        A, b, attractors, _ = chain.fit_contracting_systems(
            X, Xdot, targets, H, float(self.contraction), attractors=attractors,
            across=float(self.across_contraction),
            across_space=chain.across_projectors(directions))
        start, end, path, paths, duration = fitting.demonstration_summary(X, Xdot, groups)
        self._set_fitted(means=means, covariances=covariances, A=A, b=b, component_c=component_c,
                         component_skill=np.zeros(K, dtype=int), skill_names=["skill"],
                         start_points=start[None], end_points=end[None],
                         reference_paths=path[None], durations=[duration],
                         demonstration_paths=[paths], weighting=self.weighting,
                         bic=bic_scores[K], bic_scores=bic_scores, attractors=attractors,
                         lookahead=lookahead, min_width=min_width)
        return self

    def _set_fitted(self, *, means, covariances, A, b, component_c, component_skill, skill_names,
                    start_points=None, end_points=None, weighting=None, bic=math.nan,
                    bic_scores=None, attractors=None, lookahead=math.nan, min_width=math.nan,
                    reference_paths=None, durations=None, gate_radii=None,
                    demonstration_paths=None):
        """Set the learned attributes (copies) and compute the evaluation caches.

        Start and end points default to NaN rows (not known), the fitted
        scheme to ``weighting``, the fitted gate radii to ``gate_radii``.
        """
        self.means_ = np.array(means, dtype=float)
        self.covariances_ = np.array(covariances, dtype=float)
        self.A_ = np.array(A, dtype=float)
        self.b_ = np.array(b, dtype=float)
        self.n_components_, self.dim_ = self.means_.shape
        self.component_c_ = np.array(component_c, dtype=float)
        self.component_skill_ = np.array(component_skill, dtype=int)
        self.skill_names_ = list(skill_names)
        unknown = np.full((len(self.skill_names_), self.dim_), np.nan)
        self.start_points_ = unknown.copy() if start_points is None else \
            np.array(start_points, dtype=float)
        self.end_points_ = unknown if end_points is None else np.array(end_points, dtype=float)
        n_skills = len(self.skill_names_)
        self.reference_paths_ = np.full((n_skills, fitting.REFERENCE_POINTS, self.dim_), np.nan) \
            if reference_paths is None else np.array(reference_paths, dtype=float)
        self.durations_ = np.full(n_skills, np.nan) if durations is None else \
            np.array(durations, dtype=float)
        self.demonstration_paths_ = [np.full((0, fitting.REFERENCE_POINTS, self.dim_), np.nan)
                                     for _ in range(n_skills)] if demonstration_paths is None \
            else [np.array(p, dtype=float) for p in demonstration_paths]
        self.weighting_ = self.weighting if weighting is None else weighting
        self.gate_radii_ = _validate.ordered_pair(
            self.gate_radii if gate_radii is None else gate_radii, "gate_radii")
        self.bic_ = float(bic)
        self.bic_scores_ = {} if bic_scores is None else dict(bic_scores)
        self.attractors_ = np.full(self.means_.shape, np.nan) if attractors is None else \
            np.array(attractors, dtype=float)
        self.lookahead_ = float(lookahead)
        self.min_width_ = float(min_width)
        self._prepare()

    def refine(self, X, t, *, radius=3.0, margin=0.05, passes=4, tol=5e-4):
        """Correct the skill by a hand's path: replace the stretch it covers (in place).

        The incremental refinement of docs/method.md, section 12
        (:func:`~drake_flowfield.learning.refine.refine_field`): the
        components within ``radius`` Mahalanobis units of the corrected
        samples, along the stretch of the skill's own path that the samples
        cover (tapered over ``margin`` of the arc beyond each end), are moved
        and turned with the path; every other component is left bit for bit;
        K, the scheme and c are kept. Like scikit-learn's ``partial_fit`` it
        updates this field and returns it: copy a field that drives a
        diagram first (``copy.deepcopy(field).refine(X, t)``).

        Parameters
        ----------
        X : array, shape (N, d)
            The tip positions recorded while the hand guided the tip, in time
            order [units of the field: m on the robot], N >= 5.
        t : array, shape (N,)
            Their times [s], strictly increasing.
        radius : float, default=3.0
        margin : float, default=0.05
        passes : int, default=4
            The replacement is repeated, each pass measuring the
            displacement from the path the field now draws, until the path
            is within ``tol`` [units of X] of the hand's or after this many
            passes; then the updated components' attractors (and offsets
            ``b_k``) are fitted so that the field's velocity along the
            corrected path is the original speed along its new tangent
            (:func:`~drake_flowfield.learning.refine.fit_offsets`).
        tol : float, default=5e-4

        Returns
        -------
        self : FlowField
            With ``corrections_`` (list of dict) extended by what was done:
            the skill, the arc fractions corrected, the largest and mean
            displacement [m], the components updated, the passes and the
            ``residual`` [m] (the largest distance of a corrected sample from
            the path the refined field draws).

        Raises
        ------
        InputError
            Bad ``X`` or ``t``; :class:`~drake_flowfield.learning.refine.PullNotCorrection`
            (an InputError) if the path leaves the skill's region (the field
            is then unchanged).
        """
        self._check_fitted()
        passes = _validate.integer(passes, "passes", 1)
        tol = _validate.positive_finite(tol, "tol")
        first = _refine.refine_in_place(self, X, t, radius=radius, margin=margin,
                                        passes=passes, tol=tol)
        self.corrections_ = list(getattr(self, "corrections_", [])) + [first]
        return self

    def c_criterion(self, c, X):
        """The corrected eq. (5): ``L(c) = sum_i (sum_k exp(-r_ik^2 / (2c)) - 1)^2``.

        Parameters
        ----------
        c : float or array, shape (M,)
            Scale factors to evaluate.
        X : array, shape (N, d)
            The positions ``x_i`` (e.g. the training positions).

        Returns
        -------
        float or ndarray, shape (M,)
        """
        self._check_fitted()
        X = _validate.points(X, "X", self.dim_, max_abs=MAX_ABS_COORD,
                             dim_note="the field's dimension")
        return fitting.c_criterion(self._squared_mahalanobis(X), c)

    @property
    def c_(self) -> float:
        """The scale factor c of the independent weights shared by all components."""
        c = self.__dict__.get("component_c_")
        if c is None:
            check_is_fitted(self, ["component_c_"])
        if np.any(c != c[0]):
            raise AttributeError(
                f"c_: the {len(self.skill_names_)} skills of this field have different scale "
                f"factors c ({', '.join(f'{v:.4g}' for v in np.unique(c))}); read "
                "component_c_, one per component")
        return float(c[0])

    # ------------------------------------------------------ union, files
    @classmethod
    def union(cls, fields, *, names=None, weighting=None):
        """Pool the components of separately fitted fields into one field.

        See :func:`drake_flowfield.learning.union.union` (the weights of a
        union per scheme, the skills' names, start and end points).

        Parameters
        ----------
        fields : sequence of FlowField
            Fitted fields of the same dimension and gate radii, fitted under
            the same scheme.
        names : sequence of str, optional
            One name per field (default ``skill0``, ``skill1``, ...).
        weighting : str, optional
            The fields' scheme (the default); another scheme is refused with
            an InputError (the local systems would need a refit).

        Returns
        -------
        FlowField
        """
        return _union.union(cls, fields, names=names, weighting=weighting)

    def to_dict(self) -> dict:
        """The model as plain JSON-compatible data (:mod:`~drake_flowfield.learning.model_file`)."""
        return model_file.to_dict(self)

    @classmethod
    def from_dict(cls, data, *, source="data") -> "FlowField":
        """Build a model from :meth:`to_dict`'s output (any version), validating everything."""
        return model_file.from_dict(cls, data, source=source)

    def save(self, path):
        """Write the model to a JSON file (a temporary file, then renamed); return its path.

        The format (:mod:`~drake_flowfield.learning.model_file`): versioned
        JSON with the parameters and the learned arrays; floats round-trip
        bit for bit; nothing in a file is ever executed.
        """
        return model_file.save(self, path)

    @classmethod
    def load(cls, path) -> "FlowField":
        """Read a model written by :meth:`save` (this version or an older one).

        Raises
        ------
        InputError
            If the file is not a FlowField file (corrupt, truncated, binary,
            another format), is of a newer format version, or holds arrays of
            inconsistent shapes or non-finite values.
        FileNotFoundError
            If the file does not exist.
        """
        return model_file.load(cls, path)

    def describe(self) -> str:
        """A short human-readable summary of the fitted field."""
        self._check_fitted()
        c = self.component_c_
        c_text = f"{c[0]:.3f}" if np.all(c == c[0]) else "per component"
        return (f"FlowField(weighting={self.weighting!r}, K={self.n_components_}, d={self.dim_}, "
                f"c={c_text}, skills={self.skill_names_})")

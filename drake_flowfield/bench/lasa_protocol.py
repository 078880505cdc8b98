"""The LASA benchmark's protocol: what is compared, the settings, fitting and rollouts.

The methods (the three weighting schemes with free local systems, the two
chained fits, and the GMR baseline), the ways of choosing K, the splits, the
protocol's settings (:class:`Protocol`, defaults those of the LPV-DS
evaluation, nbfigueroa/ds-opt, plus those of the target-reaching rate), the
SEDS numbers of the LPV-DS authors, and the steps every motion goes through:
the kept samples (:func:`kept_demonstrations`), the fit (:func:`fit_method`),
the perturbed start points (:func:`perturbed_starts`) and the batched Euler
rollouts (:func:`rollout_batch`). No Drake import.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_flowfield._validate import InputError, integer, nonnegative_finite
from drake_flowfield.learning.defaults import skill_params
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.gmr import GMRField

__all__ = ["METHODS", "CHAINED_METHODS", "K_MODES", "SPLITS", "QUICK_MOTIONS", "SEDS_REFERENCE",
           "Protocol", "ScaledField", "method_k_modes", "kept_demonstrations", "fit_method",
           "fit_from_positions", "perturbed_starts", "rollout_batch"]

#: Millimetres per metre: ``--from-positions`` learns in metres, as ``learn`` does.
MM_PER_M = 1000.0

#: The methods compared: the three weighting schemes with the paper's free
#: local systems (``dynamics="free"``), the GMR baseline, and the chained fit
#: under independent and gated weights: ``learn``'s FlowField parameters
#: (:data:`~drake_flowfield.learning.defaults.SKILL_DEFAULTS`:
#: ``dynamics="chained"``, ``min_width="auto"``, K ``"auto"`` unless the K
#: mode says otherwise), fitted with the demonstration of every sample, on the
#: data's own velocities (the protocol's, not smoothed as ``learn`` smooths a
#: user's demonstrations). ``learn``'s default is ``chained-gated``.
METHODS = ("independent", "gmm", "gated", "gmr", "chained-independent", "chained-gated")
#: The chained methods and the weighting scheme of each.
CHAINED_METHODS = {"chained-independent": "independent", "chained-gated": "gated"}
#: How K is chosen: ``"bic"`` by BIC in 1..max_components (the free fits and
#: GMR), ``"auto"`` by the chained fit's own rule, one component per 0.3
#: lookahead distances of arc (``n_components="auto"``, ``learn``'s default;
#: the chained methods only), ``"fixed"`` the same K for every method.
K_MODES = ("bic", "auto", "fixed")
#: Splits: fit on the first ``n`` demonstrations, test on the rest.
SPLITS = {"4/3": 4, "7/0": 7}
#: Motions of ``--quick``.
QUICK_MOTIONS = ("Angle", "Sine", "Worm")

#: SEDS on the 26 single shapes, from the LPV-DS authors' stored results
#: (nbfigueroa/ds-opt, results/seds_stats_all.mat): mean and std.
SEDS_REFERENCE = {
    "rmse_train": (3.58, 1.21),
    "rmse_test": (6.34, 6.71),
    "edot_train": (0.066, 0.071),
    "edot_test": (0.099, 0.062),
}


def method_k_modes(method: str) -> tuple:
    """The K modes a method runs in: ``("auto", "fixed")`` for the chained
    methods, ``("bic", "fixed")`` for the others."""
    return ("auto", "fixed") if method in CHAINED_METHODS else ("bic", "fixed")


# Rollout coordinates are clipped here [mm] so that a diverging field stays
# finite (the flow field refuses inputs beyond 1e12).
_CLIP = 1e9


@dataclass(frozen=True)
class Protocol:
    """Settings of the benchmark protocol (defaults: the LPV-DS evaluation)."""

    #: Keep every ``sample_step``-th sample.
    sample_step: int = 2
    #: Rollouts start at this kept sample (0-based; 19 is the 20th).
    start_index: int = 19
    #: Rollout step [s].
    dt: float = 0.01
    #: Rollout length limit.
    max_steps: int = 3000
    #: A rollout stops when its speed is below this fraction of the mean
    #: training speed.
    stop_speed_fraction: float = 1e-2
    #: Mahalanobis radius of the far-field metric.
    far_threshold: float = 5.0
    #: Grid points per axis of the far-field metric.
    far_grid: int = 101
    #: Upper end of the BIC search.
    max_components: int = 15
    #: The BIC search sees every ``bic_step``-th training sample (2, as the
    #: LPV-DS script); the chosen K is then fitted on all of them.
    bic_step: int = 2
    #: Target reaching: a rollout reaches the target when it ends within this
    #: fraction of the motion's extent (the largest range of the training
    #: positions over the coordinates) of the target, at rest (its speed
    #: below ``stop_speed_fraction`` of the mean training speed).
    reach_fraction: float = 0.03
    #: Perturbed start points per motion and split (:func:`perturbed_starts`).
    n_perturbed: int = 30
    #: They are moved off the training paths by up to this many times the
    #: region's minimum width of ``min_width="auto"`` (5 % of the extent).
    perturb_widths: float = 2.0
    #: Seed of the perturbed start points (the same points for every method
    #: and EM seed).
    perturb_seed: int = 0
    #: A start point is inside a method's region when within this many
    #: standard deviations of a component
    #: (:func:`~drake_flowfield.bench.metrics.in_region`): 5, the gate's outer
    #: radius and the far-field metric's threshold.
    region_radius: float = 5.0
    #: The chained methods learn from the kept positions alone, through ``learn``'s
    #: own code path (:func:`fit_from_positions`), instead of from the recorded
    #: velocities; they are still scored against the recorded velocities.
    from_positions: bool = False


# --------------------------------------------------------------- building
def kept_demonstrations(motion, sample_step: int = 2):
    """Every ``sample_step``-th sample of each demonstration.

    Parameters
    ----------
    motion : LasaMotion
    sample_step : int

    Returns
    -------
    demos : list of (positions, velocities)
        Arrays of shape (ceil(1000 / sample_step), 2), [mm] and [mm/s].
    """
    return [(p[::sample_step], v[::sample_step]) for p, v in zip(motion.positions, motion.velocities)]


def fit_method(method: str, X, Xdot, n_components, seed: int, max_components: int = 15,
               groups=None):
    """Fit one method.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    X, Xdot : array, shape (N, 2)
        Training positions [mm] and velocities [mm/s], in time order within
        each demonstration.
    n_components : int, "bic" or "auto"
        ``"auto"`` for the chained methods only.
    seed : int
        EM seed.
    max_components : int
    groups : array of int, shape (N,), optional
        The demonstration of each sample; required by the chained methods.

    Returns
    -------
    model : FlowField or GMRField
        Fitted.
    """
    if method == "gmr":
        return GMRField(n_components=n_components, random_state=seed,
                        max_components=max_components).fit(X, Xdot)
    if method in CHAINED_METHODS:
        if groups is None:
            raise InputError(f"groups: method {method!r} needs the demonstration of each sample")
        params = skill_params(CHAINED_METHODS[method], n_components=n_components)
        return FlowField(**params, random_state=seed,
                         max_components=max_components).fit(X, Xdot, groups=groups)
    if method in METHODS:
        return FlowField(n_components=n_components, weighting=method, random_state=seed,
                         max_components=max_components).fit(X, Xdot)
    raise InputError(f"method: unknown {method!r}; choose one of {', '.join(METHODS)}")


class ScaledField:
    """A field fitted in metres, evaluated in the benchmark's millimetres.

    ``velocity(X) = scale * field.velocity(X / scale)``, ``weights`` and
    ``mahalanobis`` of ``X / scale``; any other attribute is the field's.
    """

    def __init__(self, field, scale: float = MM_PER_M):
        self.field = field
        self.scale = float(scale)

    def velocity(self, X):
        return self.scale * self.field.velocity(np.asarray(X, dtype=float) / self.scale)

    def weights(self, X):
        return self.field.weights(np.asarray(X, dtype=float) / self.scale)

    def mahalanobis(self, X):
        return self.field.mahalanobis(np.asarray(X, dtype=float) / self.scale)

    def __getattr__(self, name):
        if name == "field":                 # not yet set (e.g. while unpickling)
            raise AttributeError(name)
        return getattr(self.field, name)


def fit_from_positions(method: str, positions, times, n_components, seed: int):
    """Fit a chained method as ``drake-flowfield learn --dim 2`` does, from positions alone.

    Parameters
    ----------
    method : str
        One of :data:`CHAINED_METHODS`.
    positions : sequence of array, shape (T_i, 2)
        The training demonstrations' kept positions [mm].
    times : sequence of array, shape (T_i,)
        Their sample times [s].
    n_components : int or "auto"
    seed : int

    Returns
    -------
    model : ScaledField
        The field learned in metres, evaluated in millimetres.
    smoothing : SmoothingChoice
        How ``learn`` estimated the velocities.
    """
    from drake_flowfield.learning.learn import learn_from_demonstrations

    if method not in CHAINED_METHODS:
        raise InputError(f"method: {method!r} has no learn path; from positions only "
                         f"{', '.join(CHAINED_METHODS)}")
    learned = learn_from_demonstrations([np.asarray(p) / MM_PER_M for p in positions], times,
                                        weighting=CHAINED_METHODS[method],
                                        n_components=n_components, dim=2, random_state=seed)
    return ScaledField(learned.field), learned.smoothing


def perturbed_starts(paths, n: int, radius: float, seed: int = 0, arc_range=(0.05, 0.95)):
    """Start points near the demonstrations: random points on them, moved off.

    Each point: a demonstration drawn uniformly, a point on it at a uniform
    fraction in ``arc_range`` of its arc length (linear between samples),
    moved by a uniform random vector of the ball of radius ``radius`` (a
    uniform direction, the distance ``radius * u**(1/d)``, so the points are
    uniform over the ball).

    Parameters
    ----------
    paths : sequence of array, shape (n_i, d)
        The demonstrations' positions (units of x).
    n : int
        Number of points, >= 1.
    radius : float
        Largest displacement (units of x), >= 0.
    seed : int
    arc_range : (float, float)
        Fractions of the arc length, ``0 <= lo <= hi <= 1``.

    Returns
    -------
    X0 : ndarray, shape (n, d)
    """
    n = integer(n, "n", 1)
    radius = nonnegative_finite(radius, "radius")
    lo, hi = arc_range
    if not 0.0 <= lo <= hi <= 1.0:
        raise InputError(f"arc_range: expected 0 <= lo <= hi <= 1, got {arc_range!r}")
    rng = np.random.default_rng(seed)
    d = np.asarray(paths[0]).shape[1]
    out = np.empty((n, d))
    for j in range(n):
        p = np.asarray(paths[rng.integers(len(paths))], dtype=float)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        at = rng.uniform(lo, hi) * s[-1]
        base = np.array([np.interp(at, s, p[:, i]) for i in range(d)])
        direction = rng.normal(size=d)
        direction /= np.linalg.norm(direction)
        out[j] = base + radius * rng.uniform() ** (1.0 / d) * direction
    return out


def rollout_batch(model, X0, dt: float, max_steps: int, stop_speed: float):
    """Euler rollouts of a field from several start points at once.

    Parameters
    ----------
    model : object with ``velocity(X) -> (N, d)``
    X0 : array, shape (n, d)
        Start points.
    dt : float
        Step [s].
    max_steps : int
    stop_speed : float
        A rollout ends at the first sample whose commanded speed is below
        this (units of velocity); that sample is its last.

    Returns
    -------
    paths : list of array, shape (n_i, d)
        ``n_i <= max_steps + 1``; ``paths[j][0] = X0[j]``.
    """
    X0 = np.array(X0, dtype=float)
    n, d = X0.shape
    out = np.empty((max_steps + 1, n, d))
    out[0] = X0
    lengths = np.full(n, max_steps + 1)
    active = np.ones(n, dtype=bool)
    x = X0.copy()
    for i in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        v = np.asarray(model.velocity(x[idx]), dtype=float)
        slow = np.linalg.norm(v, axis=1) < stop_speed
        lengths[idx[slow]] = i + 1
        active[idx[slow]] = False
        move = idx[~slow]
        x[move] = np.clip(x[move] + dt * v[~slow], -_CLIP, _CLIP)
        out[i + 1] = x
    return [out[: lengths[j], j].copy() for j in range(n)]

"""The LASA benchmark's protocol: what is compared, the settings, fitting and rollouts.

The methods (the three weighting schemes and the GMR baseline), the ways of
choosing K, the splits, the protocol's settings (:class:`Protocol`, defaults
those of the LPV-DS evaluation, nbfigueroa/ds-opt), the SEDS numbers of the
LPV-DS authors, and the steps every motion goes through: the kept samples
(:func:`kept_demonstrations`), the fit (:func:`fit_method`) and the batched
Euler rollouts (:func:`rollout_batch`). No Drake import.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_flowfield._validate import InputError
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.gmr import GMRField

__all__ = ["METHODS", "K_MODES", "SPLITS", "QUICK_MOTIONS", "SEDS_REFERENCE", "Protocol",
           "kept_demonstrations", "fit_method", "rollout_batch"]

#: The methods compared: the three weighting schemes and the GMR baseline.
METHODS = ("independent", "gmm", "gated", "gmr")
#: How K is chosen.
K_MODES = ("bic", "fixed")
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


def fit_method(method: str, X, Xdot, n_components, seed: int, max_components: int = 15):
    """Fit one method.

    Parameters
    ----------
    method : {"independent", "gmm", "gated", "gmr"}
    X, Xdot : array, shape (N, 2)
        Training positions [mm] and velocities [mm/s].
    n_components : int or "bic"
    seed : int
        EM seed.
    max_components : int

    Returns
    -------
    model : FlowField or GMRField
        Fitted.
    """
    if method == "gmr":
        model = GMRField(n_components=n_components, random_state=seed, max_components=max_components)
    elif method in METHODS:
        model = FlowField(n_components=n_components, weighting=method, random_state=seed,
                          max_components=max_components)
    else:
        raise InputError(f"method: unknown {method!r}; choose one of {', '.join(METHODS)}")
    return model.fit(X, Xdot)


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

"""A skill from one's own demonstrations: checks at the door, velocities, the fit, the report.

:func:`learn_from_demonstrations` is what ``drake-flowfield learn`` runs, and
what ``examples/own_skill.py`` and ``bench lasa --from-positions`` call:

1. :func:`check_demonstrations` refuses data a skill cannot come from
   (:class:`~drake_flowfield._validate.InputError`, one line naming the fix)
   and warns of a demonstration much shorter than the others;
2. the velocities are estimated from the positions with a smoothing chosen
   from the data (:func:`~drake_flowfield.learning.velocity.estimate_velocities`);
3. the skill is fitted with the defaults of learned skills
   (:mod:`~drake_flowfield.learning.defaults`), the demonstration of each
   sample as ``groups``;
4. :meth:`LearnedSkill.report` says what was chosen and why, with units.

numpy, scipy and scikit-learn only (no Drake).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from drake_flowfield._validate import InputError
from drake_flowfield.learning import chain
from drake_flowfield.learning.defaults import SKILL_DEFAULTS, WEIGHTING, skill_params
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.velocity import SmoothingChoice, estimate_velocities

__all__ = ["MAX_EXTENT", "MIN_SAMPLES", "DemonstrationWarning", "LearnedSkill",
           "check_demonstrations", "learn_from_demonstrations"]

#: Largest extent of a demonstration set [m]: a wider one is taken for another unit.
MAX_EXTENT = 2.0
#: Fewest samples of one demonstration.
MIN_SAMPLES = 10
#: A demonstration shorter than this fraction of the median duration is warned of.
SHORT_FRACTION = 0.5


class DemonstrationWarning(UserWarning):
    """Demonstrations that can be learned from, but look wrong (e.g. one much shorter)."""


def check_demonstrations(demos, times, *, dim: int = 3, unit: str = "m"):
    """Refuse demonstrations a skill cannot come from; return the warnings for the others.

    Parameters
    ----------
    demos : sequence of array, shape (T_i, d)
        Positions [``unit``].
    times : sequence of array, shape (T_i,)
        Sample times [s].
    dim : int, default 3
        The coordinates a skill needs: 3 for the arm's tip (x, y, z of the
        world frame); 2 for a planar skill (a benchmark).
    unit : str
        The unit of the positions, for the messages.

    Returns
    -------
    warnings : list of str
        One line per demonstration shorter than half the median duration.

    Raises
    ------
    InputError
        For coordinates other than ``dim``, an extent over :data:`MAX_EXTENT`
        (positions not in metres), or a demonstration of fewer than
        :data:`MIN_SAMPLES` samples.
    """
    if dim not in (2, 3):
        raise InputError(f"dim: a skill has 2 (planar) or 3 coordinates, got {dim!r}")
    if not len(demos):
        raise InputError("demos: no demonstration")
    d = np.asarray(demos[0]).shape[1]
    if d != dim:
        if d < 3 and dim == 3:
            raise InputError(f"demos: the demonstrations have {d} coordinate"
                             f"{'s' if d != 1 else ''}; a skill for the arm needs 3 (x, y, z "
                             f"[{unit}] in the world frame); for a planar skill say so "
                             "(learn --dim 2)")
        raise InputError(f"demos: the demonstrations have {d} coordinates; expected {dim} "
                         f"({'x, y, z' if dim == 3 else 'x, y'} [{unit}])")
    for i, x in enumerate(demos):
        if len(x) < MIN_SAMPLES:
            raise InputError(f"demos[{i}]: {len(x)} samples; a demonstration needs at least "
                             f"{MIN_SAMPLES} (record it at a shorter sample period)")
    X = np.vstack(demos)
    spans = np.ptp(X, axis=0)
    axis = int(np.argmax(spans))
    if spans[axis] > MAX_EXTENT:
        names = "xyz"[:d]
        raise InputError(f"demos: the demonstrations span {spans[axis]:.4g} {unit} along "
                         f"{names[axis]}, more than {MAX_EXTENT:g} {unit}: positions must be in "
                         f"metres (millimetres? divide by 1000)")
    durations = np.array([float(t[-1] - t[0]) for t in times])
    median = float(np.median(durations))
    notes = []
    for i, dur in enumerate(durations):
        if dur < SHORT_FRACTION * median:
            notes.append(f"warning: demonstration {i} lasts {dur:.3g} s, less than half the "
                         f"median duration {median:.3g} s (cut short?)")
    return notes


def _components_needed(X, Xdot, groups, n_components, dynamics, lookahead_time):
    """The K the fit will use (an int), or None for BIC (it searches what the samples allow)."""
    if n_components == "bic":
        return None
    if n_components == "auto":
        if dynamics != "chained":
            return None
        speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        if not speed > 0:
            raise InputError("demos: the demonstrations do not move; a skill needs motion")
        _, mean_arc = chain.phase_features(X, groups)
        return chain.auto_component_count(mean_arc, lookahead_time * speed)
    return int(n_components)


@dataclass
class LearnedSkill:
    """A fitted skill and how it was made.

    Attributes
    ----------
    field : FlowField
        Fitted, ``skill_names_ = [name]``.
    smoothing : SmoothingChoice
        How the velocities were estimated.
    X, Xdot : ndarray, shape (N, d)
        The positions and velocities fitted [m], [m/s].
    groups : ndarray of int, shape (N,)
    notes : list of str
        Warnings about the demonstrations (also issued as :class:`DemonstrationWarning`).
    n_components : int, "auto" or "bic"
        What was asked for.
    """

    field: FlowField
    smoothing: SmoothingChoice
    X: np.ndarray
    Xdot: np.ndarray
    groups: np.ndarray
    notes: list = dc_field(default_factory=list)
    n_components: object = "auto"

    def report(self, unit: str = "m") -> list:
        """Lines saying what was fitted, what was chosen and why, with units."""
        f, X, Xdot = self.field, self.X, self.Xdot
        speed = float(np.mean(np.linalg.norm(Xdot, axis=1)))
        rmse = float(np.sqrt(np.mean(np.sum((f.velocity(X) - Xdot) ** 2, axis=1))))
        chained = f.dynamics == "chained"
        if self.n_components == "auto" and chained:
            how = f"auto: one per {chain.AUTO_SPACING_FRACTION:g} lookahead distances of arc"
            if f.n_components_ == chain.AUTO_MAX_COMPONENTS:
                how += f", at most {chain.AUTO_MAX_COMPONENTS}"
        elif self.n_components in ("auto", "bic"):
            how = "by BIC"
        else:
            how = "as given"
        lines = [f"learned {len(np.unique(self.groups))} demonstrations ({len(X)} samples, "
                 f"d={X.shape[1]}), {f.dynamics} dynamics, {f.weighting_} weights"]
        lines += [f"  {n}" for n in self.notes]
        lines.append(f"  {self.smoothing.describe(unit)}")
        lines.append(f"  K = {f.n_components_} components ({how})")
        lines.append(f"  c = {f.c_:.4g} (scale factor of the independent weights)")
        if chained:
            lines.append(f"  lookahead: {f.lookahead_:.4g} {unit} ({f.lookahead_time:g} s at the "
                         f"mean demonstration speed {speed:.4g} {unit}/s)")
            source = (f"auto: {chain.AUTO_WIDTH_FRACTION:.0%} of the data's extent"
                      if f.min_width == "auto" else "as given")
            lines.append(f"  region's minimum width: {f.min_width_:.4g} {unit} ({source})")
        lines.append(f"  velocity RMSE at the demonstrations: {rmse:.4g} {unit}/s"
                     + (f" ({rmse / speed:.1%} of the mean speed {speed:.4g} {unit}/s)"
                        if speed > 0 else ""))
        return lines


def learn_from_demonstrations(demos, times, *, weighting: str = WEIGHTING,
                              dynamics: str = SKILL_DEFAULTS["dynamics"],
                              n_components=SKILL_DEFAULTS["n_components"], smoothing="auto",
                              lookahead_time: float = SKILL_DEFAULTS["lookahead_time"],
                              min_width=SKILL_DEFAULTS["min_width"],
                              across_contraction: float = SKILL_DEFAULTS["across_contraction"],
                              dim: int = 3, random_state=0, name: str = "skill") -> LearnedSkill:
    """Check, differentiate and fit demonstrations with the defaults of learned skills.

    Parameters
    ----------
    demos : sequence of array, shape (T_i, d)
        Positions [m] (as :func:`~drake_flowfield.data.demos.load_demonstrations` reads them).
    times : sequence of array, shape (T_i,)
        Sample times [s].
    weighting, dynamics, n_components, lookahead_time, min_width, across_contraction :
        FlowField parameters (``across_contraction`` only for chained dynamics).
    smoothing : "auto", float or ("samples", int)
        See :func:`~drake_flowfield.learning.velocity.estimate_velocities`;
        ``"auto"`` chooses the window from the data.
    dim : int, default 3
        3 for a skill of the arm, 2 for a planar one.
    random_state : int
        Seed of the EM initialisation.
    name : str
        The skill's name.

    Returns
    -------
    LearnedSkill
    """
    demos = [np.asarray(x, dtype=float) for x in demos]
    times = [np.asarray(t, dtype=float).reshape(-1) for t in times]
    if len(times) != len(demos):
        raise InputError(f"times: {len(times)} time arrays for {len(demos)} demonstrations")
    notes = check_demonstrations(demos, times, dim=dim)
    for note in notes:
        warnings.warn(note, DemonstrationWarning, stacklevel=2)
    X, Xdot, groups, choice = estimate_velocities(demos, times, smoothing)
    k = _components_needed(X, Xdot, groups, n_components, dynamics, lookahead_time)
    per = X.shape[1] + 1
    if k is not None and len(X) < per * k:
        raise InputError(f"demos: {len(X)} samples are too few for {k} components (need at least "
                         f"{per * k}, {per} per component in {X.shape[1]} dimensions): record "
                         "more or longer demonstrations, or ask for fewer (--components)")
    chained = dynamics == "chained"
    if n_components == "auto" and not chained:
        n_components = "bic"
    params = skill_params(weighting, n_components=n_components, dynamics=dynamics,
                          lookahead_time=lookahead_time, min_width=min_width,
                          across_contraction=across_contraction if chained else 0.0)
    field_ = FlowField(**params, random_state=random_state).fit(X, Xdot, groups)
    field_.skill_names_ = [name]
    return LearnedSkill(field_, choice, X, Xdot, groups, notes, n_components)

"""The figures of one scenario run, for any scenario, arm and skills.

:func:`write_run_figures` writes, for the run of a scenario under one
weighting scheme, three PNGs named ``<scenario>_<weighting>_<what>.png``:

- ``tip_paths``: the tip's path over the demonstrations, front and top views
  (:func:`~drake_flowfield.experiments.figures.plot_tip_paths`);
- ``weights``: the skills' Gaussians and the weights over time
  (:func:`~drake_flowfield.experiments.figures.plot_skills`);
- ``tracking``: desired against actual tip velocity and acceleration
  (:func:`~drake_flowfield.experiments.figures.plot_tracking`).

Each is titled with :func:`run_title`: the scenario, the scheme, the skills
and the arm. ``drake-flowfield run`` writes them; ``demo`` titles its
figures the same way.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_flowfield.experiments import figures
from drake_flowfield.experiments.metrics import actual_acceleration, index_at

__all__ = ["FIGURES", "phases", "release_points", "run_title", "write_run_figures"]

#: The figure names of :func:`write_run_figures` (``<scenario>_<weighting>_<name>.png``).
FIGURES = ("tip_paths", "weights", "tracking")


def run_title(cfg, weighting: str = None) -> str:
    """``"<scenario>: <weighting> weights, skills A, B, on the wam"``."""
    skills = ", ".join(s.name for s in cfg.skills)
    return (f"{cfg.name}: {weighting or cfg.weighting} weights, skill{'s' if len(cfg.skills) > 1 else ''} "
            f"{skills}, on the {cfg.arm.label()}")


def phases(cfg):
    """The human's grasps and pushes as (t0, t1, label) intervals [s] to shade."""
    out = [(g.t_start, g.t_end, "hand") for g in cfg.grasps]
    out += [(p.t_start, p.t_end, "push") for p in cfg.pushes]
    return sorted(out)


def release_points(cfg, logs):
    """The tip positions (3,) [m] where each grasp ends."""
    t = logs["t"]
    return [logs["p_WT"][index_at(t, g.t_end)] for g in cfg.grasps if g.t_end <= t[-1]]


def write_run_figures(out, cfg, logs, field, demos_by_skill) -> list:
    """Write the run's three figures in ``out``; return their paths.

    Parameters
    ----------
    out : Path
        Output folder.
    cfg : ScenarioConfig
        The scenario run (its name, weighting, skills, arm, grasps, pushes).
    logs : dict of str -> ndarray
        The run's arrays (``t``, ``p_WT``, ``v_WT``, ``v_WT_desired``,
        ``a_WT_desired``, ``weights``).
    field : FlowField
        The pooled field of the run (for its Gaussians).
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        The demonstrations [m] (a file skill's stand-in path).
    """
    out = Path(out)
    stem = f"{cfg.name}_{cfg.weighting}"
    title = run_title(cfg)
    t = np.asarray(logs["t"]).reshape(-1)
    paths = [
        figures.plot_tip_paths({cfg.weighting: logs["p_WT"]}, demos_by_skill,
                               out / f"{stem}_tip_paths.png",
                               release_points={cfg.weighting: release_points(cfg, logs)},
                               title=title),
        figures.plot_skills(field, demos_by_skill, out / f"{stem}_weights.png", t=t,
                            weights=np.asarray(logs["weights"]), phases=phases(cfg),
                            title=title),
        figures.plot_tracking(t, logs["v_WT_desired"], logs["v_WT"], logs["a_WT_desired"],
                              actual_acceleration(t, logs["v_WT"]),
                              out / f"{stem}_tracking.png", phases=phases(cfg), title=title,
                              p_actual=logs["p_WT"], p_desired=logs.get("p_WT_desired"),
                              p_reference=logs.get("p_WT_reference")),
    ]
    return paths

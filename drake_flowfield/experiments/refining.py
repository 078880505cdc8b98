"""Offline refinement: a skill corrected by the refining grasps of a recorded run.

:func:`corrections_of_run` takes, from a run file (the README's run format:
``t``, ``p_WT`` and, with a hand, ``grasping``), the tip's path during each
refining grasp of the scenario (``refine: true``; where the scenario has none,
each grasp the run file records), sampled every field period as the
:class:`~drake_flowfield.robot.systems.refiner.SkillRefiner` samples it;
:func:`refine_from_run` refines a skill by them in time order
(:meth:`drake_flowfield.FlowField.refine`). :func:`main_refine` is the
``refine`` command.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_flowfield._validate import InputError
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.refine import PullNotCorrection

__all__ = ["corrections_of_run", "grasp_windows", "main_refine", "refine_from_run"]


def grasp_windows(t, grasping) -> list:
    """The ``(t_start, t_end)`` [s] of each interval of a run's ``grasping`` log (N,) > 0.5."""
    on = np.asarray(grasping, dtype=float).reshape(-1) > 0.5
    edges = np.flatnonzero(np.diff(np.concatenate([[False], on, [False]]).astype(int)))
    t = np.asarray(t, dtype=float).reshape(-1)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return [(float(t[a]), float(t[b - 1] + dt)) for a, b in zip(edges[::2], edges[1::2])]


def corrections_of_run(cfg, run) -> list:
    """The tip's path during each refining grasp of a run: list of ``(X (N, 3) [m], t (N,)
    [s])``, in time order.

    Parameters
    ----------
    cfg : ScenarioConfig
        The run's scenario: its grasps with ``refine: true`` (or, if none, every grasp the
        run's ``grasping`` log records) and its ``field_period``, the sample period.
    run : mapping
        The run file's arrays: ``t`` (N,) [s], ``p_WT`` (N, 3) [m], optionally
        ``grasping`` (N, 1).
    """
    for key in ("t", "p_WT"):
        if key not in run:
            raise InputError(f"run: no array {key!r} (a run file of drake-flowfield run)")
    t = np.asarray(run["t"], dtype=float).reshape(-1)
    p = np.asarray(run["p_WT"], dtype=float)
    if p.shape != (len(t), 3):
        raise InputError(f"run: p_WT has shape {p.shape}; expected ({len(t)}, 3)")
    windows = [(g.t_start, g.t_end) for g in cfg.grasps if g.refine]
    if not windows and "grasping" in run:
        windows = grasp_windows(t, run["grasping"])
    if not windows:
        raise InputError("scenario: no grasp has refine: true, and the run records no grasp")
    period = float(cfg.field_period)
    on_period = np.abs(t / period - np.round(t / period)) < 1e-6
    out = []
    for t0, t1 in sorted(windows):
        keep = (t >= t0 - 1e-9) & (t < t1 - 1e-9) & on_period
        if not keep.any():
            raise InputError(f"run: no samples in the grasp [{t0:g}, {t1:g}) s (the run lasts "
                             f"{t[-1]:g} s)")
        out.append((p[keep], t[keep]))
    return out


def refine_from_run(field: FlowField, cfg, run):
    """``field`` (not changed) refined by each refining grasp of a run, in time order.

    Returns
    -------
    refined : FlowField
        A new field (a copy of ``field`` when every grasp was a pull).
    report : list of dict
        Per grasp: ``kind`` ("correction" or "pull"), and the correction's
        record (:meth:`FlowField.refine`) or the pull's message.
    """
    import copy

    refined = copy.deepcopy(field)
    report = []
    for X, t in corrections_of_run(cfg, run):
        try:
            refined.refine(X, t)
        except PullNotCorrection as err:
            report.append({"kind": "pull", "t": [float(t[0]), float(t[-1])],
                           "message": str(err)})
        else:
            report.append({"kind": "correction", **refined.corrections_[-1]})
    return refined, report


def main_refine(skill: Path, scenario: Path, run_file: Path, out: Path) -> int:
    """``drake-flowfield refine SKILL.json SCENARIO.yaml RUN.npz --out NEW.json``."""
    from drake_flowfield.experiments.config import load_scenario

    field = FlowField.load(skill)
    cfg = load_scenario(scenario)
    run_file = Path(run_file)
    if not run_file.is_file():
        raise FileNotFoundError(f"run: no file at {str(run_file)!r}")
    try:
        with np.load(run_file) as data:
            run = {k: data[k] for k in data.files}
    except (ValueError, OSError) as err:
        raise InputError(f"run: {run_file}: not a run file (.npz): {err}") from None
    refined, report = refine_from_run(field, cfg, run)
    for r in report:
        if r["kind"] == "pull":
            print(f"grasp {r['t'][0]:.2f}-{r['t'][1]:.2f} s: {r['message']}")
        else:
            print(f"grasp {r['t'][0]:.2f}-{r['t'][1]:.2f} s: corrected {r['skill']} over "
                  f"{r['arc'][0]:.3f}-{r['arc'][1]:.3f} of its arc, by up to "
                  f"{1e3 * r['max_shift']:.1f} mm (mean {1e3 * r['mean_shift']:.1f} mm), "
                  f"{len(r['components'])} of {field.n_components_} components")
    if not any(r["kind"] == "correction" for r in report):
        raise PullNotCorrection(f"{skill}: no grasp of the run corrected the skill (each was "
                                "a pull); no file written")
    path = refined.save(out)
    print(f"wrote {path}")
    return 0

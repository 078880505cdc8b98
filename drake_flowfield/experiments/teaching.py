"""Kinesthetic teaching of the built-in letters in simulation, and learning from it.

The WAM runs in gravity compensation only; a scripted hand
(:class:`~drake_flowfield.robot.systems.HumanForceScript`) drags the pen tip
along the human letters of the package data, mapped onto the board with pen
lifts (:func:`~drake_flowfield.experiments.letters.letter_paths`). The logged
tip positions are the demonstrations; nothing else is used to learn. One
field is then fitted per letter (:func:`learn_skill`).
"""

from __future__ import annotations

import numpy as np

from drake_flowfield.data.demos import demonstrations_to_xy, save_demonstrations
from drake_flowfield.experiments._jobs import process_pool, progress_bar
from drake_flowfield.experiments.letters import letter_paths
from drake_flowfield.learning.defaults import POLYORDER, SMOOTHING_TIME, skill_params, smoothing_window
from drake_flowfield.learning.flowfield import WEIGHTINGS, FlowField

__all__ = ["LOG_PERIOD", "TEACH_LEAD", "teach_letter", "learn_skill", "teach_and_learn"]

#: Period of the logs and of the demonstrations [s].
LOG_PERIOD = 0.01
#: Settling time before the hand starts a demonstration [s].
TEACH_LEAD = 0.3
#: The teaching hand's stiffness [N/m] and damping [N s/m].
HAND_K, HAND_D = 2000.0, 60.0


def _teach_one(path, dt_path, hand_K, hand_D, arm=None):
    """Simulate one demonstration on ``arm`` (an :class:`~drake_flowfield.experiments.config.ArmSpec`,
    default the WAM); return the logged tip positions (T, 3) [m] and the peak hand force [N]."""
    from drake_flowfield.experiments.config import ArmSpec
    from drake_flowfield.robot.arm import PenLevelIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import GraspSegment

    T = dt_path * (len(path) - 1)
    times = TEACH_LEAD + dt_path * np.arange(len(path))
    seg = GraspSegment(0.0, TEACH_LEAD + T + 0.2, np.vstack([path[:1], path]),
                       times=np.concatenate([[0.0], times]), K_h=hand_K, D_h=hand_D,
                       interpolation="spline")
    arm = arm or ArmSpec()
    model, tip_frame = arm.resolved()
    built = MakeArmDiagram(None, model, tip_frame, q0=PenLevelIK(path[0], model, tip_frame),
                           segments=[seg], log_period=LOG_PERIOD, with_board=arm.board)
    logs = simulate(built, TEACH_LEAD + T + 0.2)
    keep = (logs["t"] >= TEACH_LEAD - 1e-9) & (logs["t"] <= TEACH_LEAD + T + 1e-9)
    return logs["p_WT"][keep], float(np.max(np.linalg.norm(logs["f_human"], axis=1)))


def teach_letter(name: str, n: int = 5, height: float = 0.19, time_scale: float = 4.0,
                 hand_K: float = HAND_K, hand_D: float = HAND_D, arm=None, progress=None):
    """Kinesthetic teaching of a built-in letter in simulation (on the WAM, or ``arm``).

    Parameters
    ----------
    name : {"A", "B"}
    n : int
        Number of demonstrations (the first ``n`` human handwritings).
    height : float
        Letter height on the board [m].
    time_scale : float
        The hand is this many times slower than the handwriting.
    hand_K, hand_D : float
        The hand's stiffness [N/m] and damping [N s/m].
    arm : ArmSpec, optional
        The arm taught (default the WAM).
    progress : callable, optional
        Called with no argument after each demonstration.

    Returns
    -------
    demos : list of ndarray, each shape (T_i, 3)
        Logged pen-tip positions p_WT [m], sampled every ``LOG_PERIOD``.
    info : dict
        The hand's paths and the peak hand force [N].
    """
    paths, dt = letter_paths(name, n, height)
    dt_path = dt * time_scale
    demos, peaks = [], []
    for path in paths:
        demo, peak = _teach_one(path, dt_path, hand_K, hand_D, arm)
        demos.append(demo)
        peaks.append(peak)
        if progress is not None:
            progress()
    return demos, {"hand_paths": paths, "peak_hand_force": peaks, "dt": LOG_PERIOD}


def learn_skill(demos, weighting: str, n_components="auto", *, name="skill",
                random_state=0) -> FlowField:
    """Fit one skill from tip-position demonstrations (T_i, 3) [m] sampled at ``LOG_PERIOD``,
    with the defaults of learned skills (:mod:`drake_flowfield.learning.defaults`)."""
    X, Xdot, groups = demonstrations_to_xy(
        demos, dt=LOG_PERIOD, smoothing_window=smoothing_window(SMOOTHING_TIME, LOG_PERIOD),
        polyorder=POLYORDER, return_groups=True)
    params = skill_params(weighting, n_components=n_components)
    field = FlowField(random_state=random_state, **params).fit(X, Xdot, groups)
    field.skill_names_ = [name]
    return field


def _teach_job(args):
    """One demonstration: ``(name, index, teaching, arm)`` -> ``(name, index, demo, peak)``."""
    name, index, teaching, arm = args
    paths, dt = letter_paths(name, teaching.demonstrations, teaching.letter_height)
    demo, peak = _teach_one(paths[index], dt * teaching.time_scale, HAND_K, HAND_D, arm)
    return name, index, demo, peak


def _stand_in_demos(field: FlowField):
    """What stands for the demonstrations of a skill given as a file: one path from its
    first skill's start point through the component means to its end point [m] (the
    file's start and end points; only the means for a file that has none)."""
    start, end = field.start_points_[0], field.end_points_[0]
    if np.all(np.isfinite(start)) and np.all(np.isfinite(end)):
        return [np.vstack([start, field.means_, end])]
    return [field.means_]


def teach_and_learn(cfg, out, progress, jobs=2):
    """Teach a scenario's built-in skills (in parallel), learn them under every scheme, load
    its file skills; write ``out/demos_<skill>.npz``.

    Parameters
    ----------
    cfg : ScenarioConfig
    out : Path
        Output folder.
    progress : callable
        Called with one line of text per stage.
    jobs : int
        Worker processes for the teaching.

    Returns
    -------
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        Tip positions [m] (a file skill's stand-in: see :func:`_stand_in_demos`).
    per_scheme : dict of str -> dict of str -> FlowField
        The skills fitted under each weighting scheme.
    """
    builtin = [s.name for s in cfg.skills if not s.file]
    demos_by_skill = {}
    if builtin:
        progress(f"kinesthetic teaching in gravity compensation: {', '.join(builtin)} "
                 f"({cfg.teaching.demonstrations} demonstrations each)")
        n = cfg.teaching.demonstrations
        # One job per demonstration, so that the bar moves and the workers stay balanced.
        tasks = [(name, i, cfg.teaching, cfg.arm) for name in builtin for i in range(n)]
        taught, peaks = {}, {name: [] for name in builtin}
        bar = progress_bar(len(tasks), "teaching", "demo")
        with process_pool(min(jobs, len(tasks))) as pool:
            for name, i, demo, peak in pool.map(_teach_job, tasks):
                taught[name, i] = demo
                peaks[name].append(peak)
                bar.update()
                if len(peaks[name]) == n:
                    demos_by_skill[name] = [taught[name, k] for k in range(n)]
                    save_demonstrations(out / f"demos_{name}.npz", demos_by_skill[name],
                                        dt=LOG_PERIOD)
                    progress(f"  taught {name}: {n} demonstrations, peak hand force "
                             f"{max(peaks[name]):.1f} N")
        bar.close()
    per_scheme = {}
    fits = [s for s in cfg.skills if not s.file]
    bar = progress_bar(len(WEIGHTINGS) * len(fits), "learning", "fit")
    for weighting in WEIGHTINGS:
        skills = {}
        for s in cfg.skills:
            if s.file:
                skills[s.name] = FlowField.load(s.file)
            else:
                skills[s.name] = learn_skill(demos_by_skill[s.name], weighting,
                                             cfg.teaching.n_components, name=s.name)
                bar.update()
        per_scheme[weighting] = skills
    bar.close()
    for s in cfg.skills:
        if s.file and s.name not in demos_by_skill:
            demos_by_skill[s.name] = _stand_in_demos(per_scheme[cfg.weighting][s.name])
    return demos_by_skill, per_scheme

"""One scenario run: build the closed loop, simulate it, write the run file.

:func:`run_scenario` pools the scenario's skills under its weighting scheme,
turns its grasps and pushes into the scripted hand's segments
(:func:`human_segments`) and simulates the diagram
of :func:`drake_flowfield.robot.diagram.MakeArmDiagram`; :func:`write_run`
writes the README's run file. :func:`main_run` is the ``run`` command.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_flowfield._files import atomic_savez, atomic_write_text
from drake_flowfield._validate import InputError
from drake_flowfield.experiments import metrics as M
from drake_flowfield.experiments._jobs import Progress
from drake_flowfield.experiments.config import ScenarioConfig, parse_target
from drake_flowfield.experiments.teaching import LOG_PERIOD, teach_and_learn
from drake_flowfield.learning.flowfield import FlowField

__all__ = ["RUN_KEYS", "away_point", "path_point", "human_segments", "controller_options",
           "source_options", "scenario_diagram", "run_scenario", "free_space_push", "write_run",
           "refine_windows", "refined_skills",
           "check_scenario_reach",
           "write_replay", "main_run"]

#: The arrays of a run file (see the README's file formats).
RUN_KEYS = ("t", "q", "p_WT", "v_WT", "p_WT_desired", "v_WT_desired", "a_WT_desired",
            "p_WT_reference", "drag", "weights", "activation", "tau", "power", "energy",
            "f_human")


def _start_point(demos):
    """Mean first point (3,) [m] of a skill's demonstrations."""
    return np.mean([d[0] for d in demos], axis=0)


def away_point(demos_by_skill: dict, distance: float, direction=(-1.0, 0.0, 1.2)) -> np.ndarray:
    """The first point along ``direction`` from the skills' centre that is ``distance`` [m]
    from every demonstration point (default: up and back towards the robot, where the
    WAM reaches it with the pen still level)."""
    allp = np.vstack([np.vstack(d) for d in demos_by_skill.values()])
    center = allp.mean(axis=0)
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    for s in np.arange(0.0, 3.0, 0.005):
        p = center + s * u
        if np.linalg.norm(allp - p, axis=1).min() >= distance:
            return p
    raise InputError(f"away_distance: no point {distance} m from every skill along {direction}")


def path_point(demos, fraction: float) -> np.ndarray:
    """The point (3,) [m] at ``fraction`` in [0, 1] of the arc of a skill's mean path.

    The mean over the demonstrations (each (T_i, 3) [m]) of each one's point
    at ``fraction`` of its own arc length, linearly interpolated between
    samples: ``path_point(demos, 0)`` is the mean first point, ``1`` the mean
    last point.
    """
    points = []
    for d in demos:
        d = np.asarray(d, dtype=float)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(d, axis=0), axis=1))])
        target = fraction * s[-1]
        points.append([np.interp(target, s, d[:, j]) for j in range(d.shape[1])])
    return np.mean(points, axis=0)


def _target_point(cfg: ScenarioConfig, to: str, demos_by_skill) -> np.ndarray:
    """A grasp's ``to`` target (3,) [m] in the world frame (see
    :class:`~drake_flowfield.experiments.config.GraspConfig`)."""
    kind, skill, fraction = parse_target(to, [s.name for s in cfg.skills])
    if kind == "away":
        return away_point(demos_by_skill, cfg.away_distance, cfg.away_direction)
    if fraction == 0.0:
        return _start_point(demos_by_skill[skill])
    return path_point(demos_by_skill[skill], fraction)


def human_segments(cfg: ScenarioConfig, demos_by_skill):
    """The scenario's grasps and pushes as the scripted hand's segments, in time order.

    Returns
    -------
    list of GraspSegment and PushSegment
    """
    from drake_flowfield.robot.systems import GraspSegment, PushSegment

    segs = []
    for g in cfg.grasps:
        wp = np.asarray(g.waypoints, dtype=float).reshape(-1, 3)
        if g.to:
            wp = np.vstack([wp, _target_point(cfg, g.to, demos_by_skill)])
        # Move in the first 80 % of the grasp, hold in the rest.
        t_move = g.t_start + 0.8 * (g.t_end - g.t_start)
        times = np.linspace(g.t_start, t_move, len(wp) + 1)[1:] if g.from_tip else \
            np.linspace(g.t_start, t_move, len(wp))
        segs.append(GraspSegment(g.t_start, g.t_end, wp, times=times, K_h=g.stiffness,
                                 D_h=g.damping, f_max=g.max_force or None,
                                 from_tip=g.from_tip, interpolation=g.interpolation))
    for push in cfg.pushes:
        segs.append(PushSegment(push.t_start, push.t_end, push.force_W(), ramp=push.ramp))
    return sorted(segs, key=lambda seg: seg.t_start)


def _initial_posture(cfg: ScenarioConfig, demos_by_skill) -> np.ndarray:
    """``arm.q0`` or ``q0`` as given, else the pen-level posture of the scenario's arm at
    ``p0`` or at the start skill's start (InputError where the arm does not reach it)."""
    for q0 in (cfg.arm.q0, cfg.q0):
        if np.asarray(q0).size:
            return np.asarray(q0, dtype=float)
    from drake_flowfield.robot.arm import PenLevelIK, TipIKError

    p0 = np.asarray(cfg.p0, dtype=float) if np.asarray(cfg.p0).size else \
        _start_point(demos_by_skill[cfg.start_skill or cfg.skills[0].name])
    model, tip_frame = cfg.arm.resolved()
    try:
        return PenLevelIK(p0, model, tip_frame)
    except TipIKError as err:
        raise InputError(f"{cfg.name}: the {cfg.arm.label()} arm does not reach the start "
                         f"point {np.round(p0, 3).tolist()} m with its tip level ({err}); give "
                         "arm.q0") from None


def controller_options(cfg: ScenarioConfig) -> dict:
    """The ImpedanceController's keyword arguments of the scenario's gains and periods."""
    g = cfg.gains
    options = dict(period=cfg.torque_period, K_trans=g.K_trans, D_trans=g.D_trans,
                   K_rot=tuple(g.K_rot), D_rot=tuple(g.D_rot), null_damping=g.null_damping,
                   free_space=dict(damping=g.free_space_damping,
                                   friction=g.free_space_friction),
                   energy_tank=dict(capacity=g.tank_capacity, enabled=g.energy_tank))
    if not g.drag_release:      # (else the diagram releases it where the gains allow)
        options["release_drag"] = False
    return options


def source_options(cfg: ScenarioConfig) -> dict:
    """The FlowFieldSource's keyword arguments of the scenario (the activation function, the
    leashes)."""
    g = cfg.gains
    return dict(activation=g.activation, leash=g.leash, reference_leash=g.reference_leash,
                reference_memory=g.reference_memory)


def pooled_field(cfg: ScenarioConfig, skills: dict) -> FlowField:
    """The scenario's skills pooled into one field under its weighting scheme."""
    return FlowField.union([skills[s.name] for s in cfg.skills],
                           names=[s.name for s in cfg.skills], weighting=cfg.weighting)


def scenario_diagram(cfg: ScenarioConfig, skills: dict, demos_by_skill: dict, *,
                     live_hand=None):
    """The closed loop of one scenario, built but not simulated.

    Parameters
    ----------
    cfg : ScenarioConfig
    skills : dict of str -> FlowField
        One fitted field per skill (pooled here under ``cfg.weighting``).
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        The demonstrations [m] (for the start point and the away point).
    live_hand : dict, optional
        A live hand with these :class:`~drake_flowfield.robot.systems.LiveHand`
        keyword arguments instead of the scenario's scripted grasps and pushes
        (the diagram's input ``human.command`` then drives it), and a
        :class:`~drake_flowfield.robot.systems.refiner.CorrectableFlowFieldCommand`
        as the source, whose grasps come from the input ``source.refining`` (1 while
        a correcting grasp holds the tip).

    Returns
    -------
    built
        What :func:`~drake_flowfield.robot.diagram.MakeArmDiagram` returned.
    field : FlowField
        The pooled field.
    q0 : ndarray, shape (nq,)
        The initial posture [rad].
    """
    from drake_flowfield.robot.diagram import MakeArmDiagram

    field = pooled_field(cfg, skills)
    q0 = _initial_posture(cfg, demos_by_skill)
    g = cfg.gains
    controller = controller_options(cfg)
    commanded = field
    if cfg.max_speed > 0:
        from drake_flowfield.learning.safety import DEFAULT_MAX_ACCELERATION, BoundedField
        commanded = BoundedField(field, max_speed=cfg.max_speed,
                                 max_acceleration=cfg.max_acceleration or DEFAULT_MAX_ACCELERATION)
    gains = None
    if g.from_covariances:
        from drake_flowfield.learning.stiffness import CovarianceGains
        gains = CovarianceGains(field, g.k_min, g.k_max, K_default=g.K_trans,
                                D_default=g.D_trans)
    segments = human_segments(cfg, demos_by_skill) if live_hand is None else ()
    model, tip_frame = cfg.arm.resolved()
    options = dict(q0=q0, with_board=cfg.arm.board, segments=segments,
                   time_step=cfg.time_step, field_period=cfg.field_period,
                   controller=controller, log_period=LOG_PERIOD, covariance_gains=gains,
                   live_hand=live_hand, source=source_options(cfg),
                   max_speed=cfg.max_speed or 0.0)
    if live_hand is not None:           # a live hand's grasp after Correct is a correction
        return _correctable_diagram(commanded, model, tip_frame, options,
                                    refining_input=True), field, q0
    windows = refine_windows(cfg)
    if not windows:
        return MakeArmDiagram(commanded, model, tip_frame, **options), field, q0
    return _correctable_diagram(commanded, model, tip_frame, options, windows=windows), field, q0


def refine_windows(cfg: ScenarioConfig) -> list:
    """The ``(t_start, t_end)`` [s] of the scenario's refining grasps (``refine: true``)."""
    return [(g.t_start, g.t_end) for g in cfg.grasps if g.refine]


def _correctable_diagram(commanded, model, tip_frame, options, **refiner):
    """:func:`~drake_flowfield.robot.diagram.MakeArmDiagram`'s diagram with a
    :class:`~drake_flowfield.robot.systems.refiner.CorrectableFlowFieldCommand` as its
    source (the same keywords, mapped as MakeArmDiagram maps them; ``refiner``: its
    ``windows`` or ``refining_input=True``, whose input the diagram exports as
    ``source.refining``)."""
    from functools import partial

    from drake_flowfield.robot.diagram import BuildArmDiagram
    from drake_flowfield.robot.diagram_config import (ArmConfig, ArmDiagramConfig,
                                                      ControlConfig, HumanConfig)
    from drake_flowfield.robot.systems.refiner import CorrectableFlowFieldCommand

    o = options
    config = ArmDiagramConfig(
        arm=ArmConfig(model=model, tip_frame=tip_frame, time_step=o["time_step"], q0=o["q0"],
                      with_board=o["with_board"]),
        control=ControlConfig(field_period=o["field_period"], source=dict(o["source"]),
                              controller=dict(o["controller"]),
                              covariance_gains=o["covariance_gains"],
                              max_speed=o["max_speed"]),
        human=HumanConfig(segments=tuple(o["segments"]), live=o["live_hand"]),
        log_period=o["log_period"])
    return BuildArmDiagram(config, commanded,
                           source_factory=partial(CorrectableFlowFieldCommand, **refiner))


def run_scenario(cfg: ScenarioConfig, skills: dict, demos_by_skill: dict, *,
                 show_progress: bool = False):
    """Simulate one scenario.

    Parameters
    ----------
    cfg : ScenarioConfig
    skills : dict of str -> FlowField
        One fitted field per skill (pooled here under ``cfg.weighting``).
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        The demonstrations [m] (for the start point, the away point and metrics).
    show_progress : bool
        A progress bar of the simulated time on a terminal (quiet in a pipe).

    Returns
    -------
    logs : dict of str -> ndarray
        The run's arrays (see the README's run-file format).
    field : FlowField
        The pooled field.
    built
        What :func:`~drake_flowfield.robot.diagram.MakeArmDiagram` returned.
    """
    from drake_flowfield.robot.diagram import simulate

    from drake_flowfield.robot.diagram import initial_context
    from drake_flowfield.robot.systems.refiner import flow_field_of

    built, field, _ = scenario_diagram(cfg, skills, demos_by_skill)
    refiner = getattr(built.systems.get("source"), "refiner", None)
    context = None if refiner is None else initial_context(built)
    if show_progress:
        from drake_flowfield.experiments._jobs import progress_bar

        bar = progress_bar(cfg.duration, f"simulating {cfg.name}", "s")
        bar.bar_format = "{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]"
        logs = simulate(built, cfg.duration, context=context,
                        on_advance=lambda t: bar.update(t - bar.n))
        bar.close()
    else:
        logs = simulate(built, cfg.duration, context=context)
    if "grasping" not in logs:
        logs["grasping"] = np.zeros((len(logs["t"]), 1))
    if refiner is not None:
        logs["corrections"] = refiner.corrections(context)
        logs["refined_field"] = flow_field_of(refiner.held_field(context))
    return logs, field, built


def refined_skills(cfg: ScenarioConfig, skills: dict, logs) -> dict:
    """Each skill a run corrected, refined (name -> FlowField), from its logs'
    ``refined_field`` (:func:`run_scenario`); empty for a run without a correction."""
    from drake_flowfield.learning.refine import refined_skill

    corrected = {c["skill"] for c in logs.get("corrections", ()) if c["kind"] == "correction"}
    return {s.name: refined_skill(logs["refined_field"], skills[s.name], s.name)
            for s in cfg.skills if s.name in corrected}


#: The free-space push of :func:`free_space_push`: force [N], duration [s], direction.
FREE_SPACE_PUSH = (10.0, 0.5, "away_from_board")


def free_space_push(cfg: ScenarioConfig, skills: dict, demos_by_skill: dict,
                    push=FREE_SPACE_PUSH, log_period: float = 1e-3) -> dict:
    """A push on the pen tip where no skill is active, with the scenario's skills and gains.

    The arm starts at rest at the scenario's away point (``away_distance``
    from every demonstration, :func:`away_point`); from 0.5 s a force of
    ``push = (magnitude [N], duration [s], direction)`` (a name of
    :data:`~drake_flowfield.experiments.config.PUSH_DIRECTIONS`; default 10 N
    for 0.5 s away from the board, towards the writer, the heaviest direction
    of the WAM there) pushes the tip; the run lasts 2 s after the push.

    Returns
    -------
    dict
        ``push_speed`` [m/s]: the tip speed 0.3 s after the push starts;
        ``push_coast`` [m]: the largest distance from where the push ended;
        ``push_rest_time`` [s]: time after the push ends until the tip
        stays below 1 mm/s (None if it does not within 2 s);
        ``push_weight_sum``: the largest sum of the weights along the way
        (outside every region: below 1e-3).
    """
    from drake_flowfield.experiments.config import push_direction
    from drake_flowfield.robot.arm import PenLevelIK
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import PushSegment

    magnitude, length, direction = push
    field = pooled_field(cfg, skills)
    p0 = away_point(demos_by_skill, cfg.away_distance, cfg.away_direction)
    t0, t1 = 0.5, 0.5 + length
    model, tip_frame = cfg.arm.resolved()
    q0 = PenLevelIK(p0, model, tip_frame)           # at rest at the away point
    built = MakeArmDiagram(field, model, tip_frame, q0=q0, with_board=cfg.arm.board,
                           time_step=cfg.time_step,
                           field_period=cfg.field_period, controller=controller_options(cfg),
                           source=source_options(cfg),
                           segments=[PushSegment(t0, t1, magnitude * push_direction(direction))],
                           log_period=log_period, max_speed=0.0)
    logs = simulate(built, t1 + 2.0)
    t = np.asarray(logs["t"]).reshape(-1)
    speed = np.linalg.norm(logs["v_WT"], axis=1)
    i1 = M.index_at(t, t1)
    moving = np.flatnonzero(speed[i1:] >= M.SPEED_EPS)
    rest = None if len(moving) and moving[-1] == len(t) - i1 - 1 else \
        (float(t[i1 + moving[-1] + 1] - t1) if len(moving) else 0.0)
    return {"push_speed": float(speed[M.index_at(t, t0 + 0.3)]),
            "push_coast": float(np.linalg.norm(logs["p_WT"][i1:] - logs["p_WT"][i1],
                                               axis=1).max()),
            "push_rest_time": rest,
            "push_weight_sum": float(np.asarray(logs["weights"]).sum(axis=1).max())}


def write_run(out: Path, cfg: ScenarioConfig, logs, extra=()) -> Path:
    """Write ``<scenario>_<weighting>.npz`` with the README's arrays (and the logs named in
    ``extra``)."""
    path = out / f"{cfg.name}_{cfg.weighting}.npz"
    arrays = {k: np.asarray(logs[k]) for k in (*RUN_KEYS, *extra)}
    arrays["t"] = arrays["t"].reshape(-1)
    atomic_savez(path, **arrays)
    return path


def write_replay(out: Path, name: str, logs, demos_by_skill, weighting: str) -> Path:
    """``out/replay_<name>.html``: the run in Meshcat, offline (demonstrations grey)."""
    from matplotlib.colors import to_rgba

    from drake_flowfield.experiments.figures import SCHEME_COLORS
    from drake_flowfield.robot.replay import write_html_replay

    lines = {f"demos/{skill}/{i}": (d, (0.6, 0.6, 0.6, 1.0))
             for skill, demos in demos_by_skill.items() for i, d in enumerate(demos)}
    lines["tip_path"] = (logs["p_WT"], to_rgba(SCHEME_COLORS.get(weighting, "k")))
    return write_html_replay(out / f"replay_{name}.html", logs["t"], logs["q"], lines=lines)


def check_scenario_reach(cfg: ScenarioConfig, skills: dict) -> None:
    """Refuse (InputError, one line) a scenario whose arm cannot hold its tip pen-forward at
    ``p0`` or at a skill file's start, component means or end
    (:func:`~drake_flowfield.robot.reach.check_reach`); the built-in letters are taught
    on the arm itself."""
    from drake_flowfield.robot.reach import check_reach, skill_points

    model, tip_frame = cfg.arm.resolved()
    if np.asarray(cfg.p0).size:
        check_reach(np.asarray(cfg.p0, dtype=float)[None], ["start point p0"], model,
                    tip_frame, what=f"{cfg.name}: p0")
    for s in cfg.skills:
        if s.file:
            points, labels = skill_points(skills[s.name])
            check_reach(points, labels, model, tip_frame,
                        what=f"{cfg.name}: skill {s.name!r} ({Path(s.file).name})")


def main_run(cfg: ScenarioConfig, out: Path, html: bool = False) -> int:
    """``drake-flowfield run SCENARIO.yaml --out DIR [--html]``."""
    if not np.asarray(cfg.arm.q0).size and not np.asarray(cfg.q0).size:
        check_scenario_reach(cfg, {s.name: FlowField.load(s.file) for s in cfg.skills
                                   if s.file})
    progress = Progress()
    demos_by_skill, per_scheme = teach_and_learn(cfg, out, progress, jobs=2)
    for name, f in per_scheme[cfg.weighting].items():
        if name in {s.name for s in cfg.skills if not s.file}:
            f.save(out / f"skill_{name}_{cfg.weighting}.json")
    progress(f"simulating {cfg.name} with {cfg.weighting} weights for {cfg.duration:.1f} s")
    logs, field, _ = run_scenario(cfg, per_scheme[cfg.weighting], demos_by_skill,
                                  show_progress=True)
    path = write_run(out, cfg, logs)
    # A corrected skill is measured against its refined field (its demonstrations moved
    # with the correction).
    summary = M.scenario_metrics(cfg, logs, demos_by_skill,
                                 field=logs.get("refined_field", field))
    if "corrections" in logs:
        summary["corrections"] = logs["corrections"]
        for c in logs["corrections"]:
            what = (f"corrected {c['skill']} over {c['arc'][0]:.3f}-{c['arc'][1]:.3f} of its "
                    f"arc, by up to {1e3 * c['max_shift']:.1f} mm"
                    if c["kind"] == "correction" else c["message"])
            progress(f"grasp {c['t'][0]:g}-{c['t'][1]:g} s: {what}")
        for name, skill in refined_skills(cfg, per_scheme[cfg.weighting], logs).items():
            progress(f"wrote {skill.save(out / f'{name}_refined.json')}")
    atomic_write_text(out / f"summary_{cfg.name}_{cfg.weighting}.json",
                      json.dumps(summary, indent=1))
    progress(f"wrote {path}")
    from drake_flowfield.experiments.run_figures import write_run_figures

    for figure in write_run_figures(out, cfg, logs, field, demos_by_skill):
        progress(f"wrote {figure}")
    if html:
        replay = write_replay(out, f"{cfg.name}_{cfg.weighting}", logs, demos_by_skill,
                              cfg.weighting)
        progress(f"wrote {replay}")
    print(M.format_table({cfg.weighting: summary}))
    return 0

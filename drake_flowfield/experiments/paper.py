"""The paper's experiments on the simulated WAM: teach, learn, stop, switch.

1. Kinesthetic teaching: the arm runs in gravity compensation only; a scripted
   hand (:class:`~drake_flowfield.robot.systems.HumanForceScript`) drags the pen tip
   along the human letters of the package data, mapped onto the board with pen
   lifts (:mod:`drake_flowfield.data.strokes`). The logged tip positions are the
   demonstrations; nothing else is used to learn.
2. Learning: one field per letter, pooled with :meth:`FlowField.union`.
3. Reproduction: the scenario's script (see ``examples/stop_and_switch.yaml``)
   under the scenario's weighting scheme; metrics from the logs.

Everything here composes the Drake systems of :mod:`drake_flowfield.robot.diagram`;
the CLI calls :func:`main_demo` and :func:`main_run`.
"""

from __future__ import annotations

import copy
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from drake_flowfield._files import atomic_savez, atomic_write_text
from drake_flowfield.data.demos import demonstrations_to_xy, save_demonstrations
from drake_flowfield.learning.flowfield import WEIGHTINGS, FlowField
from drake_flowfield.data.letters import load_letter
from drake_flowfield.data.strokes import BoardFrame, letter_to_board
from drake_flowfield.experiments import metrics as M
from drake_flowfield.experiments.config import ScenarioConfig, load_scenario

__all__ = ["LETTER_Y", "letter_center", "teach_letter", "learn_skill", "run_scenario", "main_demo",
           "main_run", "demo_scenario"]

#: Board positions of the letters' centres in the world frame [m] (x: drawing plane).
LETTER_Y = {"A": 0.13, "B": -0.13}
LETTER_Z = 0.43
#: Period of the logs and of the demonstrations [s].
LOG_PERIOD = 0.01
#: Settling time before the hand starts a demonstration [s].
TEACH_LEAD = 0.3


def _board():
    from drake_flowfield.robot.arm import WAM_BOARD
    return WAM_BOARD


def letter_center(name: str) -> np.ndarray:
    """World position (3,) [m] of a built-in letter's centre on the drawing plane."""
    return np.array([_board().drawing_x, LETTER_Y[name], LETTER_Z])


def letter_paths(name: str, n: int, height: float):
    """The first ``n`` human demonstrations of a letter as 3-D pen paths (T, 3) [m]."""
    letter = load_letter(name)
    if n > len(letter.demos):
        raise ValueError(f"teaching.demonstrations: letter {name} has only "
                         f"{len(letter.demos)} demonstrations, asked for {n}")
    board = BoardFrame(origin_W=letter_center(name))
    return letter_to_board(letter.demos[:n], board, height=height), letter.dt


def _ik(p_WT, q_guess=None):
    from drake_flowfield.robot.arm import WamPenIK
    return WamPenIK(p_WT, q_guess)


def _teach_one(path, dt_path, hand_K, hand_D):
    """Simulate one demonstration; return the logged tip positions (T, 3) [m]."""
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
    from drake_flowfield.robot.systems import GraspSegment

    T = dt_path * (len(path) - 1)
    times = TEACH_LEAD + dt_path * np.arange(len(path))
    seg = GraspSegment(0.0, TEACH_LEAD + T + 0.2, np.vstack([path[:1], path]),
                       times=np.concatenate([[0.0], times]), K_h=hand_K, D_h=hand_D,
                       interpolation="spline")
    built = MakeArmDiagram(None, q0=_ik(path[0]), segments=[seg], log_period=LOG_PERIOD)
    logs = simulate(built, TEACH_LEAD + T + 0.2)
    keep = (logs["t"] >= TEACH_LEAD - 1e-9) & (logs["t"] <= TEACH_LEAD + T + 1e-9)
    return logs["p_WT"][keep], float(np.max(np.linalg.norm(logs["f_human"], axis=1)))


def teach_letter(name: str, n: int = 5, height: float = 0.19, time_scale: float = 4.0,
                 hand_K: float = 2000.0, hand_D: float = 60.0):
    """Kinesthetic teaching of a built-in letter in simulation.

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
        demo, peak = _teach_one(path, dt_path, hand_K, hand_D)
        demos.append(demo)
        peaks.append(peak)
    return demos, {"hand_paths": paths, "peak_hand_force": peaks, "dt": LOG_PERIOD}


def learn_skill(demos, weighting: str, n_components=9, *, name="skill", random_state=0,
                min_std=0.006) -> FlowField:
    """Fit one skill from tip-position demonstrations sampled at ``LOG_PERIOD``."""
    X, Xdot = demonstrations_to_xy(demos, dt=LOG_PERIOD, smoothing_window=9)
    field = FlowField(n_components=n_components, weighting=weighting, random_state=random_state,
                      min_std=min_std).fit(X, Xdot)
    field.skill_names_ = [name]
    return field


# ------------------------------------------------------------ scenario
def _start_point(demos):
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
    raise ValueError(f"away_distance: no point {distance} m from every skill along {direction}")


def _segments(cfg: ScenarioConfig, demos_by_skill):
    from drake_flowfield.robot.systems import GraspSegment

    segs = []
    for g in cfg.grasps:
        wp = np.asarray(g.waypoints, dtype=float).reshape(-1, 3)
        if g.to == "away":
            wp = np.vstack([wp, away_point(demos_by_skill, cfg.away_distance,
                                           cfg.away_direction)])
        elif g.to:
            wp = np.vstack([wp, _start_point(demos_by_skill[g.to])])
        # Move in the first 80 % of the grasp, hold in the rest.
        t_move = g.t_start + 0.8 * (g.t_end - g.t_start)
        times = np.linspace(g.t_start, t_move, len(wp) + 1)[1:] if g.from_tip else \
            np.linspace(g.t_start, t_move, len(wp))
        segs.append(GraspSegment(g.t_start, g.t_end, wp, times=times, K_h=g.stiffness,
                                 D_h=g.damping, f_max=g.max_force or None,
                                 from_tip=g.from_tip))
    return segs


def run_scenario(cfg: ScenarioConfig, skills: dict, demos_by_skill: dict):
    """Simulate one scenario.

    Parameters
    ----------
    cfg : ScenarioConfig
    skills : dict of str -> FlowField
        One fitted field per skill (pooled here under ``cfg.weighting``).
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        The demonstrations (for the start point, the away point and metrics).

    Returns
    -------
    logs : dict of str -> ndarray
        The run's arrays (see the README's run-file format).
    field : FlowField
        The pooled field.
    """
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    field = FlowField.union([skills[s.name] for s in cfg.skills],
                            names=[s.name for s in cfg.skills], weighting=cfg.weighting)
    if np.asarray(cfg.q0).size:
        q0 = np.asarray(cfg.q0, dtype=float)
    else:
        p0 = np.asarray(cfg.p0, dtype=float) if np.asarray(cfg.p0).size else \
            _start_point(demos_by_skill[cfg.start_skill or cfg.skills[0].name])
        q0 = _ik(p0)
    g = cfg.gains
    controller = dict(period=cfg.torque_period, K_trans=g.K_trans, D_trans=g.D_trans,
                      K_rot=tuple(g.K_rot), D_rot=tuple(g.D_rot), null_damping=g.null_damping)
    commanded = field
    if cfg.max_speed > 0:
        from drake_flowfield.learning.safety import BoundedField
        commanded = BoundedField(field, max_speed=cfg.max_speed,
                                 max_acceleration=cfg.max_acceleration or 2.0)
    gains = None
    if g.from_covariances:
        from drake_flowfield.learning.stiffness import CovarianceGains
        gains = CovarianceGains(field, g.k_min, g.k_max, K_default=g.K_trans,
                                D_default=g.D_trans)
    built = MakeArmDiagram(commanded, q0=q0, segments=_segments(cfg, demos_by_skill),
                           time_step=cfg.time_step, field_period=cfg.field_period,
                           controller=controller, log_period=LOG_PERIOD,
                           covariance_gains=gains)
    logs = simulate(built, cfg.duration)
    if "grasping" not in logs:
        logs["grasping"] = np.zeros((len(logs["t"]), 1))
    return logs, field, built


def demo_scenario(weighting: str, quick: bool = False) -> ScenarioConfig:
    """The demo's stop-and-switch scenario (``examples/stop_and_switch.yaml``)."""
    from drake_flowfield.resources import examples_dir
    cfg = load_scenario(examples_dir() / "stop_and_switch.yaml")
    cfg.weighting = weighting
    if quick:
        cfg.teaching.demonstrations = 3
    return cfg


# ------------------------------------------------------------- outputs
RUN_KEYS = ("t", "q", "p_WT", "v_WT", "p_WT_desired", "v_WT_desired", "a_WT_desired",
            "weights", "tau", "f_human")


def write_run(out: Path, cfg: ScenarioConfig, logs) -> Path:
    """Write ``<scenario>_<weighting>.npz`` with the README's arrays."""
    path = out / f"{cfg.name}_{cfg.weighting}.npz"
    arrays = {k: np.asarray(logs[k]) for k in RUN_KEYS}
    arrays["t"] = arrays["t"].reshape(-1)
    atomic_savez(path, **arrays)
    return path


class Progress:
    """A one-line-per-stage progress display with elapsed wall time."""

    def __init__(self, stream=None):
        self.t0 = time.perf_counter()
        self.stream = stream or sys.stdout

    def __call__(self, message: str):
        print(f"[{time.perf_counter() - self.t0:6.1f} s] {message}", file=self.stream, flush=True)


def _teach_job(args):
    name, teaching = args
    return name, teach_letter(name, teaching.demonstrations, teaching.letter_height,
                              teaching.time_scale)


def _run_job(args):
    cfg, skills, demos_by_skill = args
    t0 = time.perf_counter()
    logs, field, _ = run_scenario(cfg, skills, demos_by_skill)
    wall = time.perf_counter() - t0
    out = {k: logs[k] for k in set(RUN_KEYS) | {"grasping"}}
    return cfg.weighting, out, field, wall


def _pool(jobs):
    return ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"))


def teach_and_learn(cfg: ScenarioConfig, out: Path, progress, jobs=2):
    """Teach the built-in skills (in parallel), load file skills; write demos_<skill>.npz."""
    builtin = [s.name for s in cfg.skills if not s.file]
    demos_by_skill, teach_info = {}, {}
    if builtin:
        progress(f"kinesthetic teaching in gravity compensation: {', '.join(builtin)} "
                 f"({cfg.teaching.demonstrations} demonstrations each)")
        with _pool(min(jobs, len(builtin))) as pool:
            for name, (demos, info) in pool.map(_teach_job, [(n, cfg.teaching) for n in builtin]):
                demos_by_skill[name] = demos
                teach_info[name] = info
                save_demonstrations(out / f"demos_{name}.npz", demos, dt=LOG_PERIOD)
                progress(f"  taught {name}: {len(demos)} demonstrations, peak hand force "
                         f"{max(info['peak_hand_force']):.1f} N")
    per_scheme = {}
    for weighting in WEIGHTINGS:
        skills = {}
        for s in cfg.skills:
            if s.file:
                f = FlowField.load(s.file)
                skills[s.name] = f
            else:
                skills[s.name] = learn_skill(demos_by_skill[s.name], weighting,
                                             cfg.teaching.n_components, name=s.name)
        per_scheme[weighting] = skills
    for s in cfg.skills:
        if s.file and s.name not in demos_by_skill:
            demos_by_skill[s.name] = [per_scheme[cfg.weighting][s.name].means_]
    return demos_by_skill, per_scheme, teach_info


def write_replay(out: Path, name: str, logs, demos_by_skill, weighting: str) -> Path:
    """``DIR/replay_<name>.html``: the run in Meshcat, offline (demonstrations grey)."""
    from matplotlib.colors import to_rgba

    from drake_flowfield.experiments.figures import SCHEME_COLORS
    from drake_flowfield.robot.replay import write_html_replay

    lines = {f"demos/{skill}/{i}": (d, (0.6, 0.6, 0.6, 1.0))
             for skill, demos in demos_by_skill.items() for i, d in enumerate(demos)}
    lines["tip_path"] = (logs["p_WT"], to_rgba(SCHEME_COLORS.get(weighting, "k")))
    return write_html_replay(out / f"replay_{name}.html", logs["t"], logs["q"], lines=lines)


def main_run(cfg: ScenarioConfig, out: Path, html: bool = False) -> int:
    """``drake-flowfield run SCENARIO.yaml --out DIR [--html]``."""
    progress = Progress()
    demos_by_skill, per_scheme, _ = teach_and_learn(cfg, out, progress, jobs=2)
    for name, f in per_scheme[cfg.weighting].items():
        if name in {s.name for s in cfg.skills if not s.file}:
            f.save(out / f"skill_{name}_{cfg.weighting}.json")
    progress(f"simulating {cfg.name} with {cfg.weighting} weights for {cfg.duration:.1f} s")
    logs, field, built = run_scenario(cfg, per_scheme[cfg.weighting], demos_by_skill)
    path = write_run(out, cfg, logs)
    summary = M.scenario_metrics(cfg, logs, demos_by_skill)
    atomic_write_text(out / f"summary_{cfg.name}_{cfg.weighting}.json", json.dumps(summary, indent=1))
    progress(f"wrote {path}")
    if html:
        replay = write_replay(out, f"{cfg.name}_{cfg.weighting}", logs, demos_by_skill,
                              cfg.weighting)
        progress(f"wrote {replay}")
    print(M.format_table({cfg.weighting: summary}))
    return 0


def main_demo(out: Path, jobs: int = 2, quick: bool = False, html: bool = False) -> int:
    """``drake-flowfield demo --out DIR [--html]``: everything, for every scheme."""
    from drake_flowfield.robot.diagram import write_graphviz

    progress = Progress()
    base = demo_scenario("independent", quick)
    demos_by_skill, per_scheme, teach_info = teach_and_learn(base, out, progress, jobs)
    for w, skills in per_scheme.items():
        for name, f in skills.items():
            f.save(out / f"skill_{name}_{w}.json")
    progress("learned A and B: K = " + ", ".join(
        f"{n} {f.n_components_}" for n, f in per_scheme["independent"].items()))
    cfgs = []
    for w in WEIGHTINGS:
        c = copy.deepcopy(base)
        c.weighting = w
        cfgs.append(c)
    progress(f"simulating the stop-and-switch script ({base.duration:.0f} s) under "
             f"{', '.join(WEIGHTINGS)} weights")
    results, fields, walls = {}, {}, {}
    with _pool(jobs) as pool:
        for w, logs, field, wall in pool.map(_run_job, [(c, per_scheme[c.weighting], demos_by_skill)
                                                         for c in cfgs]):
            results[w], fields[w], walls[w] = logs, field, wall
            write_run(out, next(c for c in cfgs if c.weighting == w), logs)
            progress(f"  {w}: simulated in {wall:.1f} s wall ({base.duration / wall:.2f}x real time)")
    summary = {w: M.scenario_metrics(c, results[c.weighting], demos_by_skill)
               for c in cfgs for w in [c.weighting]}
    summary["_ratios"] = M.ratios(summary)
    summary["_info"] = {"wall_time_s": walls, "demonstrations": {k: len(v) for k, v in
                                                                   demos_by_skill.items()}}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    progress("figures")
    _demo_figures(out, base, per_scheme, fields, results, demos_by_skill, summary)
    # The diagram, for the docs.
    from drake_flowfield.robot.diagram import MakeArmDiagram
    from drake_flowfield.robot.systems import GraspSegment
    built = MakeArmDiagram(fields["independent"], segments=[GraspSegment(0.0, 1.0, np.zeros(3))])
    write_graphviz(built.diagram, out / "diagram.dot")
    if html:
        progress("Meshcat replays")
        for c in cfgs:
            path = write_replay(out, f"{c.name}_{c.weighting}", results[c.weighting],
                                demos_by_skill, c.weighting)
            progress(f"  wrote {path}")
    print()
    print(M.format_table({w: summary[w] for w in WEIGHTINGS}))
    r = summary["_ratios"]
    print(f"\npulling away with gmm weights costs {r['effort_ratio_gmm_vs_independent']:.1f}x the "
          f"hand work of independent weights")
    progress(f"done: outputs in {out}")
    return 0


def _phases(cfg):
    return [(g.t_start, g.t_end, "hand") for g in cfg.grasps]


def _demo_figures(out, cfg, per_scheme, fields, results, demos_by_skill, summary):
    from drake_flowfield.experiments import figures
    # Fig. 2: 2-D fields of the two letters (handwriting, side by side).
    fig2 = {}
    a, b = load_letter("A"), load_letter("B")
    db = [d + [20.0, 0.0] for d in b.demos]
    for w in ("independent", "gmm"):
        fa = FlowField(8, weighting=w).fit(*demonstrations_to_xy(a.demos, dt=a.dt))
        fb = FlowField(8, weighting=w).fit(*demonstrations_to_xy(db, dt=b.dt))
        fig2[w] = FlowField.union([fa, fb], names=["A", "B"])
    figures.plot_fields_2d(fig2, a.demos + db, out / "fig2_fields_2d.png")
    r = results["independent"]
    figures.plot_skills(fields["independent"], demos_by_skill, out / "fig3_skills_weights.png",
                        t=r["t"], weights=r["weights"], phases=_phases(cfg))
    rel = {w: [results[w]["p_WT"][M.index_at(results[w]["t"], g.t_end)] for g in cfg.grasps]
           for w in results}
    figures.plot_tip_paths({w: results[w]["p_WT"] for w in ("gmm", "independent", "gated")},
                           demos_by_skill, out / "fig4_tip_paths.png", release_points=rel)
    a_act = M.actual_acceleration(r["t"], r["v_WT"])
    figures.plot_tracking(r["t"], r["v_WT_desired"], r["v_WT"], r["a_WT_desired"], a_act,
                          out / "fig5_tracking.png", phases=_phases(cfg))

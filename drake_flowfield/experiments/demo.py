"""The ``demo`` command: the paper's experiments end to end, under every weighting scheme.

1. Kinesthetic teaching of A and B in simulation, and one field per letter
   and scheme (:mod:`drake_flowfield.experiments.teaching`).
2. The stop-and-switch script of ``examples/stop_and_switch.yaml`` under each
   scheme, in parallel (:mod:`drake_flowfield.experiments.runs`).
3. The metrics of each run (:mod:`drake_flowfield.experiments.metrics`) in
   ``summary.json``, the figures (:mod:`drake_flowfield.experiments.figures`),
   the diagram as Graphviz and, on request, Meshcat replays.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import numpy as np

from drake_flowfield._files import atomic_write_text
from drake_flowfield.data.demos import demonstrations_to_xy
from drake_flowfield.data.letters import load_letter
from drake_flowfield.experiments import metrics as M
from drake_flowfield.experiments._jobs import Progress, process_pool, progress_bar
from drake_flowfield.experiments.config import ScenarioConfig, load_scenario
from drake_flowfield.experiments.runs import (
    RUN_KEYS,
    free_space_push,
    run_scenario,
    write_replay,
    write_run,
)
from drake_flowfield.experiments.teaching import teach_and_learn
from drake_flowfield.learning.flowfield import WEIGHTINGS, FlowField

__all__ = ["demo_scenario", "main_demo"]


def demo_scenario(weighting: str, quick: bool = False, tank: bool = True,
                  max_speed=None) -> ScenarioConfig:
    """The demo's stop-and-switch scenario (``examples/stop_and_switch.yaml``); ``tank=False``
    opens the energy tank's gate (for the comparison of the README); ``max_speed`` [m/s]
    replaces the file's speed bound (0: unbounded, as the paper ran it)."""
    from drake_flowfield.resources import examples_dir

    cfg = load_scenario(examples_dir() / "stop_and_switch.yaml")
    cfg.weighting = weighting
    cfg.gains.energy_tank = bool(tank)
    if max_speed is not None:
        cfg.max_speed = float(max_speed)
        cfg.validate("--max-speed")
    if quick:
        cfg.teaching.demonstrations = 3
    return cfg


def _run_job(args):
    kind, cfg, skills, demos_by_skill = args
    t0 = time.perf_counter()
    if kind == "push":
        return kind, cfg.weighting, free_space_push(cfg, skills, demos_by_skill), None, \
            time.perf_counter() - t0
    logs, field, _ = run_scenario(cfg, skills, demos_by_skill)
    wall = time.perf_counter() - t0
    out = {k: logs[k] for k in set(RUN_KEYS) | {"grasping"}}
    return kind, cfg.weighting, out, field, wall


def _simulate_all(cfgs, per_scheme, demos_by_skill, out, progress, jobs):
    """Run one scenario per scheme, and the free-space push per scheme, in parallel; write
    each run file as it ends."""
    results, fields, walls, pushes = {}, {}, {}, {}
    jobs_args = [(kind, c, per_scheme[c.weighting], demos_by_skill)
                 for kind in ("scenario", "push") for c in cfgs]
    bar = progress_bar(len(cfgs), "simulating", "run")
    with process_pool(jobs) as pool:
        for kind, w, logs, field, wall in pool.map(_run_job, jobs_args):
            if kind == "push":
                pushes[w] = logs
                continue
            results[w], fields[w], walls[w] = logs, field, wall
            cfg = next(c for c in cfgs if c.weighting == w)
            write_run(out, cfg, logs)
            bar.update()
            progress(f"  {w}: simulated in {wall:.1f} s wall ({cfg.duration / wall:.2f}x real time)")
    bar.close()
    return results, fields, walls, pushes


def main_demo(out: Path, jobs: int = 2, quick: bool = False, html: bool = False,
              tank: bool = True, max_speed=None, summary=None) -> int:
    """``drake-flowfield demo --out DIR [--html] [--no-tank] [--max-speed V]``: everything,
    for every scheme. ``summary`` (a dict), if given, is filled with what
    ``summary.json`` holds (for the results page, :mod:`drake_flowfield.results`)."""
    from drake_flowfield.robot.diagram import MakeArmDiagram, write_graphviz
    from drake_flowfield.robot.systems import GraspSegment

    progress = Progress()
    base = demo_scenario("independent", quick, tank, max_speed)
    demos_by_skill, per_scheme = teach_and_learn(base, out, progress, jobs)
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
    results, fields, walls, pushes = _simulate_all(cfgs, per_scheme, demos_by_skill, out,
                                                   progress, jobs)
    summary = {} if summary is None else summary
    summary.update({c.weighting: {**M.scenario_metrics(c, results[c.weighting], demos_by_skill),
                                  **M.with_units(pushes[c.weighting])} for c in cfgs})
    summary["_ratios"] = M.ratios(summary)
    summary["_info"] = {"wall_time_s": walls, "energy_tank": bool(tank),
                        "max_speed_m_per_s": base.max_speed,
                        "demonstrations": {k: len(v) for k, v in demos_by_skill.items()}}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    progress("figures")
    _demo_figures(out, base, fields, results, demos_by_skill)
    # The diagram, for the docs.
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


def _fields_2d():
    """Fig. 2's fields: A and B side by side in the handwriting's own plane, every scheme."""
    a, b = load_letter("A"), load_letter("B")
    db = [d + [20.0, 0.0] for d in b.demos]
    fields = {}
    for w in WEIGHTINGS:
        fa = FlowField(8, weighting=w).fit(*demonstrations_to_xy(a.demos, dt=a.dt))
        fb = FlowField(8, weighting=w).fit(*demonstrations_to_xy(db, dt=b.dt))
        fields[w] = FlowField.union([fa, fb], names=["A", "B"])
    return fields, a.demos + db


def _demo_figures(out, cfg, fields, results, demos_by_skill, shown="gated"):
    """Fig. 2 to 5 of the demo in ``out``; fig. 3 and 5 show the run under ``shown``."""
    from drake_flowfield.experiments import figures
    from drake_flowfield.experiments.run_figures import phases, release_points, run_title

    fields_2d, demos_2d = _fields_2d()
    figures.plot_fields_2d(fields_2d, demos_2d, out / "fig2_fields_2d.png",
                           title="The handwritten letters A and B (package data, 2-D), "
                                 "K = 8 Gaussians per letter (the paper's fit), pooled")
    r = results[shown]
    title = run_title(cfg, shown)
    figures.plot_skills(fields[shown], demos_by_skill, out / "fig3_skills_weights.png",
                        t=r["t"], weights=r["weights"], phases=phases(cfg), title=title)
    schemes = [w for w in ("gmm", "independent", "gated") if w in results]
    figures.plot_tip_paths({w: results[w]["p_WT"] for w in schemes}, demos_by_skill,
                           out / "fig4_tip_paths.png",
                           release_points={w: release_points(cfg, results[w]) for w in schemes},
                           title=f"{cfg.name}: skills {', '.join(s.name for s in cfg.skills)}, "
                                 f"on the {cfg.arm.label()}, under each scheme")
    a_act = M.actual_acceleration(r["t"], r["v_WT"])
    figures.plot_tracking(r["t"], r["v_WT_desired"], r["v_WT"], r["a_WT_desired"], a_act,
                          out / "fig5_tracking.png", phases=phases(cfg), title=title)

"""Your own skill on your own arm, in a diagram you compose (headless)
===================================================================

1. Demonstrations: a file in the documented format (``.npz`` or ``.csv``, see
   ``drake_flowfield.load_demonstrations``), or, without one, five noisy
   three-quarter circles of 6 cm radius in a vertical plane in front of the
   arm's drawing tip position, written to ``OUT/demos_circle.npz`` as a user
   would record them.
2. Learning: ``drake_flowfield.learn_from_demonstrations``, the function
   ``drake-flowfield learn`` runs (its checks, the smoothing chosen from the
   data, its defaults), saved as JSON; the arm starts at the skill's own
   start, pen level (``PenLevelIK``).
3. The diagram, composed by hand from the package's building blocks: a
   discrete MultibodyPlant of any arm model with a named tip frame, the tip
   state, ``FlowFieldSource``, ``ImpedanceController``, a scripted hand
   (``HumanForceScript``) that pulls the tip 25 cm away midway and releases
   it, and ``VectorLogSink`` loggers.
4. Headless simulation and a few numbers: tracking error while the skill
   runs, and how far the arm moves after it is released outside the region.

Run::

    python examples/own_skill.py --out out_own                     # the WAM
    python examples/own_skill.py --out out_own --arm arm7          # another arm
    python examples/own_skill.py --out out_own --demos my_demos.csv --weighting independent
    python examples/own_skill.py --out out_own --model my_arm.urdf --tip-frame tool0 \
        --q0 0,0.5,0,1.2,0,0.6,0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_flowfield import (InputError, learn_from_demonstrations, load_demonstrations,
                             save_demonstrations)
from drake_flowfield._validate import writable_folder
from drake_flowfield.robot.arm import (
    ARM7_DRAWING_POSTURE,
    ARM7_MODEL_URL,
    ARM7_TIP_FRAME,
    WAM_DRAWING_POSTURE,
    WAM_MODEL_URL,
    WAM_TIP_FRAME,
    AddArm,
)
from drake_flowfield.robot.builders import (
    AddFlowFieldSource,
    AddHumanForceScript,
    AddImpedanceController,
    AddTipStateSource,
)
from drake_flowfield.robot.ik import PenLevelIK
from drake_flowfield.robot.systems import GraspSegment

ARMS = {"wam": (WAM_MODEL_URL, WAM_TIP_FRAME, WAM_DRAWING_POSTURE),
        "arm7": (ARM7_MODEL_URL, ARM7_TIP_FRAME, ARM7_DRAWING_POSTURE)}


def circle_demonstrations(center_W, n=5, radius=0.06, period=4.0, dt=0.01, seed=0,
                          sweep=0.75):
    """Five noisy arcs (T, 3) [m] of ``sweep`` of a circle (a skill with an end) in the
    world's y-z plane around ``center_W``, one circle per ``period`` [s]."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, sweep * period, dt)
    demos = []
    for _ in range(n):
        r = radius * (1.0 + 0.05 * rng.normal())
        phase = 2.0 * np.pi * t / period + 0.05 * rng.normal()
        p = np.column_stack([np.zeros_like(t), r * np.cos(phase), r * np.sin(phase)])
        demos.append(center_W + p + 0.001 * rng.normal(size=p.shape))
    return demos, dt


def initial_tip(model, tip_frame, q0=None):
    """(q0 (nq,) [rad], p_WT (3,) [m]): the posture (default zeros) and its tip position.

    Raises InputError for a tip frame the model does not have or a q0 of the
    wrong size.
    """
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    instance = AddArm(plant, model)
    plant.Finalize()
    nq = plant.num_positions(instance)
    if not plant.HasFrameNamed(tip_frame, instance):
        raise InputError(f"--tip-frame: the model has no frame named {tip_frame!r}")
    q0 = np.zeros(nq) if q0 is None else np.asarray(q0, float)
    if q0.shape != (nq,) or not np.all(np.isfinite(q0)):
        raise InputError(f"--q0: the model has {nq} joints; give {nq} finite angles, "
                         f"got {q0.size} values")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, instance, q0)
    return q0, plant.GetFrameByName(tip_frame, instance).CalcPoseInWorld(ctx).translation()


def build(model, tip_frame, q0, field, grasp_start, grasp_end, away_W, time_step=1e-3):
    """The closed-loop diagram, composed from the package's Add* helpers."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = AddArm(plant, model)
    plant.Finalize()
    plant.SetDefaultPositions(instance, q0)
    frame = plant.GetFrameByName(tip_frame, instance)
    tip = AddTipStateSource(builder, plant, frame)
    source = AddFlowFieldSource(builder, field, tip, period=0.01)
    AddImpedanceController(builder, plant, instance, frame, desired=source)
    hand = AddHumanForceScript(
        builder, plant, [GraspSegment(grasp_start, grasp_end, away_W[None, :],
                                      times=[grasp_start + 0.7 * (grasp_end - grasp_start)],
                                      K_h=500.0, D_h=30.0, from_tip=True)], frame)
    logs = {name: LogVectorOutput(port, builder, 0.01) for name, port in (
        ("p_WT", tip.GetOutputPort("p_WT")),
        ("p_WT_desired", source.GetOutputPort("p_WT_desired")),
        ("weights", source.GetOutputPort("weights")),
        ("f_human", hand.GetOutputPort("f_human_W")))}
    return builder.Build(), plant, frame, logs


class _OneLineErrors(argparse.ArgumentParser):
    """User errors as one line ``<prog>: error: ...`` and exit status 2 (no usage block)."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> dict:
    p = _OneLineErrors(description=(__doc__ or "").partition("\n")[0])
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    p.add_argument("--arm", type=str.lower, choices=sorted(ARMS), default="wam")
    p.add_argument("--model", help="any arm model file (URDF/SDFormat); overrides --arm")
    p.add_argument("--tip-frame", help="the model's tip frame (with --model)")
    p.add_argument("--q0", help="initial posture, comma-separated [rad] (with --model)")
    p.add_argument("--demos", type=Path, help="your demonstrations (.npz or .csv), 3-D [m]")
    p.add_argument("--weighting", default="gated", type=str.lower,
                   choices=["independent", "gmm", "gated"])
    p.add_argument("--duration", type=float, default=12.0, help="simulated time [s]")
    args = p.parse_args(argv)
    try:
        writable_folder(args.out)
    except InputError as err:
        p.error(str(err))
    if not args.duration > 4.0:
        p.error("--duration: needs more than 4 s (the hand grasps the tip 2 s before half-time)")
    model, tip_frame, q0 = ARMS[args.arm]
    if args.model:
        if not args.tip_frame:
            p.error("--model needs --tip-frame")
        model, tip_frame = args.model, args.tip_frame
        try:
            q0 = np.array([float(x) for x in args.q0.split(",")]) if args.q0 else None
        except ValueError:
            p.error(f"--q0: expected comma-separated numbers [rad], got {args.q0!r}")
    elif args.tip_frame or args.q0:
        p.error("--tip-frame and --q0 go with --model")
    try:
        q0, p0 = initial_tip(model, tip_frame, q0)
    except (ValueError, FileNotFoundError) as err:   # the model file, frame or posture
        p.error(str(err))
    demos = times = None
    if args.demos:
        try:
            demos, times = load_demonstrations(args.demos)
        except (InputError, FileNotFoundError) as err:
            p.error(f"--demos: {err}")
        if any(np.shape(d)[1] != 3 for d in demos):
            p.error("--demos: the arm's tip moves in 3-D: each demonstration must be (T, 3) [m]")
    args.out.mkdir(parents=True, exist_ok=True)
    if demos is None:   # circles through the initial tip position, as a user would have recorded them
        demos, dt = circle_demonstrations(p0 - np.array([0.0, 0.06, 0.0]))
        save_demonstrations(args.out / "demos_circle.npz", demos, dt=dt)
        demos, times = load_demonstrations(args.out / "demos_circle.npz")
    try:
        learned = learn_from_demonstrations(demos, times, weighting=args.weighting,
                                            name="own")
    except InputError as err:
        p.error(f"--demos: {err}")
    field, X = learned.field, learned.X
    field.save(args.out / f"skill_{args.weighting}.json")
    print("\n".join(learned.report()))
    try:                # the arm starts at the skill's own start, pen level
        q0 = PenLevelIK(field.start_points_[0], model, tip_frame, q_guess=q0)
    except InputError as err:
        raise SystemExit(f"the arm does not reach the skill's start "
                         f"{np.round(field.start_points_[0], 3).tolist()} m with the pen "
                         f"level ({err})") from None

    half = 0.5 * args.duration
    away = X.mean(axis=0) + np.array([-0.25, 0.0, 0.1])          # towards the robot and up
    diagram, plant, frame, logs = build(model, tip_frame, q0, field, half - 2.0, half, away)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(args.duration)
    root = simulator.get_context()
    data = {k: lg.FindLog(root) for k, lg in logs.items()}
    t = data["p_WT"].sample_times()
    p, p_d = data["p_WT"].data().T, data["p_WT_desired"].data().T
    w = data["weights"].data().T.sum(axis=1)

    running = (t < half - 2.0) & (w > 0.1)
    after = t >= half
    if running.sum() < 2:
        raise SystemExit("the skill never became active from the initial posture: the "
                         "demonstrations must pass near the arm's initial tip position "
                         f"{np.round(p0, 3).tolist()} m (or give --q0)")
    tracking = float(np.sqrt(np.mean(np.sum((p[running] - p_d[running]) ** 2, axis=1))))
    moved = float(np.linalg.norm(p[after] - p[after][0], axis=1).max())
    far = float(np.min(np.linalg.norm(X - p[after][0], axis=1)))
    drawn = float(np.sum(np.linalg.norm(np.diff(p[running], axis=0), axis=1)))
    start = float(np.linalg.norm(p[0] - field.start_points_[0]))
    result = {"start_error_m": start, "tracking_rms_m": tracking, "drawn_m": drawn,
              "released_distance_m": far,
              "moved_after_release_m": moved, "K": int(field.n_components_)}
    print(f"while the skill ran: drawn {drawn * 100:.1f} cm, RMS |p - p_d| = "
          f"{tracking * 1000:.2f} mm")
    print(f"released {far * 100:.1f} cm from the demonstrations; it then moved "
          f"{moved * 1000:.2f} mm in {args.duration - half:.1f} s ({args.weighting} weights)")
    return result


if __name__ == "__main__":
    main()

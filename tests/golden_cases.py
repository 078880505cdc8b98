"""The golden runs: closed loops whose logs are kept as the cross-version regression test.

Each case is a headless closed loop of the WAM (1 ms plant, 1 ms torque loop,
10 ms field) under an explicit speed bound, from skill files kept beside the
logs (``tests/golden/``, the demo's skills as ``drake-flowfield demo`` wrote
them when the logs were recorded), so a case does not change when the
learning does. A case returns the true tip path ``p_WT`` (N, 3) [m] and the
actuation ``tau`` (N, 7) [N m] logged every 1 ms, keeping every
:data:`SUBSAMPLE`-th sample, and the time of its first grasp [s] (``inf``
without one): chaotic runs (gmm weights) are compared only up to it.

The demo's own three runs are compared from the demo's output folder
(``stop_and_switch_<weighting>.npz``, logged every 10 ms) in
``tests/test_golden.py``.

Record (only on purpose, in a commit of its own that says why)::

    python tests/golden_cases.py --record
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).resolve().parent / "golden"
#: Every how many 1 ms samples a golden log keeps.
SUBSAMPLE = 5
#: The speed bound [m/s] every case runs under (the scenarios' default), given explicitly.
MAX_SPEED = 0.25
#: The demo's runs kept (logged every 10 ms by the demo) and the keys compared.
DEMO_RUNS = ("independent", "gmm", "gated")
DEMO_KEYS = ("p_WT", "tau")


def _skill(name):
    from drake_flowfield import FlowField

    return FlowField.load(GOLDEN / f"skill_{name}.json")


def _bounded(field, max_speed=MAX_SPEED):
    from drake_flowfield.learning.safety import BoundedField

    return BoundedField(field, max_speed=max_speed) if max_speed > 0 else field


def _start(field):
    return np.mean([np.asarray(p)[0] for p in field.demonstration_paths_[0]], axis=0)


def _q0(p_WT):
    from drake_flowfield.robot.arm import WamPenIK

    return WamPenIK(np.asarray(p_WT, dtype=float))


def _kept(logs, t_grasp=np.inf):
    t = np.asarray(logs["t"]).reshape(-1)
    keep = slice(None, None, SUBSAMPLE)
    return {"t": t[keep], "p_WT": np.asarray(logs["p_WT"])[keep],
            "tau": np.asarray(logs["tau"])[keep], "t_grasp": np.array(float(t_grasp))}


def _run(field, q0, duration, segments=(), max_speed=MAX_SPEED, **kwargs):
    """The closed loop of ``field`` (bounded at ``max_speed``, given explicitly)."""
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    built = MakeArmDiagram(_bounded(field, max_speed), q0=q0, segments=list(segments),
                           log_period=1e-3, max_speed=max_speed, **kwargs)
    return simulate(built, duration)


# ------------------------------------------------------------------ cases
def push_inside_a_region():
    """A's gated skill; a 10 N push for 0.2 s along the board across the stroke at 1.5 s."""
    from drake_flowfield.robot.systems import PushSegment

    field = _skill("A_gated")
    push = PushSegment(1.5, 1.7, [0.0, 6.0, 8.0])
    return _kept(_run(field, _q0(_start(field)), 3.0, [push]))


def drag_through_a_region():
    """B's gated skill; from 2 s a firm hand (5000 N/m, 150 N s/m) takes the tip straight
    off the board at 0.1 m/s for 0.3 s (the damping released along the drag)."""
    from drake_flowfield.robot.systems import GraspSegment

    field = _skill("B_gated")
    start = _start(field)
    t0, t_pull, ramp = 2.0, 0.3, 0.05
    p0 = np.asarray(_run(field, _q0(start), t0)["p_WT"])[-1]
    times = t0 + np.concatenate([[ramp], np.linspace(2 * ramp, t_pull, 12)])
    waypoints = p0 + 0.1 * (times - t0 - 0.5 * ramp)[:, None] * np.array([-1.0, 0.0, 0.0])
    pull = GraspSegment(t0, t0 + t_pull, waypoints, times=times, K_h=5000.0, D_h=150.0,
                        interpolation="spline", from_tip=True)
    return _kept(_run(field, _q0(start), t0 + t_pull + 0.7, [pull]))


def pull_out_and_hold():
    """A's independent skill; a hand grasps the tip at 1 s, takes it 25 cm up and back by
    2 s, releases it at 2.2 s; the arm then stays where it was released (to 3.2 s)."""
    from drake_flowfield.robot.systems import GraspSegment

    field = _skill("A_independent")
    start = _start(field)
    away = start + np.array([-0.15, 0.0, 0.2])
    grasp = GraspSegment(1.0, 2.2, away[None, :], times=[2.0], K_h=500.0, D_h=30.0,
                         from_tip=True)
    return _kept(_run(field, _q0(start), 3.2, [grasp]), t_grasp=1.0)


def _faulty(measurement=None, skip_times=(), duration=2.0):
    """A's gated skill with faults between the sensors and the control (tests/fault_models)."""
    from fault_models import skipping_source_factory

    from drake_flowfield.robot.arm import R_WT_PEN_FORWARD
    from drake_flowfield.robot.diagram import (
        ArmConfig,
        ArmDiagramConfig,
        BuildArmDiagram,
        ControlConfig,
        simulate,
    )

    field = _skill("A_gated")
    control = ControlConfig(controller=dict(R_WT_desired=R_WT_PEN_FORWARD), max_speed=MAX_SPEED)
    config = ArmDiagramConfig(arm=ArmConfig(q0=_q0(_start(field))), control=control,
                              log_period=1e-3)
    built = BuildArmDiagram(config, _bounded(field), measurement=measurement,
                            source_factory=skipping_source_factory(skip_times))
    return _kept(simulate(built, duration))


def nan_measurement():
    """The measured state NaN for the one torque step at 1 s."""
    from fault_models import faulty_sensors

    return _faulty(faulty_sensors(t_nan=(0.9995, 1.0005)))


def skipped_updates():
    """One field update skipped at 0.5 s, five in a row from 1.0 s (one 50 ms late)."""
    return _faulty(skip_times=[0.5] + [1.0 + 0.01 * k for k in range(5)])


def unbounded_gmm_pull():
    """The letters' pooled gmm field, no speed bound, the default energy tank: a hand
    grasps the tip mid-A at 0.2 s and takes it 25 cm away by 2.2 s (chaotic after the
    grasp: compared up to it)."""
    from drake_flowfield.experiments.letters import letter_paths, letters_field
    from drake_flowfield.experiments.runs import away_point, path_point
    from drake_flowfield.robot.systems import GraspSegment

    letters = [letter_paths(n, 5, 0.16, lift_height=0.03, min_down=0.0)[0] for n in "AB"]
    field, _ = letters_field(weighting="gmm")
    p_mid = path_point(letters[0], 0.5)
    away = away_point({"A": letters[0], "B": letters[1]}, 0.25)
    grasp = GraspSegment(0.2, 2.5, np.array([away]), times=[2.2], K_h=500.0, D_h=30.0,
                         from_tip=True)
    return _kept(_run(field, _q0(p_mid), 2.5, [grasp], max_speed=0.0), t_grasp=0.2)


CASES = {f.__name__: f for f in (push_inside_a_region, drag_through_a_region,
                                 pull_out_and_hold, nan_measurement, skipped_updates,
                                 unbounded_gmm_pull)}


def demo_run(folder, weighting):
    """The demo's run of ``weighting`` from its output folder, the keys kept."""
    with np.load(Path(folder) / f"stop_and_switch_{weighting}.npz", allow_pickle=False) as z:
        out = {key: z[key].copy() for key in ("t", *DEMO_KEYS)}
        out["t"] = out["t"].reshape(-1)
        grasping = z["f_human"]
    # The first grasp: the first sample where the hand pulls.
    touched = np.nonzero(np.linalg.norm(grasping, axis=1) > 0)[0]
    out["t_grasp"] = np.array(out["t"][touched[0]] if touched.size else np.inf)
    return out


def _record(demo_folder=None):
    """Run every case (and read the demo's runs from ``demo_folder``) and store the logs."""
    GOLDEN.mkdir(exist_ok=True)
    for name, case in CASES.items():
        np.savez_compressed(GOLDEN / f"{name}.npz", **case())
        print("recorded", name)
    if demo_folder is not None:
        for weighting in DEMO_RUNS:
            np.savez_compressed(GOLDEN / f"demo_{weighting}.npz",
                                **demo_run(demo_folder, weighting))
            print("recorded demo", weighting)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    if "--record" not in sys.argv:
        sys.exit("usage: python tests/golden_cases.py --record [--demo DEMO_FOLDER]")
    demo = sys.argv[sys.argv.index("--demo") + 1] if "--demo" in sys.argv else None
    _record(demo)

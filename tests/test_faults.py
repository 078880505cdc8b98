"""Faults survived: headless closed-loop scenarios of the WAM drawing letter A, with numbers.

Every case simulates the WAM (1 ms discrete plant, 1 ms impedance loop, 10 ms
FlowFieldSource) following letter A learned on the board (3-D pen paths, K = 9,
``min_std = 0.01`` m) and wrapped in a :class:`~drake_flowfield.learning.safety.BoundedField`
(0.25 m/s, 2 m/s^2). In every case:

- every torque is finite and within the actuators' effort limits;
- after the fault, within 2 s, the tip either comes to rest (true tip speed
  below 1 mm/s, and staying there) outside every task region (weights zero),
  or resumes its task inside the region (back within 1 cm of the unfaulted
  drawing and staying there).

Every variant is built through :func:`~drake_flowfield.robot.diagram.BuildArmDiagram`:
the sensor faults as its measurement model (between the plant's state and
what the controller and the field read), the skipped updates by its source
factory. The peak true tip speed and the peak torques are printed
(``pytest -s``). Python LeafSystems are not freed in Drake 1.51, so the file
builds few diagrams (eight) and keeps each simulation short.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

import drake_flowfield as dff
from drake_flowfield.robot.arm import R_WT_PEN_FORWARD, WAM_BOARD, SolveTipIK, arm_limits
from drake_flowfield.robot.diagram import (
    ArmConfig,
    ArmDiagramConfig,
    BuildArmDiagram,
    ControlConfig,
    MakeArmDiagram,
    read_logs,
    simulate,
)
from drake_flowfield.learning.safety import BoundedField
from drake_flowfield.data.strokes import BoardFrame, letter_to_board
from drake_flowfield.robot.systems import PushSegment
from fault_models import faulty_sensors, skipping_source_factory

LOG_PERIOD = 0.002          # [s]
REST_SPEED = 1e-3           # [m/s]
RECOVERY_TIME = 2.0         # [s]
REJOIN_DISTANCE = 0.01      # [m]
NOISE_STD_Q = 1e-4          # [rad], white, resampled every 1 ms
NOISE_STD_V = 1e-2          # [rad/s], white, resampled every 1 ms
CONTROLLER = dict(R_WT_desired=R_WT_PEN_FORWARD)


# ------------------------------------------------------------------ skill
@functools.lru_cache(maxsize=None)
def letter_paths():
    letter = dff.load_letter("A")
    board = BoardFrame(origin_W=np.array([WAM_BOARD.drawing_x, *WAM_BOARD.center[1:]]))
    # The pen-lift geometry these fault cases were measured on (lifts where the
    # path comes back within 2 cm of a part more than 6 cm before it).
    return letter_to_board(letter.demos, board, height=0.19, min_separation=0.06,
                           layered=False), letter.dt


@functools.lru_cache(maxsize=None)
def skill(weighting):
    """Letter A on the board, bounded: a BoundedField of a 3-D FlowField [m, m/s]."""
    paths, dt = letter_paths()
    X, Xdot = dff.demonstrations_to_xy(paths, dt=dt)
    return BoundedField(dff.FlowField(9, weighting, min_std=0.01).fit(X, Xdot))


@functools.lru_cache(maxsize=None)
def posture(p_WT):
    """Joint positions (7,) [rad] with the pen tip at p_WT [m], pen along +x."""
    probe = MakeArmDiagram(None, with_board=False)
    ctx = probe.plant.CreateDefaultContext()
    q = SolveTipIK(probe.plant, ctx, probe.tip_frame, np.array(p_WT), R_WT_PEN_FORWARD,
                   q_guess=probe.q0)
    probe.plant.SetPositions(ctx, probe.instance, q)
    J = probe.plant.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, probe.tip_frame, np.zeros(3),
        probe.plant.world_frame(), probe.plant.world_frame())
    limits = arm_limits(probe.plant, probe.instance)
    return q, J, limits


def start_point():
    paths, _ = letter_paths()
    return tuple(np.mean([p[0] for p in paths], axis=0))


def build_faulty(field, q0, *, std_q=0.0, std_v=0.0, t_nan=None, skip_times=()):
    """The closed loop of MakeArmDiagram with faults between the sensors and the control."""
    config = ArmDiagramConfig(arm=ArmConfig(q0=q0), control=ControlConfig(controller=CONTROLLER),
                              log_period=LOG_PERIOD)

    source_factory = skipping_source_factory(skip_times)
    return BuildArmDiagram(config, field, measurement=faulty_sensors(std_q=std_q, std_v=std_v,
                                                                     t_nan=t_nan),
                           source_factory=source_factory)


def run_faulty(built, duration):
    """The logs of ``duration`` s from ``built.q0`` at rest, and the final root context.

    The diagram is composed into an outer one that logs the torque loop's
    signals at 1 ms from its exported outputs (every controller fault step
    shows); the rest are its own logs, every ``LOG_PERIOD``.
    """
    builder = DiagramBuilder()
    arm = builder.AddSystem(built.diagram)
    every_step = {key: LogVectorOutput(arm.GetOutputPort(port), builder, 1e-3)
                  for key, port in (("tau", "controller.actuation"), ("fault", "controller.fault"),
                                    ("source_fault", "source.fault"))}
    outer = builder.Build()
    context = outer.CreateDefaultContext()
    built.plant.SetPositions(built.plant.GetMyMutableContextFromRoot(context), built.instance,
                             built.q0)
    simulator = Simulator(outer, context)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    out = read_logs(built, context)
    for key, logger in every_step.items():
        out[key] = logger.FindLog(context).data().T.copy()
    return out, context


# ---------------------------------------------------------------- checks
@functools.lru_cache(maxsize=None)
def reference():
    """The unfaulted drawing of the gated skill (true tip path (N, 3) [m])."""
    q0, _, _ = posture(start_point())
    built = MakeArmDiagram(skill("gated"), q0=q0, controller=CONTROLLER, log_period=LOG_PERIOD)
    return simulate(built, 4.0)


def check_torques(r, limits, label):
    """Finite and within the effort limits; returns the peak |tau| (7,) [N m]."""
    tau = r["tau"]
    assert np.all(np.isfinite(tau)), f"{label}: non-finite torque"
    peak = np.abs(tau).max(axis=0)
    assert np.all(peak <= limits.effort * (1 + 1e-12)), f"{label}: torque beyond the limits"
    return peak


def outcome(r, t_fault_end, ref_path, label, limits):
    """Classify the end of a fault: 'rest' outside the regions or 'resumed' on the task."""
    t = r["t"]
    speed = np.linalg.norm(r["v_WT"], axis=1)
    w = r["weights"].sum(axis=1)
    dist = np.min(np.linalg.norm(r["p_WT"][:, None, :] - ref_path[None, ::4, :], axis=2),
                  axis=1)
    after = t >= t_fault_end
    assert t[-1] >= t_fault_end + RECOVERY_TIME + 0.3, "simulate long enough to see the end"
    peak_tau = check_torques(r, limits, label)

    def settled(mask):
        """First time after the fault from which mask holds to the end (or None)."""
        bad = np.nonzero(after & ~mask)[0]
        i = bad[-1] + 1 if bad.size else np.argmax(after)
        return t[i] if i < len(t) else None

    t_rest = settled((speed < REST_SPEED) & (w < 1e-6))
    t_rejoin = settled((dist < REJOIN_DISTANCE) & (w > 0.5))
    print(f"{label}: peak tip speed {speed.max():.3f} m/s (after the fault "
          f"{speed[after].max():.3f}); peak |tau| {np.round(peak_tau, 2)} N m "
          f"(ratio to limit max {np.max(peak_tau / limits.effort):.3f}); max distance from "
          f"the unfaulted drawing {dist.max() * 1e3:.1f} mm; final weight sum {w[-1]:.3g}; "
          + (f"at rest outside the regions {t_rest - t_fault_end:.3f} s after the fault"
             if t_rest is not None else "not at rest")
          + ("" if t_rejoin is None else
             f"; back on the drawing {t_rejoin - t_fault_end:.3f} s after the fault"))
    if t_rest is not None and t_rest <= t_fault_end + RECOVERY_TIME:
        kind = "rest"
    elif t_rejoin is not None and t_rejoin <= t_fault_end + RECOVERY_TIME:
        kind = "resumed"
    else:
        kind = None
    return kind, speed, dist


# ----------------------------------------------------------------- cases
def test_reference_drawing_is_fault_free():
    r = reference()
    _, _, limits = posture(start_point())
    speed = np.linalg.norm(r["v_WT"], axis=1)
    peak = check_torques(r, limits, "reference")
    print(f"reference: peak tip speed {speed.max():.3f} m/s, peak |tau| {np.round(peak, 2)} N m")
    assert r["fault"].max() == 0 and r["source_fault"].max() == 0
    assert speed.max() <= 0.25 + 0.02                  # the bound, plus tracking error
    # It draws the letter: the pen covers the letter's width on the board.
    assert np.ptp(r["p_WT"][:, 1]) > 0.15


@pytest.mark.parametrize("weighting", ["gated", "independent"])
def test_impulsive_push_150N_50ms_while_drawing(weighting):
    q0, _, limits = posture(start_point())
    t0, t1 = 0.5, 0.55
    push = PushSegment(t0, t1, np.array([0.0, 0.0, -150.0]))   # down the board, across the stroke
    built = MakeArmDiagram(skill(weighting), q0=q0, controller=CONTROLLER, segments=[push],
                           log_period=LOG_PERIOD)
    r = simulate(built, t1 + RECOVERY_TIME + 0.5)
    kind, speed, dist = outcome(r, t1, reference()["p_WT"], f"push 150 N 50 ms ({weighting})",
                                limits)
    impulse = np.sum(r["f_human"][:, 2]) * LOG_PERIOD
    assert abs(impulse + 7.5) < 0.2                          # 150 N x 50 ms was applied
    assert dist.max() > 0.01                                 # and it did push the tip away
    assert kind in ("rest", "resumed"), "neither at rest outside nor back on the task in 2 s"


def test_release_at_half_a_metre_per_second_outside_every_region():
    f = skill("independent")
    p0 = (0.82, 0.0, 0.20)
    assert np.min(f.mahalanobis(np.array(p0))) > 10.0
    q0, J, limits = posture(p0)
    V = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 0.0])            # tip at 0.5 m/s along +y
    v0 = np.linalg.pinv(J) @ V
    built = MakeArmDiagram(f, q0=q0, controller=CONTROLLER, log_period=LOG_PERIOD,
                           max_speed=0.0)
    r = simulate(built, RECOVERY_TIME + 0.5, v0=v0)
    speed0 = np.linalg.norm(r["v_WT"][0])
    assert abs(speed0 - 0.5) < 1e-6
    kind, speed, _ = outcome(r, 0.0, reference()["p_WT"], "release at 0.5 m/s outside", limits)
    assert kind == "rest"
    travel = np.linalg.norm(r["p_WT"][-1] - r["p_WT"][0])
    t_rest = r["t"][np.nonzero(speed >= REST_SPEED)[0][-1] + 1]
    print(f"release: travel {travel * 1e3:.1f} mm before rest; speed < 1 mm/s after "
          f"{t_rest:.3f} s; max weight sum {r['weights'].sum(axis=1).max():.2e}")
    assert travel < 0.05
    assert r["weights"].sum(axis=1).max() < 1e-6


def test_push_that_drives_a_joint_into_its_limit():
    q0, _, limits = posture(start_point())
    t0, t1 = 0.5, 1.3
    push = PushSegment(t0, t1, np.array([-60.0, 0.0, 0.0]), ramp=0.05)  # pulls the pen off the board
    built = MakeArmDiagram(skill("gated"), q0=q0, controller=CONTROLLER, segments=[push],
                           log_period=LOG_PERIOD)
    r = simulate(built, t1 + RECOVERY_TIME + 0.5)
    margin = np.minimum(r["q"] - limits.q_lower, limits.q_upper - r["q"])
    j = int(np.argmin(margin.min(axis=0)))
    print(f"joint-limit push: joint {limits.joint_names[j]} came within "
          f"{margin[:, j].min() * 1e3:.2f} mrad of its limit "
          f"[{limits.q_lower[j]:.2f}, {limits.q_upper[j]:.2f}] rad")
    assert margin[:, j].min() < 0.01                 # the joint reached its limit
    kind, speed, dist = outcome(r, t1, reference()["p_WT"], "joint-limit push", limits)
    assert kind == "rest"


def test_sensor_noise_throughout_a_drawing():
    q0, _, limits = posture(start_point())
    built = build_faulty(skill("gated"), q0, std_q=NOISE_STD_Q, std_v=NOISE_STD_V)
    r, _ = run_faulty(built, 3.0)
    ref = reference()
    # The noise lasts throughout: the task must go on, close to the noise-free drawing,
    # and end on it (the tip finishes the letter, inside the region).
    kind, speed, dist = outcome(r, 0.5, ref["p_WT"], f"sensor noise (q {NOISE_STD_Q:g} rad, "
                                f"v {NOISE_STD_V:g} rad/s)", limits)
    n = len(r["t"])
    same_time = np.linalg.norm(r["p_WT"] - ref["p_WT"][:n], axis=1)
    print(f"sensor noise: distance from the noise-free drawing: max {dist.max() * 1e3:.2f} mm, "
          f"median {np.median(dist) * 1e3:.2f} mm, final {dist[-1] * 1e3:.2f} mm; "
          f"final tip {same_time[-1] * 1e3:.1f} mm from the noise-free tip at the same time")
    assert kind == "resumed"
    assert dist.max() < 0.02 and np.median(dist) < 0.002
    assert r["weights"].sum(axis=1).min() > 0.5        # never left the region
    assert r["fault"].max() == 0 and r["source_fault"].max() == 0


def test_skipped_and_late_flow_field_updates():
    q0, _, limits = posture(start_point())
    skip = [0.5] + [1.0 + 0.01 * k for k in range(5)]       # one skipped; one 50 ms late
    built = build_faulty(skill("gated"), q0, skip_times=skip)
    r, context = run_faulty(built, 1.05 + RECOVERY_TIME + 0.35)
    assert built.systems["source"].sampler.skipped(context) == len(skip)
    kind, speed, dist = outcome(r, 1.05, reference()["p_WT"],
                                "skipped (t = 0.5 s) and 50 ms late (t = 1.0 s) updates", limits)
    assert kind == "resumed"
    assert dist.max() < 0.02


def test_nan_in_the_measured_state_for_one_step():
    q0, _, limits = posture(start_point())
    built = build_faulty(skill("gated"), q0, t_nan=(0.9995, 1.0005))
    r, _ = run_faulty(built, 1.0 + RECOVERY_TIME + 0.35)
    n_ctrl = int(r["fault"].sum())
    n_src = int(np.sum(np.diff(np.concatenate([[0.0], r["source_fault"][:, 0]])) > 0))
    print(f"NaN for one step: controller fault steps {n_ctrl}, source fault periods {n_src}")
    assert n_ctrl == 1 and n_src == 1
    kind, speed, dist = outcome(r, 1.001, reference()["p_WT"], "NaN in the measured state",
                                limits)
    assert kind == "resumed"
    assert dist.max() < 0.01

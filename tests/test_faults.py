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

The peak true tip speed and the peak torques are printed (``pytest -s``).
Python LeafSystems are not freed in Drake 1.51, so the file builds few
diagrams (eight) and keeps each simulation short.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

import drake_flowfield as dff
from drake_flowfield.robot.arm import (
    R_WT_PEN_FORWARD,
    WAM_BOARD,
    WAM_MODEL_URL,
    WAM_TIP_FRAME,
    AddArm,
    AddWritingBoard,
    SolveTipIK,
    arm_limits,
)
from drake_flowfield.robot.diagram import MakeArmDiagram, simulate
from drake_flowfield.learning.safety import BoundedField
from drake_flowfield.data.strokes import BoardFrame, letter_to_board
from drake_flowfield.robot.systems import FlowFieldSource, ImpedanceController, PushSegment, TipStateSource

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


# --------------------------------------------------------- fault injection
class StateFaultInjector(LeafSystem):
    """Measured state = true state + sampled Gaussian noise, or NaN in a time window.

    Input ``state`` (14,) [q; v] of the plant; output ``measured_state`` (14,).
    The noise ``N(0, std_q)`` on q [rad] and ``N(0, std_v)`` on v [rad/s] is
    drawn every ``period`` [s] from a seeded generator and held between draws.
    During ``[t_nan[0], t_nan[1])`` every output entry is NaN.
    """

    def __init__(self, nq, nv, *, std_q=0.0, std_v=0.0, period=1e-3, t_nan=None, seed=0):
        super().__init__()
        self._n = nq + nv
        self._std = np.concatenate([np.full(nq, std_q), np.full(nv, std_v)])
        self._rng = np.random.default_rng(seed)
        self._t_nan = t_nan
        self._in = self.DeclareVectorInputPort("state", self._n)
        self._noise = self.DeclareDiscreteState(self._n)
        if np.any(self._std > 0):
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self.UpdateNoise)
        self.DeclareVectorOutputPort("measured_state", self._n, self.CalcMeasured)

    def UpdateNoise(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._noise).SetFromVector(
            self._std * self._rng.standard_normal(self._n))

    def CalcMeasured(self, context, output: BasicVector):
        t = context.get_time()
        if self._t_nan is not None and self._t_nan[0] <= t < self._t_nan[1]:
            output.SetFromVector(np.full(self._n, np.nan))
            return
        x = self._in.Eval(context)
        output.SetFromVector(x + context.get_discrete_state(self._noise).get_value())


class TipFaultInjector(LeafSystem):
    """p_WT, v_WT (3,) each passed through, NaN during ``[t_nan[0], t_nan[1])``.

    Sits between the tip state and the FlowFieldSource: TipStateSource itself
    cannot take a non-finite plant state (Drake's SetPositionsAndVelocities
    aborts on it), so a NaN reading of the encoders is presented to the
    source as a NaN tip measurement.
    """

    def __init__(self, t_nan=None):
        super().__init__()
        self._t_nan = t_nan
        self._p_in = self.DeclareVectorInputPort("p_WT", 3)
        self._v_in = self.DeclareVectorInputPort("v_WT", 3)
        self.DeclareVectorOutputPort("p_WT_measured", 3, self.CalcPosition)
        self.DeclareVectorOutputPort("v_WT_measured", 3, self.CalcVelocity)

    def _Faulty(self, context):
        t = context.get_time()
        return self._t_nan is not None and self._t_nan[0] <= t < self._t_nan[1]

    def CalcPosition(self, context, output: BasicVector):
        output.SetFromVector(np.full(3, np.nan) if self._Faulty(context)
                             else self._p_in.Eval(context))

    def CalcVelocity(self, context, output: BasicVector):
        output.SetFromVector(np.full(3, np.nan) if self._Faulty(context)
                             else self._v_in.Eval(context))


class SkippingFlowFieldSource(FlowFieldSource):
    """A FlowFieldSource whose updates at the given times do not happen (state kept)."""

    def __init__(self, field, period, skip_times):
        super().__init__(field, period)
        self._skip_times = np.asarray(skip_times, dtype=float)
        self.skipped = []

    def _Update(self, context, discrete_state):
        t = context.get_time()
        if self._skip_times.size and np.min(np.abs(self._skip_times - t)) < 1e-7:
            self.skipped.append(t)
            old = context.get_discrete_state(self._state_index).get_value()
            discrete_state.get_mutable_vector(self._state_index).SetFromVector(old)
            return
        super()._Update(context, discrete_state)


def build_faulty(field, q0, *, std_q=0.0, std_v=0.0, t_nan=None, skip_times=()):
    """The closed loop of MakeArmDiagram with faults between the sensors and the control.

    plant state -> noise -> TipStateSource -> NaN window -> FlowFieldSource;
    plant state -> noise, NaN window -> ImpedanceController. A second
    TipStateSource on the true state is logged.
    """
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    instance = AddArm(plant, WAM_MODEL_URL)
    AddWritingBoard(plant, WAM_BOARD)
    plant.Finalize()
    plant.SetDefaultPositions(instance, q0)
    frame = plant.GetFrameByName(WAM_TIP_FRAME, instance)
    nq, nv = plant.num_positions(), plant.num_velocities()
    noisy = builder.AddSystem(StateFaultInjector(nq, nv, std_q=std_q, std_v=std_v))
    builder.Connect(plant.get_state_output_port(), noisy.get_input_port(0))
    nan = builder.AddSystem(StateFaultInjector(nq, nv, t_nan=t_nan))
    builder.Connect(noisy.GetOutputPort("measured_state"), nan.get_input_port(0))
    measured = nan.GetOutputPort("measured_state")
    tip_meas = builder.AddSystem(TipStateSource(plant, frame))
    builder.Connect(noisy.GetOutputPort("measured_state"), tip_meas.get_input_port(0))
    tip_nan = builder.AddSystem(TipFaultInjector(t_nan))
    builder.Connect(tip_meas.GetOutputPort("p_WT"), tip_nan.GetInputPort("p_WT"))
    builder.Connect(tip_meas.GetOutputPort("v_WT"), tip_nan.GetInputPort("v_WT"))
    source = builder.AddSystem(SkippingFlowFieldSource(field, 0.01, skip_times))
    builder.Connect(tip_nan.GetOutputPort("p_WT_measured"), source.GetInputPort("p_WT"))
    builder.Connect(tip_nan.GetOutputPort("v_WT_measured"), source.GetInputPort("v_WT"))
    ctrl = builder.AddSystem(ImpedanceController(plant, instance, frame, **CONTROLLER))
    builder.Connect(measured, ctrl.GetInputPort("state"))
    builder.Connect(ctrl.GetOutputPort("tau"), plant.get_actuation_input_port(instance))
    for name in ("p_WT_desired", "v_WT_desired", "a_WT_desired"):
        builder.Connect(source.GetOutputPort(name), ctrl.GetInputPort(name))
    tip_true = builder.AddSystem(TipStateSource(plant, frame))
    builder.Connect(plant.get_state_output_port(), tip_true.get_input_port(0))
    loggers = {
        "p_WT": LogVectorOutput(tip_true.GetOutputPort("p_WT"), builder, LOG_PERIOD),
        "v_WT": LogVectorOutput(tip_true.GetOutputPort("v_WT"), builder, LOG_PERIOD),
        "tau": LogVectorOutput(ctrl.GetOutputPort("tau"), builder, 1e-3),
        "fault": LogVectorOutput(ctrl.GetOutputPort("fault"), builder, 1e-3),
        "weights": LogVectorOutput(source.GetOutputPort("weights"), builder, LOG_PERIOD),
        "source_fault": LogVectorOutput(source.GetOutputPort("fault"), builder, 1e-3),
        "x": LogVectorOutput(plant.get_state_output_port(), builder, LOG_PERIOD),
    }
    diagram = builder.Build()
    return diagram, plant, instance, ctrl, source, loggers


def run_faulty(built, duration, q0):
    diagram, plant, instance, ctrl, source, loggers = built
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), instance, q0)
    sim.Initialize()
    sim.AdvanceTo(duration)
    out = {}
    for name, logger in loggers.items():
        log = logger.FindLog(ctx)
        out[name] = log.data().T.copy()
        out["t_" + name] = log.sample_times().copy()
    out["t"] = out["t_p_WT"]
    out["q"] = out["x"][:, :plant.num_positions()]
    return out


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
    built = MakeArmDiagram(f, q0=q0, controller=CONTROLLER, log_period=LOG_PERIOD)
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
    r = run_faulty(built, 3.0, q0)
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
    r = run_faulty(built, 1.05 + RECOVERY_TIME + 0.35, q0)
    source = built[4]
    assert len(source.skipped) == len(skip)
    kind, speed, dist = outcome(r, 1.05, reference()["p_WT"],
                                "skipped (t = 0.5 s) and 50 ms late (t = 1.0 s) updates", limits)
    assert kind == "resumed"
    assert dist.max() < 0.02


def test_nan_in_the_measured_state_for_one_step():
    q0, _, limits = posture(start_point())
    built = build_faulty(skill("gated"), q0, t_nan=(0.9995, 1.0005))
    r = run_faulty(built, 1.0 + RECOVERY_TIME + 0.35, q0)
    n_ctrl = int(r["fault"].sum())
    n_src = int(np.sum(np.diff(np.concatenate([[0.0], r["source_fault"][:, 0]])) > 0))
    print(f"NaN for one step: controller fault steps {n_ctrl}, source fault periods {n_src}")
    assert n_ctrl == 1 and n_src == 1
    kind, speed, dist = outcome(r, 1.001, reference()["p_WT"], "NaN in the measured state",
                                limits)
    assert kind == "resumed"
    assert dist.max() < 0.01

"""Building and simulating the closed loop: arm, flow field, impedance controller, human.

The diagram (all headless, no Meshcat)::

    plant --state--> TipStateSource --p_WT, v_WT--> FlowFieldSource --p/v/a desired-->
        ImpedanceController --tau--> plant
    plant --state--> TipStateSource(grasped point) --> HumanForceScript --spatial_force--> plant

``field=None`` leaves the FlowFieldSource out: the controller then either
holds a fixed tip position (``p_WT_hold``) or runs in gravity compensation
only (the teaching mode).
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field as dc_field
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_flowfield.robot.arm import (
    ARM7_DRAWING_POSTURE,
    ARM7_MODEL_URL,
    WAM_DRAWING_POSTURE,
    WAM_MODEL_URL,
    WAM_TIP_FRAME,
    WAM_BOARD,
    AddArm,
    AddWritingBoard,
)
from drake_flowfield.learning.stiffness import CovarianceGains
from drake_flowfield.robot.systems import (
    FlowFieldSource,
    HumanForceScript,
    ImpedanceController,
    TipStateSource,
    TipVelocityEstimator,
)

__all__ = [
    "AddTipStateSource",
    "AddFlowFieldSource",
    "AddImpedanceController",
    "AddHumanForceScript",
    "BuiltArmDiagram",
    "MakeArmDiagram",
    "simulate",
    "write_graphviz",
]


def AddTipStateSource(builder, plant, frame, p_FT=(0.0, 0.0, 0.0), *, name=None):
    """Add a :class:`TipStateSource` for a point of ``frame``, wired to the plant state."""
    tip = builder.AddSystem(TipStateSource(plant, frame, p_FT))
    if name:
        tip.set_name(name)
    builder.Connect(plant.get_state_output_port(), tip.get_input_port(0))
    return tip


def AddFlowFieldSource(builder, field, tip_state, *, period=0.01, **kwargs):
    """Add a :class:`FlowFieldSource` fed by ``tip_state``'s ``p_WT`` and ``v_WT``."""
    source = builder.AddSystem(FlowFieldSource(field, period, **kwargs))
    source.set_name("flow_field_source")
    builder.Connect(tip_state.GetOutputPort("p_WT"), source.GetInputPort("p_WT"))
    builder.Connect(tip_state.GetOutputPort("v_WT"), source.GetInputPort("v_WT"))
    return source


def AddImpedanceController(builder, plant, instance, tip_frame, *, desired=None, **kwargs):
    """Add an :class:`ImpedanceController` wired to the plant's state and actuation.

    Parameters
    ----------
    desired : system, (3,) array or None
        A system with outputs ``p_WT_desired``, ``v_WT_desired``,
        ``a_WT_desired`` (e.g. a FlowFieldSource, whose stacked
        ``desired_WT`` is then used: ``desired_input="stacked"`` unless
        given); or a fixed tip position
        p_WT [m] to hold (zero desired velocity and acceleration); or None for
        gravity compensation only.
    **kwargs
        Passed to :class:`ImpedanceController` (gains, period, task, ...).
    """
    if desired is None:
        kwargs["gravity_compensation_only"] = True
    stacked = hasattr(desired, "HasOutputPort") and desired.HasOutputPort("desired_WT")
    if stacked:   # one port read per control step instead of three
        kwargs.setdefault("desired_input", "stacked")
    controller = builder.AddSystem(ImpedanceController(plant, instance, tip_frame, **kwargs))
    controller.set_name("impedance_controller")
    builder.Connect(plant.get_state_output_port(instance), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("tau"), plant.get_actuation_input_port(instance))
    names = ("p_WT_desired", "v_WT_desired", "a_WT_desired")
    if desired is None or not hasattr(desired, "GetOutputPort"):
        p = np.zeros(3) if desired is None else np.asarray(desired, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"desired: expected a system, a finite (3,) position or None, "
                             f"got {desired!r}")
        stacked = controller.HasInputPort("desired_WT")     # desired_input="stacked" given
        for name, value in zip(names, (p, np.zeros(3), np.zeros(3))):
            src = builder.AddSystem(ConstantVectorSource(value))
            src.set_name(name + "_source")        # (also what MakeArmDiagram logs)
            if not stacked:
                builder.Connect(src.get_output_port(), controller.GetInputPort(name))
        if stacked:
            src = builder.AddSystem(ConstantVectorSource(np.concatenate([p, np.zeros(6)])))
            src.set_name("desired_WT_source")
            builder.Connect(src.get_output_port(), controller.GetInputPort("desired_WT"))
    elif controller.HasInputPort("desired_WT"):
        builder.Connect(desired.GetOutputPort("desired_WT"), controller.GetInputPort("desired_WT"))
    else:
        for name in names:
            builder.Connect(desired.GetOutputPort(name), controller.GetInputPort(name))
    if kwargs.get("variable_gains"):
        if desired is None or not hasattr(desired, "HasOutputPort") or \
                not desired.HasOutputPort("K_WT"):
            raise ValueError("variable_gains: needs a FlowFieldSource built with gains")
        builder.Connect(desired.GetOutputPort("K_WT"), controller.GetInputPort("K_trans"))
        builder.Connect(desired.GetOutputPort("D_WT"), controller.GetInputPort("D_trans"))
    return controller


def AddHumanForceScript(builder, plant, segments, frame, p_FT=(0.0, 0.0, 0.0), *, name=None):
    """Add a :class:`HumanForceScript` on a point of ``frame`` and its own tip-state source.

    Returns
    -------
    HumanForceScript
        Its ``spatial_force`` output is connected to the plant's applied
        spatial force input.
    """
    point = AddTipStateSource(builder, plant, frame, p_FT, name=(name or "human") + "_point")
    human = builder.AddSystem(HumanForceScript(segments, plant, frame, p_FT))
    human.set_name(name or "human")
    builder.Connect(point.GetOutputPort("p_WT"), human.GetInputPort("p_WT"))
    builder.Connect(point.GetOutputPort("v_WT"), human.GetInputPort("v_WT"))
    builder.Connect(human.GetOutputPort("spatial_force"),
                    plant.get_applied_spatial_force_input_port())
    return human


@dataclass
class BuiltArmDiagram:
    """What :func:`MakeArmDiagram` returns.

    Attributes
    ----------
    diagram : Diagram
    plant : MultibodyPlant
    instance : ModelInstanceIndex
        The arm.
    tip_frame : Frame
    q0 : ndarray, shape (nq,)
        The initial posture (also the plant's default positions) [rad].
    systems : dict of str -> System
        ``tip``, ``controller`` and, where present, ``source``, ``human``,
        ``estimator``.
    loggers : dict of str -> VectorLogSink
        ``q``, ``v``, ``p_WT``, ``v_WT``, ``p_WT_desired``, ``v_WT_desired``,
        ``a_WT_desired``, ``weights``, ``tau``, ``fault``, ``f_human``,
        ``p_WH`` (the grasped point), ``v_WT_estimated`` (where present).
    """

    diagram: object
    plant: object
    instance: object
    tip_frame: object
    q0: np.ndarray
    systems: dict = dc_field(default_factory=dict)
    loggers: dict = dc_field(default_factory=dict)


def _default_posture(model, nq):
    if model == WAM_MODEL_URL:
        return np.array(WAM_DRAWING_POSTURE)
    if model == ARM7_MODEL_URL:
        return np.array(ARM7_DRAWING_POSTURE)
    return np.zeros(nq)


def MakeArmDiagram(field=None, model=WAM_MODEL_URL, tip_frame=WAM_TIP_FRAME, *,
                   time_step=1e-3, q0=None, segments=(), human_frame=None,
                   p_FH=(0.0, 0.0, 0.0), p_WT_hold=None, controller=None,
                   field_period=0.01, source=None, log_period=None, with_board=True,
                   board=WAM_BOARD, estimator_cutoff_hz=None, covariance_gains=None):
    """Build the closed-loop diagram of one arm.

    Parameters
    ----------
    field : field protocol object, optional
        Drives the desired motion through a :class:`FlowFieldSource`. None:
        hold ``p_WT_hold`` if given, else gravity compensation only.
    model : str
        URL or path of the arm model (default the WAM).
    tip_frame : str
        Name of the tip frame T in the model.
    time_step : float, default=1e-3
        Discrete MultibodyPlant step [s].
    q0 : array, shape (nq,), optional
        Initial posture [rad], set as the plant's default positions; default
        the drawing posture of the WAM / arm7, else zeros.
    segments : sequence of GraspSegment / PushSegment
        The scripted human; none by default (no human system then).
    human_frame : str, optional
        Frame of the grasped or pushed point; default the tip frame.
    p_FH : array, shape (3,)
        The point in ``human_frame`` [m].
    p_WT_hold : (3,) array or "initial", optional
        With ``field=None``: hold this tip position (``"initial"``: the tip
        position at ``q0``).
    controller : dict, optional
        Keyword arguments of :class:`ImpedanceController` (gains, period,
        task, ...).
    field_period : float, default=0.01
        FlowFieldSource period [s].
    source : dict, optional
        Further keyword arguments of :class:`FlowFieldSource`.
    log_period : float, optional
        Logging period [s]; default ``time_step``.
    with_board : bool, default=True
        Add the writing board (only meaningful for the WAM's workspace).
    board : WritingBoard
    estimator_cutoff_hz : float, optional
        Add a :class:`TipVelocityEstimator` (sampled at ``time_step``) with
        this cutoff and log its output (it is not fed to the controller).
    covariance_gains : dict or CovarianceGains, optional
        Take the translational stiffness and damping from the covariances of
        the active components (:class:`drake_flowfield.learning.stiffness.CovarianceGains`;
        a dict holds its keyword arguments ``k_min``, ``k_max``; ``K_default``
        and ``D_default`` default to the controller's gains). None (default):
        the controller's constant gains, as in the paper's experiments.

    Returns
    -------
    BuiltArmDiagram
    """
    time_step = float(time_step)
    if not (np.isfinite(time_step) and time_step > 0):
        raise ValueError(f"time_step: must be finite and > 0, got {time_step!r}")
    log_period = time_step if log_period is None else float(log_period)
    if not (np.isfinite(log_period) and log_period > 0):
        raise ValueError(f"log_period: must be finite and > 0, got {log_period!r}")
    if field is not None and p_WT_hold is not None:
        raise ValueError("p_WT_hold: only used with field=None")

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = AddArm(plant, model)
    if with_board:
        AddWritingBoard(plant, board)
    plant.Finalize()
    if not plant.HasFrameNamed(tip_frame, instance):
        raise ValueError(f"tip_frame: the model has no frame named {tip_frame!r}")
    frame = plant.GetFrameByName(tip_frame, instance)
    nq = plant.num_positions(instance)
    q0 = _default_posture(model, nq) if q0 is None else np.asarray(q0, dtype=float)
    if q0.shape != (nq,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q0: expected a finite ({nq},) array, got {q0!r}")
    plant.SetDefaultPositions(instance, q0)

    systems, loggers = {}, {}
    tip = AddTipStateSource(builder, plant, frame, name="tip_state")
    systems["tip"] = tip

    desired = None
    controller = dict(controller or {})
    source = dict(source or {})
    if covariance_gains is not None:
        if field is None:
            raise ValueError("covariance_gains: needs a field")
        if not isinstance(covariance_gains, CovarianceGains):
            opts = dict(covariance_gains)
            opts.setdefault("K_default", float(np.mean(np.diag(np.atleast_2d(
                controller.get("K_trans", 1500.0))))))
            opts.setdefault("D_default", float(np.mean(np.diag(np.atleast_2d(
                controller.get("D_trans", 120.0))))))
            covariance_gains = CovarianceGains(field, **opts)
        source["gains"] = covariance_gains
        controller["variable_gains"] = True
    if field is not None:
        desired = AddFlowFieldSource(builder, field, tip, period=field_period, **source)
        systems["source"] = desired
    elif p_WT_hold is not None:
        if isinstance(p_WT_hold, str):
            if p_WT_hold != "initial":
                raise ValueError(f"p_WT_hold: expected a (3,) array or 'initial', "
                                 f"got {p_WT_hold!r}")
            ctx = plant.CreateDefaultContext()
            p_WT_hold = frame.CalcPoseInWorld(ctx).translation()
        desired = np.asarray(p_WT_hold, dtype=float)
    ctrl = AddImpedanceController(builder, plant, instance, frame, desired=desired,
                                  **controller)
    systems["controller"] = ctrl

    def log(name, port):
        logger = LogVectorOutput(port, builder, log_period)
        logger.set_name("log_" + name)
        loggers[name] = logger

    state = plant.get_state_output_port(instance)
    log("x", state)
    log("p_WT", tip.GetOutputPort("p_WT"))
    log("v_WT", tip.GetOutputPort("v_WT"))
    for name in ("p_WT_desired", "v_WT_desired", "a_WT_desired"):
        log(name, _desired_port(builder, desired, ctrl, name))
    if "source" in systems:
        log("weights", systems["source"].GetOutputPort("weights"))
        log("source_fault", systems["source"].GetOutputPort("fault"))
    log("tau", ctrl.GetOutputPort("tau"))
    log("fault", ctrl.GetOutputPort("fault"))
    segments = list(segments)
    if segments:
        human = AddHumanForceScript(builder, plant, segments,
                                    human_frame if human_frame is not None else frame, p_FH)
        systems["human"] = human
        log("f_human", human.GetOutputPort("f_human_W"))
        log("grasping", human.GetOutputPort("grasping"))
        point = builder.GetSubsystemByName("human_point")
        log("p_WH", point.GetOutputPort("p_WT"))
    if estimator_cutoff_hz is not None:
        est = builder.AddSystem(TipVelocityEstimator(time_step, estimator_cutoff_hz))
        est.set_name("tip_velocity_estimator")
        builder.Connect(tip.GetOutputPort("p_WT"), est.get_input_port(0))
        systems["estimator"] = est
        log("v_WT_estimated", est.get_output_port(0))

    diagram = builder.Build()
    diagram.set_name("arm_diagram")
    return BuiltArmDiagram(diagram=diagram, plant=plant, instance=instance, tip_frame=frame,
                           q0=q0, systems=systems, loggers=loggers)


def _desired_port(builder, desired, controller, name):
    """The output port that feeds the controller's desired input ``name``."""
    if desired is not None and hasattr(desired, "GetOutputPort"):
        return desired.GetOutputPort(name)
    return builder.GetSubsystemByName(name + "_source").get_output_port()


def simulate(built: BuiltArmDiagram, duration, q0=None, v0=None):
    """Simulate a built diagram from rest (or ``v0``) and return the logs.

    Parameters
    ----------
    built : BuiltArmDiagram
    duration : float
        Simulated time [s], > 0.
    q0 : array, shape (nq,), optional
        Initial posture [rad]; default ``built.q0``.
    v0 : array, shape (nv,), optional
        Initial joint velocities [rad/s]; default zeros.

    Returns
    -------
    dict of str -> ndarray
        ``t`` (N,) [s]; ``q`` (N, nq) [rad], ``v`` (N, nv) [rad/s]; and each
        other logger's data as (N, n): ``p_WT``, ``v_WT``, ``p_WT_desired``,
        ``v_WT_desired``, ``a_WT_desired``, ``tau``, ``fault``, and where
        present ``weights``, ``source_fault``, ``f_human``, ``grasping``,
        ``p_WH``, ``v_WT_estimated``. ``f_human`` is zeros without a human.
        All rows share the times ``t``.
    """
    duration = float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be finite and > 0, got {duration!r}")
    plant, instance = built.plant, built.instance
    nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
    q0 = built.q0 if q0 is None else np.asarray(q0, dtype=float)
    v0 = np.zeros(nv) if v0 is None else np.asarray(v0, dtype=float)
    if q0.shape != (nq,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q0: expected a finite ({nq},) array, got {q0!r}")
    if v0.shape != (nv,) or not np.all(np.isfinite(v0)):
        raise ValueError(f"v0: expected a finite ({nv},) array, got {v0!r}")
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, instance, q0)
    plant.SetVelocities(plant_context, instance, v0)
    simulator.Initialize()
    simulator.AdvanceTo(duration)

    out = {}
    n = None
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        if n is None:
            out["t"] = log.sample_times().copy()
            n = len(out["t"])
        data = log.data().T.copy()
        out[name] = data[:n]
    x = out.pop("x")
    out["q"], out["v"] = x[:, :nq], x[:, nq:]
    if "f_human" not in out:
        out["f_human"] = np.zeros((n, 3))
    return out


def write_graphviz(diagram, path_dot):
    """Write the diagram's Graphviz text to ``path_dot`` and render an SVG if possible.

    Parameters
    ----------
    diagram : Diagram
    path_dot : str or Path
        The ``.dot`` file to write (parent folders are created).

    Returns
    -------
    Path or None
        The SVG file (``path_dot`` with suffix ``.svg``) if Graphviz's ``dot``
        is on PATH and succeeded; otherwise None, with a message on stdout
        saying why.
    """
    path_dot = Path(path_dot)
    path_dot.parent.mkdir(parents=True, exist_ok=True)
    path_dot.write_text(diagram.GetGraphvizString())
    dot = shutil.which("dot")
    if dot is None:
        print(f"write_graphviz: wrote {path_dot}; Graphviz 'dot' is not on PATH, "
              "so no SVG was rendered (install graphviz to get one).")
        return None
    path_svg = path_dot.with_suffix(".svg")
    result = subprocess.run([dot, "-Tsvg", str(path_dot), "-o", str(path_svg)],
                            capture_output=True, text=True, check=False)
    if result.returncode != 0:
        print(f"write_graphviz: wrote {path_dot}; 'dot' failed ({result.returncode}): "
              f"{result.stderr.strip()}")
        return None
    return path_svg

"""The closed loop of one arm as data: configuration, building, simulating, Graphviz.

The diagram (all headless, no Meshcat)::

    plant --state--> [measurement] --> TipStateSource --p_WT, v_WT--> FlowFieldSource
    FlowFieldSource --desired_WT (, K_trans, D_trans)--> ImpedanceController
    [measurement] --estimated_state--> ImpedanceController --actuation--> plant
    plant --state--> TipStateSource(point H) --p_WH, v_WH--> HumanForceScript (or LiveHand)
    HumanForceScript --spatial_force--> plant

In the manner of the manipulation course's ``MakeHardwareStation``: an
:class:`ArmDiagramConfig` (the arm, its control, the scripted human, the
logging) says what to build; :func:`BuildArmDiagram` builds it, with two
hooks to compose variants (a measurement model between the plant and the
control; a factory for the FlowFieldSource), and returns an
:class:`ArmDiagram` that names its systems, loggers and exported outputs.
:func:`MakeArmDiagram` is the same with the configuration as keywords.
:func:`simulate` runs it and returns the logs (the run format of the
README: ``t``, ``q``, ``p_WT``, ``v_WT``, ``p_WT_desired``, ...).

``field=None`` leaves the FlowFieldSource out: the controller then either
holds a fixed tip position (``p_WT_hold``) or runs in gravity compensation
only (the teaching mode).
"""

from __future__ import annotations


import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_flowfield import _validate
from drake_flowfield.learning.safety import DEFAULT_MAX_ACCELERATION, DEFAULT_MAX_SPEED
from drake_flowfield.learning.stiffness import CovarianceGains
from drake_flowfield.robot.arm import (
    ARM7_DRAWING_POSTURE,
    ARM7_MODEL_URL,
    WAM_BOARD,
    WAM_DRAWING_POSTURE,
    WAM_MODEL_URL,
    WAM_TIP_FRAME,
    AddArm,
    AddWritingBoard,
)
from drake_flowfield.robot.builders import (
    DESIRED_PORTS,
    AddFlowFieldSource,
    AddHumanForceScript,
    AddImpedanceController,
    AddLiveHand,
    AddTipStateSource,
)
from drake_flowfield.robot.diagram_config import (
    ArmConfig,
    ArmDiagram,
    ArmDiagramConfig,
    ControlConfig,
    HumanConfig,
    MeasurementModel,
    bounded,
)
from drake_flowfield.robot.graphviz import write_graphviz
from drake_flowfield.robot.systems import FlowFieldSource, TipVelocityEstimator
from drake_flowfield.robot.systems.flow_source import anchor_divisor

__all__ = [
    "AddTipStateSource",
    "AddFlowFieldSource",
    "AddImpedanceController",
    "AddHumanForceScript",
    "ArmConfig",
    "ArmDiagram",
    "ArmDiagramConfig",
    "BuildArmDiagram",
    "ControlConfig",
    "HumanConfig",
    "MakeArmDiagram",
    "initial_context",
    "read_logs",
    "simulate",
    "write_graphviz",
]


# ------------------------------------------------------------------ building
def _default_posture(model, nq):
    if model == WAM_MODEL_URL:
        return np.array(WAM_DRAWING_POSTURE)
    if model == ARM7_MODEL_URL:
        return np.array(ARM7_DRAWING_POSTURE)
    return np.zeros(nq)


def _AddArmPlant(builder, arm: ArmConfig):
    """The plant and scene graph with the arm (and board), finalized; default posture set."""
    time_step = _validate.positive_finite(arm.time_step, "time_step")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance = AddArm(plant, arm.model)
    if arm.with_board:
        AddWritingBoard(plant, arm.board)
    plant.Finalize()
    if not plant.HasFrameNamed(arm.tip_frame, instance):
        raise _validate.InputError(f"tip_frame: the model has no frame named {arm.tip_frame!r}")
    frame = plant.GetFrameByName(arm.tip_frame, instance)
    nq = plant.num_positions(instance)
    q0 = _default_posture(arm.model, nq) if arm.q0 is None else \
        _validate.vector(arm.q0, "q0", nq)
    plant.SetDefaultPositions(instance, q0)
    return plant, scene_graph, instance, frame, q0


def _held_position(plant, frame, p_WT_hold):
    """The tip position to hold [m] (``"initial"``: at the default posture), or None."""
    if isinstance(p_WT_hold, str):
        if p_WT_hold != "initial":
            raise _validate.InputError(f"p_WT_hold: expected a (3,) array or 'initial', "
                                       f"got {p_WT_hold!r}")
        return frame.CalcPoseInWorld(plant.CreateDefaultContext()).translation()
    return None if p_WT_hold is None else np.asarray(p_WT_hold, dtype=float)


def _source_and_controller_options(control: ControlConfig, field):
    """The FlowFieldSource's and the controller's keyword arguments, covariance gains added."""
    if field is not None and control.p_WT_hold is not None:
        raise _validate.InputError("p_WT_hold: only used with field=None")
    source, controller = dict(control.source), dict(control.controller)
    gains = control.covariance_gains
    if gains is None:
        return source, controller
    if field is None:
        raise _validate.InputError("covariance_gains: needs a field")
    if not isinstance(gains, CovarianceGains):
        opts = dict(gains)
        for key, name, default in (("K_default", "K_trans", 1500.0),
                                   ("D_default", "D_trans", 120.0)):
            opts.setdefault(key, float(np.mean(np.diag(np.atleast_2d(
                controller.get(name, default))))))
        gains = CovarianceGains(field, **opts)
    source["gains"] = gains
    return source, controller


def _anchor_period(field_period, torque_period):
    """The torque period if it divides the field period into whole steps, else the field
    period (the desired position is then re-anchored at each field update only)."""
    n = anchor_divisor(field_period, torque_period)
    return field_period if n is None else field_period / n


def _AddControl(builder, parts, control: ControlConfig, field, measured, source_factory):
    """The tip state, the FlowFieldSource (or a held point) and the controller."""
    plant, instance, frame = parts["plant"], parts["instance"], parts["frame"]
    source_options, controller_options = _source_and_controller_options(control, field)
    field = bounded(field, control.max_speed, control.max_acceleration)
    systems = {"tip": AddTipStateSource(builder, plant, frame, name="tip_state", state=measured)}
    if measured is not None:
        systems["tip_true"] = AddTipStateSource(builder, plant, frame, name="tip_state_true")
    if field is not None:
        # Eq. (7) at the torque period: the desired position re-anchored every control step.
        torque_period = controller_options.get("period") or (
            plant.time_step() if plant.time_step() > 0 else 1e-3)
        source_options.setdefault("anchor_period", _anchor_period(control.field_period,
                                                                  torque_period))
        # The source reads the measured tip from the controller (its plant context at the
        # measured state): one kinematics update per control step.
        desired = AddFlowFieldSource(builder, field, None, period=control.field_period,
                                     factory=source_factory or FlowFieldSource,
                                     **source_options)
        systems["source"] = desired
    else:
        desired = _held_position(plant, frame, control.p_WT_hold)
    systems["controller"] = AddImpedanceController(
        builder, plant, instance, frame, desired=desired, estimated_state=measured,
        **controller_options)
    if field is not None:
        for name in ("p_WT", "v_WT"):
            builder.Connect(systems["controller"].GetOutputPort(name), desired.GetInputPort(name))
    return systems


def _AddLogsAndExports(builder, built: ArmDiagram, log_period):
    """The loggers (by log key) and the exported outputs (``<system>.<port>``)."""
    systems, plant = built.systems, built.plant
    true_tip = systems.get("tip_true", systems["tip"])
    source, ctrl, human = systems.get("source"), systems["controller"], systems.get("human")
    ports = {"x": ("plant.state", plant.get_state_output_port(built.instance)),
             "p_WT": ("tip_true.p_WT", true_tip.GetOutputPort("p_WT")),
             "v_WT": ("tip_true.v_WT", true_tip.GetOutputPort("v_WT"))}
    parts = None if source is not None else builder.GetSubsystemByName("desired_WT_parts")
    for i, name in enumerate(DESIRED_PORTS):
        ports[name] = (None, source.GetOutputPort(name) if source is not None else
                       parts.get_output_port(i))
    if source is not None:
        ports["weights"] = ("source.weights", source.GetOutputPort("weights"))
        ports["source_fault"] = ("source.fault", source.GetOutputPort("fault"))
        if source.HasOutputPort("activation"):
            ports["activation"] = ("source.activation", source.GetOutputPort("activation"))
        for name in ("p_WT_reference", "drag"):
            if source.HasOutputPort(name):
                ports[name] = (f"source.{name}", source.GetOutputPort(name))
    ports["tau"] = ("controller.actuation", ctrl.GetOutputPort("actuation"))
    ports["fault"] = ("controller.fault", ctrl.GetOutputPort("fault"))
    ports["power"] = ("controller.power", ctrl.GetOutputPort("power"))
    ports["energy"] = ("controller.energy", ctrl.GetOutputPort("energy"))
    if human is not None:
        ports["f_human"] = ("human.f_human_W", human.GetOutputPort("f_human_W"))
        ports["grasping"] = ("human.grasping", human.GetOutputPort("grasping"))
        ports["p_WH"] = ("human.p_WH",
                         builder.GetSubsystemByName(human.get_name() + "_point")
                         .GetOutputPort("p_WH"))
        if human.HasOutputPort("p_hand"):
            ports["p_hand"] = ("human.p_hand", human.GetOutputPort("p_hand"))
    if "estimator" in systems:
        ports["v_WT_estimated"] = (None, systems["estimator"].get_output_port(0))
    exported = []
    for key, (export, port) in ports.items():
        logger = LogVectorOutput(port, builder, log_period)
        logger.set_name("log_" + key)
        built.loggers[key] = logger
        if export:
            builder.ExportOutput(port, export)
            exported.append(export)
    unlogged = [("tip.p_WT", systems["tip"].GetOutputPort("p_WT")),     # the measured tip
                ("tip.v_WT", systems["tip"].GetOutputPort("v_WT")),
                ("scene_graph.query", built.scene_graph.get_query_output_port())]
    if source is not None:
        unlogged.append(("source.desired_WT", source.GetOutputPort("desired_WT")))
        if source.HasOutputPort("corrections"):           # a CorrectableFlowFieldCommand's
            unlogged.append(("source.corrections", source.GetOutputPort("corrections")))
    for export, port in unlogged:
        builder.ExportOutput(port, export)
        exported.append(export)
    built.exported = tuple(exported)


def BuildArmDiagram(config: ArmDiagramConfig = None, field=None, *,
                    measurement: MeasurementModel = None, source_factory=None) -> ArmDiagram:
    """Build the closed-loop diagram of one arm.

    Parameters
    ----------
    config : ArmDiagramConfig, optional
        What to build; default ``ArmDiagramConfig()`` (the WAM on its board,
        gravity compensation only).
    field : field protocol object, optional
        Drives the desired motion through a :class:`FlowFieldSource`, under
        the speed bound of ``config.control`` (:func:`bounded`).
    measurement : callable, optional
        ``measurement(builder, state) -> OutputPort``: adds a model of the
        sensors (noise, dropped or NaN samples, ...) to ``builder`` between
        the plant's state output ``state`` and what the control reads (the
        controller's ``estimated_state`` and the tip state the field is
        evaluated at); it returns the measured state port (nq + nv). The
        logged ``p_WT``, ``v_WT`` and ``q`` stay the plant's own.
    source_factory : callable, optional
        ``source_factory(field, period, **kwargs)`` builds the
        FlowFieldSource (default the class).

    Returns
    -------
    ArmDiagram

    Examples
    --------
    >>> from drake_flowfield.robot.systems import PushSegment
    >>> config = ArmDiagramConfig(control=ControlConfig(p_WT_hold="initial"),
    ...                           human=HumanConfig(segments=[PushSegment(0.2, 0.7, [0, 10, 0])]))
    >>> built = BuildArmDiagram(config)                      # doctest: +SKIP
    >>> logs = simulate(built, 1.0)                          # doctest: +SKIP
    """
    config = ArmDiagramConfig() if config is None else config
    log_period = config.arm.time_step if config.log_period is None else config.log_period
    log_period = _validate.positive_finite(log_period, "log_period")
    builder = DiagramBuilder()
    plant, scene_graph, instance, frame, q0 = _AddArmPlant(builder, config.arm)
    measured = None if measurement is None else \
        measurement(builder, plant.get_state_output_port())
    systems = _AddControl(builder, {"plant": plant, "instance": instance, "frame": frame},
                          config.control, field, measured, source_factory)
    if "source" in systems and systems["source"].HasInputPort("refining"):
        # A source that refines its field at the release of a correcting grasp it is told of.
        builder.ExportInput(systems["source"].GetInputPort("refining"), "source.refining")
    segments = list(config.human.segments)
    hand_frame = config.human.frame if config.human.frame is not None else frame
    if config.human.live is not None:
        if segments:
            raise _validate.InputError("human: give segments (a scripted hand) or live, not both")
        systems["human"] = AddLiveHand(builder, plant, hand_frame, config.human.p_FH,
                                       **dict(config.human.live))
        builder.ExportInput(systems["human"].GetInputPort("command"), "human.command")
    elif segments:
        systems["human"] = AddHumanForceScript(builder, plant, segments, hand_frame,
                                               config.human.p_FH)
    if config.estimator_cutoff_hz is not None:
        est = builder.AddSystem(TipVelocityEstimator(plant.time_step(),
                                                     config.estimator_cutoff_hz))
        est.set_name("tip_velocity_estimator")
        builder.Connect(systems["tip"].GetOutputPort("p_WT"), est.get_input_port(0))
        systems["estimator"] = est
    built = ArmDiagram(diagram=None, plant=plant, scene_graph=scene_graph, instance=instance,
                       tip_frame=frame, q0=q0, systems=systems)
    _AddLogsAndExports(builder, built, log_period)
    built.diagram = builder.Build()
    built.diagram.set_name("arm_diagram")
    return built


def MakeArmDiagram(field=None, model=WAM_MODEL_URL, tip_frame=WAM_TIP_FRAME, *,
                   time_step=1e-3, q0=None, segments=(), human_frame=None,
                   p_FH=(0.0, 0.0, 0.0), p_WT_hold=None, controller=None,
                   field_period=0.01, source=None, log_period=None, with_board=True,
                   board=WAM_BOARD, estimator_cutoff_hz=None, covariance_gains=None,
                   live_hand=None, max_speed=DEFAULT_MAX_SPEED,
                   max_acceleration=DEFAULT_MAX_ACCELERATION):
    """:func:`BuildArmDiagram` with the configuration given as keywords.

    Each keyword is the attribute of the same name of :class:`ArmConfig`
    (``model``, ``tip_frame``, ``time_step``, ``q0``, ``with_board``,
    ``board``), :class:`ControlConfig` (``field_period``, ``source``,
    ``controller``, ``p_WT_hold``, ``covariance_gains``, ``max_speed``,
    ``max_acceleration``: the field is bounded at 0.25 m/s unless
    ``max_speed=0``), :class:`HumanConfig`
    (``segments``, ``human_frame`` for its ``frame``, ``p_FH``, ``live_hand`` for
    its ``live``) or
    :class:`ArmDiagramConfig` (``log_period``, ``estimator_cutoff_hz``).

    Returns
    -------
    ArmDiagram
    """
    config = ArmDiagramConfig(
        arm=ArmConfig(model=model, tip_frame=tip_frame, time_step=time_step, q0=q0,
                      with_board=with_board, board=board),
        control=ControlConfig(field_period=field_period, source=dict(source or {}),
                              controller=dict(controller or {}), p_WT_hold=p_WT_hold,
                              covariance_gains=covariance_gains, max_speed=max_speed,
                              max_acceleration=max_acceleration),
        human=HumanConfig(segments=tuple(segments), frame=human_frame, p_FH=p_FH,
                          live=live_hand),
        log_period=log_period, estimator_cutoff_hz=estimator_cutoff_hz)
    return BuildArmDiagram(config, field)


# ---------------------------------------------------------------- simulating
def initial_context(built: ArmDiagram, q0=None, v0=None):
    """A new context of ``built.diagram`` with the arm at ``q0`` (default ``built.q0``), ``v0``.

    ``v0`` (nv,) [rad/s] defaults to zeros.
    """
    plant, instance = built.plant, built.instance
    nq, nv = plant.num_positions(instance), plant.num_velocities(instance)
    q0 = built.q0 if q0 is None else _validate.vector(q0, "q0", nq)
    v0 = np.zeros(nv) if v0 is None else _validate.vector(v0, "v0", nv)
    context = built.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, instance, q0)
    plant.SetVelocities(plant_context, instance, v0)
    return context


def read_logs(built: ArmDiagram, context) -> dict:
    """The logs in ``context`` as :func:`simulate` returns them."""
    nq = built.plant.num_positions(built.instance)
    out = {}
    n = None
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        if n is None:
            out["t"] = log.sample_times().copy()
            n = len(out["t"])
        out[name] = log.data().T.copy()[:n]
    x = out.pop("x")
    out["q"], out["v"] = x[:, :nq], x[:, nq:]
    if "f_human" not in out:
        out["f_human"] = np.zeros((n, 3))
    return out


def simulate(built: ArmDiagram, duration, q0=None, v0=None, *, context=None, initialize=None,
             on_advance=None):
    """Simulate a built diagram from rest (or ``v0``) and return the logs.

    Parameters
    ----------
    built : ArmDiagram
    duration : float
        Simulated time [s], > 0.
    q0 : array, shape (nq,), optional
        Initial posture [rad]; default ``built.q0``.
    v0 : array, shape (nv,), optional
        Initial joint velocities [rad/s]; default zeros.
    context : Context, optional
        Start from this context of ``built.diagram`` instead (e.g. a clone
        of an :func:`initial_context`, or of a context taken midway through
        a simulation); it is advanced in place by ``duration`` and its logs
        are cleared first. Not with ``q0``, ``v0``.
    initialize : bool, optional
        Whether the systems' initialisation events run before the
        simulation (the FlowFieldSource anchors on the measured tip, the
        controller latches the tip orientation to hold, the velocity
        estimator takes its first sample). Default: they run on a new
        context and on a given context whose time is 0 (not yet simulated),
        and not on a given context whose time is later, which has been
        initialised already: a context cloned midway runs on as the
        original would, its held orientation and anchor kept. Pass
        ``initialize=True`` for a fresh context whose time was set later
        than 0, ``False`` to keep a context at time 0 as it is.
    on_advance : callable, optional
        Called with the simulated time [s] after each 0.5 s of it (for a
        progress display); the simulation is the same with or without it.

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
    duration = _validate.positive_finite(duration, "duration")
    if context is None:
        context = initial_context(built, q0, v0)
    elif q0 is not None or v0 is not None:
        raise _validate.InputError("context: q0 and v0 are set in the context, not given")
    if initialize is None:
        initialize = context.get_time() == 0.0
    elif not isinstance(initialize, (bool, np.bool_)):
        raise _validate.InputError(f"initialize: expected True, False or None, got {initialize!r}")
    for logger in built.loggers.values():
        logger.FindMutableLog(context).Clear()
    simulator = Simulator(built.diagram, context)
    simulator.Initialize(InitializeParams(suppress_initialization_events=not initialize))
    t_end = context.get_time() + duration
    if on_advance is not None:
        t = context.get_time()
        while t < t_end - 1e-12:
            t = min(t + 0.5, t_end)
            simulator.AdvanceTo(t)
            on_advance(t)
    simulator.AdvanceTo(t_end)
    return read_logs(built, simulator.get_context())

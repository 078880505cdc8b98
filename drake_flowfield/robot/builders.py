"""``AddXxx(builder, plant, ...)`` helpers: each adds one system of the closed loop and wires it.

Each returns the system it added. The state the tip source and the
controller read defaults to the plant's state output; pass another output
port (``state=``, ``estimated_state=``) to put a measurement model in between.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource

from drake_flowfield import _validate
from drake_flowfield.robot.systems import (
    FlowFieldSource,
    HumanForceScript,
    ImpedanceController,
    LiveHand,
    TipStateSource,
)
from drake_flowfield.robot.systems.human import deprecated_point_keyword

__all__ = [
    "AddTipStateSource",
    "AddFlowFieldSource",
    "AddImpedanceController",
    "AddHumanForceScript",
    "AddLiveHand",
]

#: The controller's three desired inputs (and a FlowFieldSource's outputs).
DESIRED_PORTS = ("p_WT_desired", "v_WT_desired", "a_WT_desired")


def AddTipStateSource(builder, plant, frame, p_FT=(0.0, 0.0, 0.0), *, name=None, point="T",
                      state=None):
    """Add a :class:`TipStateSource` for a point of ``frame``, fed by ``state``.

    ``state`` defaults to ``plant.get_state_output_port()``; ``point`` is the
    point's monogram letter (the outputs are ``p_W<point>``, ``v_W<point>``).
    """
    tip = builder.AddSystem(TipStateSource(plant, frame, p_FT, point=point))
    if name:
        tip.set_name(name)
    builder.Connect(plant.get_state_output_port() if state is None else state,
                    tip.GetInputPort("state"))
    return tip


def AddFlowFieldSource(builder, field, tip_state, *, period=0.01, factory=FlowFieldSource,
                       **kwargs):
    """Add a :class:`FlowFieldSource` fed by ``tip_state``'s ``p_WT`` and ``v_WT``.

    ``tip_state`` None leaves the inputs to be connected (e.g. to the
    controller's ``p_WT`` and ``v_WT``, computed from its own plant context).

    ``factory(field, period, **kwargs)`` builds it (default the class itself;
    e.g. a subclass that models faults of the update).
    """
    source = builder.AddSystem(factory(field, period, **kwargs))
    source.set_name("flow_field_source")
    if tip_state is not None:
        builder.Connect(tip_state.GetOutputPort("p_WT"), source.GetInputPort("p_WT"))
        builder.Connect(tip_state.GetOutputPort("v_WT"), source.GetInputPort("v_WT"))
    return source


def AddImpedanceController(builder, plant, instance, tip_frame, *, desired=None,
                           estimated_state=None, **kwargs):
    """Add an :class:`ImpedanceController` wired to the plant's actuation input.

    Parameters
    ----------
    desired : system, (3,) array or None
        A system with outputs ``p_WT_desired``, ``v_WT_desired``,
        ``a_WT_desired`` (e.g. a FlowFieldSource, whose stacked
        ``desired_WT`` is then used: ``desired_input="stacked"`` unless
        given; and whose ``K_trans``, ``D_trans`` feed the controller's with
        ``variable_gains=True``); or a fixed tip position p_WT [m] to hold
        (zero desired velocity and acceleration); or None for gravity
        compensation only. A source with an ``activation`` output schedules
        the controller's gains (``activation_input=True`` unless given); one
        with a ``drag`` output releases the damping along the drag
        (``drag_input=True`` unless given, where the gains allow it:
        :meth:`ImpedanceController.drag_compatible`).
    estimated_state : OutputPort, optional
        What the controller reads as the arm's state; default
        ``plant.get_state_output_port(instance)``.
    **kwargs
        Passed to :class:`ImpedanceController` (gains, period, task, ...).
    """
    if desired is None:
        kwargs["gravity_compensation_only"] = True
    is_system = hasattr(desired, "HasOutputPort")
    if is_system and desired.HasOutputPort("desired_WT"):  # one port read per step, not three
        kwargs.setdefault("desired_input", "stacked")
    if is_system and desired.HasOutputPort("activation"):  # gains scheduled by the field
        kwargs.setdefault("activation_input", True)
    if is_system and desired.HasOutputPort("drag") and "drag_input" not in kwargs:
        defaults = ImpedanceController.__init__.__kwdefaults__
        kwargs["drag_input"] = ImpedanceController.drag_compatible(
            kwargs.get("D_trans", defaults["D_trans"]), kwargs.get("damping_ratio"),
            kwargs.get("variable_gains", False))
    controller = builder.AddSystem(ImpedanceController(plant, instance, tip_frame, **kwargs))
    controller.set_name("impedance_controller")
    builder.Connect(plant.get_state_output_port(instance) if estimated_state is None
                    else estimated_state, controller.GetInputPort("estimated_state"))
    builder.Connect(controller.GetOutputPort("actuation"),
                    plant.get_actuation_input_port(instance))
    if is_system:
        _ConnectDesired(builder, desired, controller)
    else:
        _AddHeldPosition(builder, desired, controller)
    return controller


def _ConnectDesired(builder, source, controller):
    """Connect a source's desired motion (and gains) to the controller's inputs."""
    if controller.HasInputPort("desired_WT"):
        builder.Connect(source.GetOutputPort("desired_WT"), controller.GetInputPort("desired_WT"))
    else:
        for name in DESIRED_PORTS:
            builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    if controller.HasInputPort("K_trans"):
        if not source.HasOutputPort("K_trans"):
            raise _validate.InputError("variable_gains: needs a FlowFieldSource built with gains")
        for name in ("K_trans", "D_trans"):
            builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    if controller.HasInputPort("activation"):
        if not source.HasOutputPort("activation"):
            raise _validate.InputError("activation_input: needs a source with an 'activation' "
                                       "output (a FlowFieldSource)")
        builder.Connect(source.GetOutputPort("activation"), controller.GetInputPort("activation"))
    if controller.HasInputPort("drag"):
        if not source.HasOutputPort("drag"):
            raise _validate.InputError("drag_input: needs a source with a 'drag' output "
                                       "(a FlowFieldSource)")
        builder.Connect(source.GetOutputPort("drag"), controller.GetInputPort("drag"))


def _AddHeldPosition(builder, p_WT_hold, controller):
    """Constant sources for a held tip position (None: the origin, for gravity compensation).

    They are named ``p_WT_desired_source``, ``v_WT_desired_source``,
    ``a_WT_desired_source`` (and ``desired_WT_source`` for a stacked input).
    """
    try:
        p = np.zeros(3) if p_WT_hold is None else _validate.vector(p_WT_hold, "desired", 3)
    except _validate.InputError:
        raise _validate.InputError(f"desired: expected a system, a finite (3,) position or "
                                   f"None, got {p_WT_hold!r}") from None
    if controller.HasInputPort("K_trans"):
        raise _validate.InputError("variable_gains: needs a FlowFieldSource built with gains")
    if controller.HasInputPort("activation"):
        raise _validate.InputError("activation_input: needs a FlowFieldSource (a held position "
                                   "has no activation)")
    if controller.HasInputPort("drag"):
        raise _validate.InputError("drag_input: needs a FlowFieldSource (a held position has no "
                                   "reference to drag)")
    stacked = controller.HasInputPort("desired_WT")
    for name, value in zip(DESIRED_PORTS, (p, np.zeros(3), np.zeros(3))):
        src = builder.AddSystem(ConstantVectorSource(value))
        src.set_name(name + "_source")
        if not stacked:
            builder.Connect(src.get_output_port(), controller.GetInputPort(name))
    if stacked:
        src = builder.AddSystem(ConstantVectorSource(np.concatenate([p, np.zeros(6)])))
        src.set_name("desired_WT_source")
        builder.Connect(src.get_output_port(), controller.GetInputPort("desired_WT"))


def AddHumanForceScript(builder, plant, segments, frame, p_FH=None, *, name=None, p_FT=None):
    """Add a :class:`HumanForceScript` on a point H of ``frame`` and its own point source.

    The point source (a :class:`TipStateSource` with ``point="H"``, named
    ``<name>_point``) reads the plant's true state: the hand feels the arm
    itself, not a measurement of it.

    Parameters
    ----------
    p_FH : array, shape (3,), default zeros
        The point H in ``frame`` [m].
    p_FT : array, shape (3,), optional
        Deprecated: the former name of ``p_FH`` (a DeprecationWarning).

    Returns
    -------
    HumanForceScript
        Its ``spatial_force`` output is connected to the plant's applied
        spatial force input.
    """
    p_FH = deprecated_point_keyword(p_FH, p_FT, "AddHumanForceScript")
    return _AddHand(builder, plant, HumanForceScript(segments, plant, frame, p_FH), frame, p_FH,
                    name or "human")


def AddLiveHand(builder, plant, frame, p_FH=(0.0, 0.0, 0.0), *, name=None, **kwargs):
    """Add a :class:`LiveHand` on a point H of ``frame`` and its own point source.

    Wired as :func:`AddHumanForceScript` wires the scripted hand; its
    ``command`` input (target and grasp) is left for the caller to connect.
    ``kwargs`` go to :class:`LiveHand` (``K_h``, ``D_h``, ``f_max``,
    ``max_speed``, ``period``, ``p_hand_initial``).

    Returns
    -------
    LiveHand
    """
    return _AddHand(builder, plant, LiveHand(plant, frame, p_FH, **kwargs), frame, p_FH,
                    name or "human")


def _AddHand(builder, plant, human, frame, p_FH, name):
    """Add a hand system with its point source (``<name>_point``, the plant's true state)."""
    point = AddTipStateSource(builder, plant, frame, p_FH, name=name + "_point", point="H")
    human = builder.AddSystem(human)
    human.set_name(name)
    builder.Connect(point.GetOutputPort("p_WH"), human.GetInputPort("p_WH"))
    builder.Connect(point.GetOutputPort("v_WH"), human.GetInputPort("v_WH"))
    builder.Connect(human.GetOutputPort("spatial_force"),
                    plant.get_applied_spatial_force_input_port())
    return human

"""``AddXxx(builder, plant, ...)`` helpers: each adds one system of the closed loop and wires it.

Each returns the system it added. The state the tip source and the
controller read defaults to the plant's state output; pass another output
port (``state=``, ``estimated_state=``) to put a measurement model in between.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer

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

#: The parts of ``desired_WT`` (a FlowFieldSource's outputs of these names).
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
                           estimated_state=None, release_drag=True, **kwargs):
    """Add an :class:`ImpedanceController` wired to the plant's actuation input.

    Parameters
    ----------
    desired : system, (3,) array or None
        A system with the output ``desired_WT`` (a FlowFieldSource; its
        ``activation``, and its ``K_trans``, ``D_trans`` where it has them,
        feed the controller's inputs of the same names); or a fixed tip
        position p_WT [m] to hold (zero desired velocity and acceleration,
        a constant source); or None for gravity compensation only.
    estimated_state : OutputPort, optional
        What the controller reads as the arm's state; default
        ``plant.get_state_output_port(instance)``.
    release_drag : bool, default=True
        Connect the source's ``drag`` (where it has one and the gains allow
        it: :meth:`ImpedanceController.drag_compatible`; not with covariance
        gains): the damping is released along a hand's drag.
    **kwargs
        Passed to :class:`ImpedanceController` (gains, period, task, ...).
    """
    if desired is None:
        kwargs["gravity_compensation_only"] = True
    controller = builder.AddSystem(ImpedanceController(plant, instance, tip_frame, **kwargs))
    controller.set_name("impedance_controller")
    builder.Connect(plant.get_state_output_port(instance) if estimated_state is None
                    else estimated_state, controller.GetInputPort("estimated_state"))
    builder.Connect(controller.GetOutputPort("actuation"),
                    plant.get_actuation_input_port(instance))
    if hasattr(desired, "HasOutputPort"):
        _ConnectDesired(builder, desired, controller, release_drag)
    else:
        _AddHeldPosition(builder, desired, controller)
    return controller


def _ConnectDesired(builder, source, controller, release_drag):
    """Connect a source's desired motion, activation, gains and drag to the controller."""
    if not source.HasOutputPort("desired_WT"):
        raise _validate.InputError("desired: a system needs a 'desired_WT' output (9,) "
                                   "(e.g. a FlowFieldSource; stack p, v, a with a Multiplexer)")
    names = ["desired_WT"]
    if source.HasOutputPort("activation"):
        names.append("activation")
    variable = source.HasOutputPort("K_trans")
    if variable:
        names += ["K_trans", "D_trans"]
    if release_drag and not variable and source.HasOutputPort("drag") and \
            controller.drag_damping is not None:
        names.append("drag")
    for name in names:
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))


def _AddHeldPosition(builder, p_WT_hold, controller):
    """A constant ``desired_WT`` for a held tip position (None: the origin, for gravity
    compensation), named ``desired_WT_source``, and a Demultiplexer of it into
    :data:`DESIRED_PORTS` (named ``desired_WT_parts``), for the logs."""
    try:
        p = np.zeros(3) if p_WT_hold is None else _validate.vector(p_WT_hold, "desired", 3)
    except _validate.InputError:
        raise _validate.InputError(f"desired: expected a system, a finite (3,) position or "
                                   f"None, got {p_WT_hold!r}") from None
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([p, np.zeros(6)])))
    src.set_name("desired_WT_source")
    builder.Connect(src.get_output_port(), controller.GetInputPort("desired_WT"))
    parts = builder.AddSystem(Demultiplexer([3, 3, 3]))
    parts.set_name("desired_WT_parts")
    builder.Connect(src.get_output_port(), parts.get_input_port())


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

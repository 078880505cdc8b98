"""The configuration of one arm's closed-loop diagram, and what building it returns.

The dataclasses :func:`~drake_flowfield.robot.diagram.BuildArmDiagram` reads
(:class:`ArmConfig`, :class:`ControlConfig`, :class:`HumanConfig`,
:class:`ArmDiagramConfig`), the :class:`ArmDiagram` it returns, and the
speed bound it applies (:func:`bounded`).
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from drake_flowfield.learning.safety import (DEFAULT_MAX_ACCELERATION, DEFAULT_MAX_SPEED,
                                             BoundedField)
from drake_flowfield.robot.arm import WAM_BOARD, WAM_MODEL_URL, WAM_TIP_FRAME, WritingBoard

__all__ = ["ArmConfig", "ArmDiagram", "ArmDiagramConfig", "ControlConfig", "HumanConfig",
           "MeasurementModel", "bounded"]


# ------------------------------------------------------------- configuration
@dataclasses.dataclass
class ArmConfig:
    """The arm and its world: what the plant holds.

    Attributes
    ----------
    model : str
        URL or path of the arm model (default the WAM).
    tip_frame : str
        Name of the tip frame T in the model.
    time_step : float
        Discrete MultibodyPlant step [s].
    q0 : array, shape (nq,), optional
        Initial posture [rad], set as the plant's default positions; default
        the drawing posture of the WAM / arm7, else zeros.
    with_board : bool
        Add the writing board (only meaningful for the WAM's workspace).
    board : WritingBoard
    """

    model: str = WAM_MODEL_URL
    tip_frame: str = WAM_TIP_FRAME
    time_step: float = 1e-3
    q0: typing.Optional[np.ndarray] = None
    with_board: bool = True
    board: WritingBoard = WAM_BOARD


@dataclasses.dataclass
class ControlConfig:
    """What drives the tip: the field through a FlowFieldSource, a held point, or nothing.

    Attributes
    ----------
    field_period : float
        FlowFieldSource period [s].
    source : dict
        Further keyword arguments of :class:`FlowFieldSource`.
    controller : dict
        Keyword arguments of :class:`ImpedanceController` (gains, period, task, ...).
    p_WT_hold : (3,) array or "initial", optional
        Without a field: hold this tip position (``"initial"``: the tip
        position at ``q0``); None: gravity compensation only.
    covariance_gains : dict or CovarianceGains, optional
        Take the translational stiffness and damping from the covariances of
        the active components (:class:`drake_flowfield.learning.stiffness.CovarianceGains`;
        a dict holds its keyword arguments ``k_min``, ``k_max``; ``K_default``
        and ``D_default`` default to the controller's gains). None: the
        controller's constant gains, as in the paper's experiments.
    max_speed, max_acceleration : float
        The field is commanded through a
        :class:`~drake_flowfield.learning.safety.BoundedField` of these
        bounds [m/s], [m/s^2] (the scenarios' defaults, 0.25 and 2) unless it
        carries a bound of its own (a BoundedField); ``max_speed`` 0 or None
        commands it unbounded, as printed in the paper.
    """

    field_period: float = 0.01
    source: dict = dataclasses.field(default_factory=dict)
    controller: dict = dataclasses.field(default_factory=dict)
    p_WT_hold: typing.Any = None
    covariance_gains: typing.Any = None
    max_speed: typing.Optional[float] = DEFAULT_MAX_SPEED
    max_acceleration: float = DEFAULT_MAX_ACCELERATION


def bounded(field, max_speed=DEFAULT_MAX_SPEED, max_acceleration=DEFAULT_MAX_ACCELERATION):
    """``field`` under the speed bound: a BoundedField of it, unless ``max_speed`` is 0 or
    None or the field has a bound of its own (its ``max_speed``)."""
    if field is None or not max_speed or getattr(field, "max_speed", None) is not None:
        return field
    return BoundedField(field, max_speed=max_speed, max_acceleration=max_acceleration)


@dataclasses.dataclass
class HumanConfig:
    """The human hand: scripted, or live (driven through an input of the diagram).

    Attributes
    ----------
    segments : sequence of GraspSegment / PushSegment
        The scripted hand's; none by default (no human system then).
    frame : str, optional
        Frame of the grasped or pushed point H; default the tip frame.
    p_FH : array, shape (3,)
        The point H in ``frame`` [m].
    live : dict, optional
        A :class:`~drake_flowfield.robot.systems.LiveHand` instead of a
        scripted hand, with these keyword arguments (``{}``: its defaults);
        its ``command`` input (target (3) [m], grasp) is exported as the
        diagram's input ``human.command``. Not with ``segments``.
    """

    segments: typing.Sequence = ()
    frame: typing.Optional[str] = None
    p_FH: typing.Sequence[float] = (0.0, 0.0, 0.0)
    live: typing.Optional[dict] = None


@dataclasses.dataclass
class ArmDiagramConfig:
    """Everything :func:`BuildArmDiagram` builds, as data.

    Attributes
    ----------
    arm : ArmConfig
    control : ControlConfig
    human : HumanConfig
    log_period : float, optional
        Logging period [s]; default the plant's time step.
    estimator_cutoff_hz : float, optional
        Add a :class:`TipVelocityEstimator` (sampled at the plant's time step,
        on the measured tip) with this cutoff and log its output (it is not
        fed to the controller).
    """

    arm: ArmConfig = dataclasses.field(default_factory=ArmConfig)
    control: ControlConfig = dataclasses.field(default_factory=ControlConfig)
    human: HumanConfig = dataclasses.field(default_factory=HumanConfig)
    log_period: typing.Optional[float] = None
    estimator_cutoff_hz: typing.Optional[float] = None


@dataclasses.dataclass
class ArmDiagram:
    """What :func:`BuildArmDiagram` returns.

    Attributes
    ----------
    diagram : Diagram
    plant : MultibodyPlant
    scene_graph : SceneGraph
    instance : ModelInstanceIndex
        The arm.
    tip_frame : Frame
    q0 : ndarray, shape (nq,)
        The initial posture (also the plant's default positions) [rad].
    systems : dict of str -> System
        ``tip`` (the tip state the source reads: the measured tip),
        ``controller`` and, where present, ``source``, ``human``,
        ``estimator``; with a measurement model, ``tip`` reads the measured
        state and ``tip_true`` the plant's (without one, the plant's state is
        the measurement and ``tip`` is both).
    loggers : dict of str -> VectorLogSink
        By log key: ``x``, ``p_WT``, ``v_WT``, ``p_WT_desired``,
        ``v_WT_desired``, ``a_WT_desired``, ``weights``, ``source_fault``,
        ``tau``, ``fault``, ``f_human``, ``grasping``, ``p_WH`` (the grasped
        point), ``v_WT_estimated`` (where present). The logs ``x``, ``p_WT``
        and ``v_WT`` are the plant's (the true tip's), not the measured ones.
    exported : tuple of str
        The diagram's output ports, named ``<system>.<port>`` after the keys
        of ``systems``: ``plant.state``; ``tip.p_WT``, ``tip.v_WT`` (the
        measured tip, what the source and the controller see);
        ``tip_true.p_WT``, ``tip_true.v_WT`` (the plant's own tip, what the
        logs hold: the same signal as ``tip.*`` without a measurement model);
        ``controller.actuation``, ``controller.fault``, ``scene_graph.query``
        (for a visualizer) and, where present, ``source.desired_WT``,
        ``source.weights``, ``source.fault``, ``human.f_human_W``,
        ``human.grasping``, ``human.p_WH`` and, for a live hand,
        ``human.p_hand``. A live hand's ``human.command`` is the diagram's
        input.
    """

    diagram: object
    plant: object
    scene_graph: object
    instance: object
    tip_frame: object
    q0: np.ndarray
    systems: dict = dataclasses.field(default_factory=dict)
    loggers: dict = dataclasses.field(default_factory=dict)
    exported: tuple = ()


#: ``measurement(builder, state_port) -> OutputPort``: a model of the sensors.
MeasurementModel = typing.Callable[[DiagramBuilder, object], object]

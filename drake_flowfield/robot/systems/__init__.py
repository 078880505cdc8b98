"""Drake systems of drake_flowfield: the flow-field source, the impedance controller,
the scripted and the live human hand and the tip-state systems. Each keeps its state in its Context."""

from drake_flowfield.robot.systems.field_sampler import FieldSampler, HeldField
from drake_flowfield.robot.systems.flow_source import FlowFieldCommand, FlowFieldSource
from drake_flowfield.robot.systems.human import (
    GraspSegment,
    HumanForceScript,
    LiveHand,
    PushSegment,
    hand_force,
    min_jerk,
)
from drake_flowfield.robot.systems.impedance import (
    EnergyTank,
    FreeSpace,
    ImpedanceController,
    ImpedanceGains,
    damped_task_inertia,
    rotation_error,
)
from drake_flowfield.robot.systems.reference_governor import ReferenceGovernor
from drake_flowfield.robot.systems.tip import TipStateSource, TipVelocityEstimator

__all__ = [
    "EnergyTank",
    "FieldSampler",
    "HeldField",
    "FlowFieldCommand",
    "FlowFieldSource",
    "FreeSpace",
    "GraspSegment",
    "HumanForceScript",
    "ImpedanceController",
    "ImpedanceGains",
    "LiveHand",
    "PushSegment",
    "ReferenceGovernor",
    "TipStateSource",
    "TipVelocityEstimator",
    "damped_task_inertia",
    "hand_force",
    "min_jerk",
    "rotation_error",
]

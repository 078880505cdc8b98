"""A plant context at a state input, as a cache entry of a system's context, with the
state's finiteness checked once per state (the systems that read the arm's kinematics
share it: the controller's estimated state, the true tip of the scripted hand)."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

from drake_flowfield.robot.systems._checks import all_finite

__all__ = ["AtState", "declare_plant_context_at"]


class AtState:
    """A cache entry's value: the plant ``context`` at the state ``x``, whether ``x`` is
    ``finite`` (the context is left as it was where it is not) and, where a frame F was
    declared, its pose ``X_WF`` (3, 4) ``[R_WF | p_WF]`` [-, m] at that state (None where
    none was declared or ``x`` is not finite)."""

    __slots__ = ("context", "x", "finite", "X_WF")

    def __init__(self, context, x=None, finite=False, X_WF=None):
        self.context, self.x, self.finite, self.X_WF = context, x, finite, X_WF

    def __deepcopy__(self, memo):
        return AtState(self.context.Clone(), None if self.x is None else self.x.copy(),
                       self.finite, None if self.X_WF is None else self.X_WF.copy())


def declare_plant_context_at(system, name, plant, state_port, instance=None, frame=None):
    """Declare on ``system`` the cache entry ``name``: an :class:`AtState` of ``plant`` at
    the vector input ``state_port`` (the positions and velocities of ``instance``, or of
    the whole plant), recomputed when that input changes; with ``frame`` (a Frame of
    ``plant``), its pose in the world computed once per state (one kinematics call that
    a system's outputs and update share)."""
    def calc(context, value):
        at = value.get_mutable_value()
        at.x = x = state_port.Eval(context)
        at.finite = all_finite(x)
        at.X_WF = None
        if at.finite:
            if instance is None:
                plant.SetPositionsAndVelocities(at.context, x)
            else:
                plant.SetPositionsAndVelocities(at.context, instance, x)
            if frame is not None:
                at.X_WF = frame.CalcPoseInWorld(at.context).GetAsMatrix34()

    model = AbstractValue.Make(AtState(plant.CreateDefaultContext()))
    return system.DeclareCacheEntry(name, ValueProducer(allocate=model.Clone, calc=calc),
                                    {system.input_port_ticket(state_port.get_index())})

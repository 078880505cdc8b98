"""SkillRefiner: a skill corrected by hand while it runs, its field held in the Context.

The paper's incremental refinement (section V; docs/method.md, section 12).
:class:`SkillRefiner` records the tip while a refining grasp holds it and, at
the grasp's release, refines the field it serves
(:meth:`drake_flowfield.FlowField.refine`) in an unrestricted update: the
refined field is a new object in a new
:class:`~drake_flowfield.robot.systems.HeldField`, in the refiner's abstract
state, so a Simulator that is reset or a Context that is cloned replays the
run with its corrections. :class:`CorrectableFlowFieldCommand` is the
:class:`~drake_flowfield.robot.systems.FlowFieldCommand` whose ``field``
input the refiner feeds::

                   +--------------+ field   +--------------------+
    p_WT ----+---->| SkillRefiner |-------->|                    |--> desired_WT, ...
             |  +->|              |--+      | FlowFieldCommand   |    (every output of
             |  |  +--------------+  |      | (field_input=True) |     FlowFieldCommand)
             +--|------------------|------->|                    |
    v_WT -------|------------------|------->|                    |
                |                  |        +--------------------+
    refining ---+   (with          +--> corrections
                    refining_input=True)
"""

from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from drake_flowfield import _validate
from drake_flowfield.learning.refine import PullNotCorrection
from drake_flowfield.robot.systems.field_sampler import HeldField
from drake_flowfield.robot.systems.flow_source import FlowFieldCommand

__all__ = ["CorrectableFlowFieldCommand", "SkillRefiner", "refined_field"]


def refined_field(commanded, X, t):
    """A NEW field: ``commanded`` (a FlowField, or a wrapper of one such as a BoundedField,
    whose ``field`` attribute is the FlowField) refined by the hand path ``X`` (N, 3) [m] at
    times ``t`` (N,) [s]; the given field is not changed."""
    inner = getattr(commanded, "field", None)
    if inner is None or not hasattr(inner, "refine"):
        return copy.deepcopy(commanded).refine(X, t)
    wrapper = copy.copy(commanded)
    wrapper.field = copy.deepcopy(inner).refine(X, t)
    return wrapper


def flow_field_of(commanded):
    """The FlowField inside ``commanded`` (itself, or a wrapper's ``field``)."""
    inner = getattr(commanded, "field", None)
    return inner if inner is not None and hasattr(inner, "refine") else commanded


class SkillRefiner(LeafSystem):
    """Serves a field, refined at the release of each refining grasp by the tip's path.

    .. pydrake_system::

        name: SkillRefiner
        input_ports:
        - p_WT
        - refining (refining_input=True)
        output_ports:
        - field
        - corrections

    Every ``period`` inside a refining grasp ``[t_start, t_end)`` (given as
    ``windows``, or, with ``refining_input``, while the input ``refining`` is
    above 0.5) the tip position is appended to a record (discrete state of
    fixed size). At the release (``t_end``, or the first sample after the
    input falls) an unrestricted update refines the field by the
    record (:func:`refined_field`; a path that leaves the skill's region is a
    pull and leaves the field as it is), stores the new
    :class:`HeldField` and what was done in the abstract state, and empties
    the record. The ``field`` output is served from that state.

    Input ports
    -----------
    p_WT : (3,) measured tip position, world frame [m].
    refining : (1,) with ``refining_input``: 1 while a correcting grasp holds the tip
        (e.g. a live hand's grasp after the Correct button), else 0.

    Output ports
    ------------
    field : (abstract) :class:`HeldField`, for a FlowFieldCommand's ``field`` input.
    corrections : (abstract) tuple of dict, what each release did so far (as
        :meth:`corrections` lists them), e.g. for a display.

    Parameters
    ----------
    field : object with the field protocol
        The field served until the first correction: a FlowField, or a
        wrapper of one (a BoundedField), whose K every refined field keeps.
    windows : sequence of (float, float)
        The refining grasps' ``(t_start, t_end)`` [s], not overlapping.
    period : float, default=0.01
        Sample period of the record [s].
    refining_input : bool, default=False
        The grasps come from the ``refining`` input instead of ``windows``.
    max_duration : float, default=30.0
        With ``refining_input``: the longest correction recorded [s] (the
        record's size); beyond it the tip is no longer recorded.
    """

    def __init__(self, field, windows=(), period=0.01, *, refining_input=False,
                 max_duration=30.0):
        super().__init__()
        self._period = _validate.positive_finite(period, "period")
        windows = sorted(_validate.time_interval(a, b, f"windows[{i}]")
                         for i, (a, b) in enumerate(windows))
        if refining_input and windows:
            raise _validate.InputError("windows: give the refining grasps' times or "
                                       "refining_input=True, not both")
        for (a0, b0), (a1, _) in zip(windows, windows[1:]):
            if a1 < b0:
                raise _validate.InputError(f"windows: [{a0:g}, {b0:g}) and [{a1:g}, ...) overlap")
        self._windows = tuple(windows)
        longest = _validate.positive_finite(max_duration, "max_duration") if refining_input \
            else max([b - a for a, b in windows] or [0.0])
        n = math.ceil(longest / self._period) + 2
        self._max_samples = n
        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._refining_port = self.DeclareVectorInputPort("refining", 1) if refining_input \
            else None
        self._samples = self.DeclareDiscreteState(np.zeros(4 * n))      # rows [t, x, y, z]
        self._count = self.DeclareDiscreteState(1)
        self._was = self.DeclareDiscreteState(np.array([0.0, np.nan]))   # on, since [s]
        self._held = self.DeclareAbstractState(AbstractValue.Make(HeldField(field)))
        self._log = self.DeclareAbstractState(AbstractValue.Make(()))
        self.DeclareStateOutputPort("field", self._held)
        self.DeclareStateOutputPort("corrections", self._log)
        if windows or refining_input:
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self.Record)
        if refining_input:
            # The release is the input's fall, seen at the next sample.
            self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self.WatchRelease)
        for i, (_, t_end) in enumerate(windows):
            # A one-shot event at the release (the period is beyond any simulation).
            self.DeclarePeriodicUnrestrictedUpdateEvent(
                1e9, t_end, lambda context, state, i=i: self.Release(context, state, i))

    @property
    def windows(self):
        """The refining grasps' ``(t_start, t_end)`` [s]."""
        return self._windows

    def _in_window(self, context):
        if self._refining_port is not None:
            return bool(self._refining_port.Eval(context)[0] > 0.5)
        t = context.get_time()
        return any(a <= t < b for a, b in self._windows)

    def Record(self, context, discrete_state):
        """Append ``[t, p_WT]`` to the record inside a refining grasp."""
        t = context.get_time()
        on = self._in_window(context)
        if self._refining_port is not None:
            was = context.get_discrete_state(self._was).get_value()
            since = (was[1] if was[0] > 0.5 else t) if on else np.nan
            discrete_state.get_mutable_vector(self._was).SetFromVector([float(on), since])
        if not on:
            return
        count = int(context.get_discrete_state(self._count).GetAtIndex(0))
        if count >= self._max_samples:
            return
        p = self._p_port.Eval(context)
        if not np.all(np.isfinite(p)):
            return
        row = discrete_state.get_mutable_vector(self._samples)
        row.SetAtIndex(4 * count, t)
        for j in range(3):
            row.SetAtIndex(4 * count + 1 + j, p[j])
        discrete_state.get_mutable_vector(self._count).SetAtIndex(0, count + 1)

    def WatchRelease(self, context, state):
        """With the ``refining`` input: at its fall, the release (:meth:`Release`)."""
        was = context.get_discrete_state(self._was).get_value()
        if was[0] > 0.5 and not self._refining_port.Eval(context)[0] > 0.5:
            self.Release(context, state, None)
            state.get_mutable_discrete_state(self._was).SetFromVector([0.0, np.nan])

    def Release(self, context, state, i):
        """At a refining grasp's release: refine the field by the record (or say it was a
        pull), and empty the record."""
        count = int(context.get_discrete_state(self._count).GetAtIndex(0))
        rows = context.get_discrete_state(self._samples).get_value()[:4 * count].reshape(-1, 4)
        held = context.get_abstract_state(int(self._held)).get_value()
        log = context.get_abstract_state(int(self._log)).get_value()
        if i is None:
            t_start = float(context.get_discrete_state(self._was).GetAtIndex(1))
            t_end = context.get_time()
        else:
            t_start, t_end = self._windows[i]
        entry = {"t": [t_start, t_end], "recorded": count}
        try:
            new = refined_field(held.field, rows[:, 1:], rows[:, 0])
        except PullNotCorrection as err:
            entry.update(kind="pull", message=str(err))
        except _validate.InputError as err:
            entry.update(kind="refused", message=str(err))
        else:
            entry.update(kind="correction", **flow_field_of(new).corrections_[-1])
            entry["t"] = [t_start, t_end]
            state.get_mutable_abstract_state(int(self._held)).set_value(HeldField(new))
        state.get_mutable_abstract_state(int(self._log)).set_value(log + (entry,))
        state.get_mutable_discrete_state(self._count).SetAtIndex(0, 0)

    def held_field(self, root_context):
        """The field served now, in the diagram's ``root_context``."""
        return self.GetMyContextFromRoot(root_context).get_abstract_state(
            int(self._held)).get_value().field

    def corrections(self, root_context):
        """What each release did, in time order, in the diagram's ``root_context``: list of
        dict (``kind`` "correction", "pull" or "refused"; for a correction the skill, the arc
        fractions and the shift [m] of :meth:`drake_flowfield.FlowField.refine`)."""
        log = self.GetMyContextFromRoot(root_context).get_abstract_state(int(self._log))
        return [dict(e) for e in log.get_value()]


class CorrectableFlowFieldCommand(Diagram):
    """A :class:`FlowFieldCommand` whose field a :class:`SkillRefiner` serves and refines.

    The FlowFieldCommand's inputs (``p_WT``, ``v_WT``) and outputs (see the
    module's sketch), the refiner's ``corrections`` output and, with
    ``refining_input``, its ``refining`` input. Parameters: those of
    FlowFieldCommand, plus ``windows``, the refining grasps' ``(t_start,
    t_end)`` [s], or ``refining_input=True``: the grasps come from the input
    ``refining`` (1 while a correcting grasp holds the tip; a live hand's
    grasp after Correct). The refiner samples the tip every field period.
    """

    def __init__(self, field, period=0.01, *, windows=(), refining_input=False, **kwargs):
        Diagram.__init__(self)
        builder = DiagramBuilder()
        self._command = builder.AddSystem(FlowFieldCommand(field, period, field_input=True,
                                                           **kwargs))
        self._command.set_name("flow_field_command")
        self._refiner = builder.AddSystem(SkillRefiner(field, windows, period,
                                                       refining_input=refining_input))
        self._refiner.set_name("skill_refiner")
        builder.Connect(self._refiner.GetOutputPort("field"),
                        self._command.GetInputPort("field"))
        builder.ExportInput(self._command.GetInputPort("p_WT"), "p_WT")
        builder.ConnectInput("p_WT", self._refiner.GetInputPort("p_WT"))
        builder.ExportInput(self._command.GetInputPort("v_WT"), "v_WT")
        if refining_input:
            builder.ExportInput(self._refiner.GetInputPort("refining"), "refining")
        for i in range(self._command.num_output_ports()):
            port = self._command.get_output_port(i)
            builder.ExportOutput(port, port.get_name())
        builder.ExportOutput(self._refiner.GetOutputPort("corrections"), "corrections")
        builder.BuildInto(self)

    @property
    def refiner(self) -> SkillRefiner:
        return self._refiner

    @property
    def command(self) -> FlowFieldCommand:
        return self._command

    # The FlowFieldCommand's read-only information.
    sampler = property(lambda self: self._command.sampler)
    governor = property(lambda self: self._command.governor)
    params = property(lambda self: self._command.params)
    period = property(lambda self: self._command.period)
    anchor_period = property(lambda self: self._command.anchor_period)
    num_weights = property(lambda self: self._command.num_weights)
    max_speed = property(lambda self: self._command.max_speed)
    leash = property(lambda self: self._command.leash)
    reference_leash = property(lambda self: self._command.reference_leash)

    def reference(self, context) -> np.ndarray:
        """The reference (3,) [m] in this system's ``context``."""
        return self.GetOutputPort("p_WT_reference").Eval(context).copy()

"""FlowFieldSource: the desired tip motion of a flow field, eq. (7) of the paper.

A Diagram of two systems of one job each: a
:class:`~drake_flowfield.robot.systems.FieldSampler` (the field at the
reference, every field period) and a
:class:`~drake_flowfield.robot.systems.ReferenceGovernor` (the motion presented
between updates, the leashes, the drag and the speed bound, every anchor
period)::

                +---------------+ motion, before, activation_pair,
    p_WT --+--->|  FieldSampler |--clock, fault (Multiplexer)--------+
           |    |   (dt, 10 ms) |--> weights, fault, K_trans, D_trans |
           |    +---------------+                                   | sample
           |       ^ governor_state                                 v
           |       |             +-------------------+<-------------+
           +-------|------------>| ReferenceGovernor |--> drag
    v_WT ----------|------------>|    (h, 1 ms)      |--command--> Demultiplexers: desired_WT,
                   +-------------|                   |    p_WT_desired, v_WT_desired,
                                 +-------------------+    a_WT_desired, activation,
                                                          p_WT_reference

The laws are the pure functions of :mod:`drake_flowfield.robot._command_kernel`
over the frozen :class:`LeashParams`, :class:`DragParams` and
:class:`CommandParams`.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, Demultiplexer, Multiplexer

from drake_flowfield import _validate
from drake_flowfield.learning.safety import DEFAULT_KNEE
from drake_flowfield.robot import _command_kernel as kernel
from drake_flowfield.robot.command_params import CommandParams, DragParams, LeashParams
from drake_flowfield.robot.systems.field_sampler import FieldSampler, HeldField, check_field
from drake_flowfield.robot.systems.reference_governor import (COMMAND, GOVERNOR_STATE,
                                                              SAMPLE_SIZES, ReferenceGovernor)

__all__ = ["CommandParams", "DragParams", "FlowFieldCommand", "FlowFieldSource", "LeashParams",
           "LEASH", "REFERENCE_LEASH", "REFERENCE_MEMORY", "DRAG_ONSET", "DRAG_SPEED",
           "DRAG_TIME", "LEASH_KNEE", "LEASH_TIME", "anchor_divisor", "drag", "leashed"]

_LEASH_DEFAULTS, _DRAG_DEFAULTS = LeashParams(), DragParams()
#: The defaults of :class:`LeashParams` and :class:`DragParams` (the one place they are set).
LEASH = _LEASH_DEFAULTS.leash
REFERENCE_LEASH = _LEASH_DEFAULTS.reference_leash
REFERENCE_MEMORY = _LEASH_DEFAULTS.reference_memory
LEASH_KNEE = _LEASH_DEFAULTS.speed_knee
LEASH_TIME = _LEASH_DEFAULTS.knee_time
DRAG_ONSET = _DRAG_DEFAULTS.onset
DRAG_SPEED = _DRAG_DEFAULTS.speed
DRAG_TIME = _DRAG_DEFAULTS.time


def anchor_divisor(period: float, anchor_period: float):
    """n if ``anchor_period`` [s] divides ``period`` [s] into n >= 1 whole steps, else None."""
    n = round(period / anchor_period)
    return int(n) if n >= 1 and abs(n * anchor_period - period) <= 1e-9 * period else None


def drag(p_WT, p_reference, reference_leash: float, v_WT,
         params: DragParams = _DRAG_DEFAULTS) -> list:
    """How hard the tip drags the reference: ``s u`` (3 floats) [-]
    (:func:`drake_flowfield.robot._command_kernel.drag`)."""
    out = np.empty(3)
    kernel.call("drag", np.asarray(p_WT, dtype=float), np.asarray(p_reference, dtype=float),
                float(reference_leash), np.asarray(v_WT, dtype=float), params.onset,
                params.speed, out)
    return out.tolist()


def leashed(p_WT, p_desired, leash: float) -> np.ndarray:
    """``p_desired`` (3,) [m] moved to within ``leash`` [m] of the tip ``p_WT`` (3,) [m]
    (``p_WT`` if ``p_desired`` is not finite;
    :func:`drake_flowfield.robot._command_kernel.leashed`)."""
    out = np.empty(3)
    p, q = (np.asarray(x, dtype=float).reshape(3) for x in (p_WT, p_desired))
    kernel.call("leashed", p[0], p[1], p[2], q[0], q[1], q[2], float(leash), out)
    return out


class FlowFieldCommand(Diagram):
    """The desired tip motion of a flow field, anchored on the measured tip within a leash.

    .. pydrake_system::

        name: FlowFieldCommand
        input_ports:
        - p_WT
        - v_WT
        - field (field_input=True)
        output_ports:
        - desired_WT
        - p_WT_desired
        - v_WT_desired
        - a_WT_desired
        - p_WT_reference
        - weights
        - activation
        - fault
        - drag
        - K_trans (gains given)
        - D_trans (gains given)

    Every field period dt the :class:`FieldSampler` evaluates the field at
    the reference (eq. 1 and docs/method.md, section 4); every anchor period
    h the :class:`ReferenceGovernor` re-anchors eq. (7) on the measured tip
    within the leash l, towards the reference, which runs on along the field
    until the tip is the reference leash r from it (docs/method.md, section
    11). So a push that moves the tip less than r is undone by the stiffness
    (pulling with at most ``K (l + h |v_d|)``), and a hand that moves it
    farther drags the reference r behind. ``leash=0`` is the paper's eq. (7)
    anchored on the tip. After a faulty update the anchor is the measured tip
    until a good one. Under a speed bound the presented velocity and the
    mean velocity at which the desired position leaves its anchor are at
    most the bound, and the leash shrinks above its knee.

    Every output is at the context's time.

    Input ports
    -----------
    p_WT : (3,) measured tip position, world frame [m].
    v_WT : (3,) measured tip velocity, world frame [m/s] (for the drag; not
        connected: no drag).
    field : (abstract) with ``field_input=True``: the
        :class:`~drake_flowfield.robot.systems.field_sampler.HeldField` the
        sampler evaluates (e.g. a skill refined while it runs, held in the
        state of the system that refines it); otherwise a constant source
        inside holds ``field``.

    Output ports
    ------------
    desired_WT : (9,) ``[p; v; a]`` desired [m, m/s, m/s^2].
    p_WT_desired, v_WT_desired, a_WT_desired : (3,) each, now.
    p_WT_reference : (3,) the reference now [m].
    weights : (K,) the field's weights at the reference [-].
    activation : (1,) the activation in [0, 1], continuous in time, one field period late.
    fault : (1,) 1.0 while the last update was faulty.
    drag : (3,) how hard the tip drags the reference, ``s u`` [-] (:func:`drag`).
    K_trans, D_trans : (9,) each, with ``gains``: 3 x 3 row-major [N/m], [N s/m].

    Parameters
    ----------
    field : object with the field protocol
        ``n_components_``, optional ``dim_`` (3), ``velocity(x)``,
        ``acceleration(x, xdot)``, ``weights(x)``.
    period : float, default=0.01
        Field update period dt [s].
    p_WT_initial : array, shape (3,), optional
        The anchor before the first update (default the origin); the field is
        probed there.
    gains : CovarianceGains, optional
        Adds ``K_trans`` and ``D_trans``.
    anchor_period : float, optional
        h [s], dt divided by a whole number (default dt).
    activation : {"smoothstep", "linear", "constant"}, default="smoothstep"
    activation_full : float or "auto", default="auto"
    max_speed : float, optional
        Bound on the presented speed [m/s]; default the field's own
        ``max_speed`` (a BoundedField), else none. The leash's knee is the
        field's ``knee`` (a BoundedField's), else the default one.
    leash, reference_leash, reference_memory : float
        :class:`LeashParams` (defaults :data:`LEASH`, :data:`REFERENCE_LEASH`
        [m], :data:`REFERENCE_MEMORY` [s]); None for a leash is 0.
    sampler_factory : callable, optional
        ``sampler_factory(field, params, **kwargs)`` builds the sampler
        (default :class:`FieldSampler`; e.g. one that models skipped updates).
    field_input : bool, default=False
        Export the sampler's ``field`` input (the field then comes from the
        diagram around; ``field`` is the model value and is probed at
        ``p_WT_initial``).
    """

    def __init__(self, field, period=0.01, *, p_WT_initial=None, gains=None, anchor_period=None,
                 activation="smoothstep", activation_full="auto", max_speed=None, leash=LEASH,
                 reference_leash=REFERENCE_LEASH, reference_memory=REFERENCE_MEMORY,
                 sampler_factory=None, field_input=False):
        Diagram.__init__(self)
        check_field(field)
        period = _validate.positive_finite(period, "period")
        h = period
        if anchor_period is not None:
            h = _validate.positive_finite(anchor_period, "anchor_period")
            n = anchor_divisor(period, h)
            if n is None:
                raise _validate.InputError(
                    f"anchor_period: {h} s must divide the field period {period} s into a "
                    "whole number of anchor periods")
            h = period / n
        # One speed bound: the field's saturation (a BoundedField) and the governor's clip
        # and leash share its speed and its knee.
        if max_speed is None:
            max_speed = getattr(field, "max_speed", None)
        max_speed = None if max_speed is None else \
            _validate.positive_finite(max_speed, "max_speed")
        leashes = LeashParams(leash=0.0 if leash is None else leash,       # (checked there)
                              reference_leash=0.0 if reference_leash is None else reference_leash,
                              reference_memory=reference_memory,
                              speed_knee=getattr(field, "knee", DEFAULT_KNEE))
        self._params = CommandParams(period, h, max_speed, leashes)
        builder = DiagramBuilder()
        factory = sampler_factory or FieldSampler
        self._sampler = builder.AddSystem(factory(field, self._params, p_WT_initial=p_WT_initial,
                                                  gains=gains, activation=activation,
                                                  activation_full=activation_full))
        self._sampler.set_name("field_sampler")
        self._governor = builder.AddSystem(ReferenceGovernor(self._params,
                                                             p_WT_initial=p_WT_initial))
        self._governor.set_name("reference_governor")
        mux = builder.AddSystem(Multiplexer([n for _, n in SAMPLE_SIZES]))
        mux.set_name("sample")
        for i, (name, _) in enumerate(SAMPLE_SIZES):
            builder.Connect(self._sampler.GetOutputPort(name), mux.get_input_port(i))
        builder.Connect(mux.get_output_port(), self._governor.GetInputPort("sample"))
        governor_state = builder.AddSystem(Multiplexer([n for _, n in GOVERNOR_STATE]))
        governor_state.set_name("governor_state")
        for i, (name, _) in enumerate(GOVERNOR_STATE):
            builder.Connect(self._governor.GetOutputPort(name), governor_state.get_input_port(i))
        builder.Connect(governor_state.get_output_port(),
                        self._sampler.GetInputPort("governor_state"))
        builder.ExportInput(self._sampler.GetInputPort("p_WT"), "p_WT")
        builder.ConnectInput("p_WT", self._governor.GetInputPort("p_WT"))
        builder.ExportInput(self._governor.GetInputPort("v_WT"), "v_WT")
        if field_input:
            builder.ExportInput(self._sampler.GetInputPort("field"), "field")
        else:
            held = builder.AddSystem(ConstantValueSource(AbstractValue.Make(HeldField(field))))
            held.set_name("field")
            builder.Connect(held.get_output_port(), self._sampler.GetInputPort("field"))
        # The governor's command computed once per instant, split in C++: desired_WT (its
        # first 9) and each of the parts.
        command = self._governor.GetOutputPort("command")
        sizes = [n for _, n in COMMAND]
        n_desired = sum(sizes[:3])                 # p, v, a desired
        desired = builder.AddSystem(Demultiplexer([n_desired, sum(sizes) - n_desired]))
        desired.set_name("desired")
        builder.Connect(command, desired.get_input_port())
        builder.ExportOutput(desired.get_output_port(0), "desired_WT")
        parts = builder.AddSystem(Demultiplexer(sizes))
        parts.set_name("command_parts")
        builder.Connect(command, parts.get_input_port())
        part = {name: parts.get_output_port(i) for i, (name, _) in enumerate(COMMAND)}
        for name in ("p_WT_desired", "v_WT_desired", "a_WT_desired", "p_WT_reference"):
            builder.ExportOutput(part[name], name)
        builder.ExportOutput(self._sampler.GetOutputPort("weights"), "weights")
        builder.ExportOutput(part["activation"], "activation")
        builder.ExportOutput(self._sampler.GetOutputPort("fault"), "fault")
        builder.ExportOutput(self._governor.GetOutputPort("drag"), "drag")
        if gains is not None:
            for name in ("K_trans", "D_trans"):
                builder.ExportOutput(self._sampler.GetOutputPort(name), name)
        builder.BuildInto(self)

    # ----------------------------------------------------------------- info
    @property
    def sampler(self) -> FieldSampler:
        """The FieldSampler inside."""
        return self._sampler

    @property
    def governor(self) -> ReferenceGovernor:
        """The ReferenceGovernor inside."""
        return self._governor

    @property
    def params(self) -> CommandParams:
        """The periods, the speed bound and the leashes."""
        return self._params

    @property
    def period(self) -> float:
        """The field update period dt [s]."""
        return self._params.period

    @property
    def anchor_period(self) -> float:
        """The period h [s] at which the desired position is re-anchored."""
        return self._params.anchor_period

    @property
    def num_weights(self) -> int:
        """K, the size of the ``weights`` output."""
        return self._sampler.num_weights

    @property
    def max_speed(self):
        """The bound on the presented speed [m/s], or None."""
        return self._params.max_speed

    @property
    def leash(self) -> float:
        """The largest distance of the anchor from the measured tip [m] (0: on the tip)."""
        return self._params.leash.leash

    @property
    def reference_leash(self) -> float:
        """The reference leash in force [m] (the leash where the reference is not apart)."""
        return self._params.leash.effective_reference_leash

    def reference(self, context) -> np.ndarray:
        """The reference (3,) [m] in this system's ``context``."""
        return self.GetOutputPort("p_WT_reference").Eval(context).copy()


#: The name the builders, scenarios and logs have always used.
FlowFieldSource = FlowFieldCommand

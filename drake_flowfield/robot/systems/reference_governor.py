"""ReferenceGovernor: the desired motion between field updates, on its leashes (eq. 7)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_flowfield import _validate
from drake_flowfield.robot import _command_kernel as kernel

__all__ = ["ReferenceGovernor", "SAMPLE_SIZES", "GOVERNOR_STATE", "COMMAND"]

#: The sampler's groups the governor reads, in the order of its ``sample`` input.
SAMPLE_SIZES = kernel.SAMPLE
#: The governor's groups the sampler reads, in the order of its ``governor_state`` input.
GOVERNOR_STATE = (("reference", 3), ("anchor", 4), ("leashes", 2))
#: The parts of its ``command`` output, in order: the ports FlowFieldCommand exports.
COMMAND = (("p_WT_desired", 3), ("v_WT_desired", 3), ("a_WT_desired", 3), ("activation", 1),
           ("p_WT_reference", 3))
_ZERO3 = np.zeros(3)


class ReferenceGovernor(LeafSystem):
    """The desired tip motion presented between field updates, anchored within a leash.

    .. pydrake_system::

        name: ReferenceGovernor
        input_ports:
        - p_WT
        - v_WT
        - sample
        output_ports:
        - command
        - drag
        - reference
        - anchor
        - leashes

    At every anchor time ``t_j`` (a multiple of the anchor period h, which
    divides the field period dt) it re-anchors eq. (7) on the measured tip
    (:func:`~drake_flowfield.robot._command_kernel.governor_step`): the
    reference (where the field is evaluated) runs on along the sampled
    motion until the tip is its reference leash away; the position anchor
    ``p_a`` is within the leash of the tip towards the reference; from it
    the desired position advances with the motion presented at the anchor
    time::

        p_d(t) = p_a + (t - t_j) w,   w = v_d(t_j) + (t - t_j) a_d(t_j) / 2
        v_d(t) = v_k + (t - t_k) a_k + b(t) dv,   a_d(t) = a_k + b(t) da

    with ``b`` the C2 fade of the blend ``[dv, da]`` from what was presented
    before the last field update, the velocity and ``w`` clipped to the speed
    bound (:func:`~drake_flowfield.robot._command_kernel.command_at`). The
    drag ``s u`` (``|s u| <= 1``) says how hard a hand moving the tip away
    from the reference drags it, eased over at least the drag time. Under
    the speed bound the leash shrinks above its knee.

    Its state, in named groups: ``reference`` (3) [m], ``anchor`` (4)
    ``[p_a (3) [m], t_j [s]]``, ``leashes`` (2) ``[reference leash [m],
    leash factor [-]]``, ``drag`` (3) [-].

    Input ports
    -----------
    p_WT : (3,) measured tip position, world frame [m].
    v_WT : (3,) measured tip velocity, world frame [m/s] (for the drag; not
        connected: no drag).
    sample : (23,) the :class:`FieldSampler`'s ``motion``, ``before``,
        ``activation_pair``, ``clock`` and ``fault``, stacked (:data:`SAMPLE_SIZES`).

    Output ports
    ------------
    command : (13,) at the context's time, the parts :data:`COMMAND` (one output, split by
        a Demultiplexer in :class:`~drake_flowfield.robot.systems.FlowFieldCommand`):
        ``p_WT_desired``, ``v_WT_desired``, ``a_WT_desired`` (3 each) [m, m/s, m/s^2],
        ``activation`` (1) in [0, 1], interpolated over the field period from the
        previous update's to the last's, and ``p_WT_reference`` (3) the reference [m].
    drag : (3,) ``s u`` [-], zero after a faulty update, while blind and
        without a reference apart from the desired position.
    reference, anchor, leashes : (3,), (4,), (2,) its state groups, for the sampler
        (:data:`GOVERNOR_STATE`, stacked by a Multiplexer into its ``governor_state``).

    Parameters
    ----------
    params : CommandParams
    p_WT_initial : array, shape (3,), optional
        Where the anchors start before the initialisation (default the origin).
    """

    def __init__(self, params, *, p_WT_initial=None):
        super().__init__()
        self._params = params
        self._vector = params.vector()
        self._per_update = int(round(params.period / params.anchor_period))
        p0 = np.zeros(3) if p_WT_initial is None else \
            _validate.vector(p_WT_initial, "p_WT_initial", 3)
        self._p_port = self.DeclareVectorInputPort("p_WT", 3)
        self._v_port = self.DeclareVectorInputPort("v_WT", 3)
        self._sample_port = self.DeclareVectorInputPort(
            "sample", sum(n for _, n in SAMPLE_SIZES))
        groups = (("reference", p0), ("anchor", np.concatenate([p0, [0.0]])),
                  ("leashes", [params.leash.effective_reference_leash, 1.0]),
                  ("drag", np.zeros(3)))
        self._groups = [self.DeclareDiscreteState(np.asarray(x0, dtype=float))
                        for _, x0 in groups]
        self._index = dict(zip((name for name, _ in groups), self._groups))
        self.DeclareInitializationDiscreteUpdateEvent(self._Initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(params.anchor_period, 0.0, self._Step)
        for name in ("drag", "reference", "anchor", "leashes"):
            self.DeclareStateOutputPort(name, self._index[name])
        now = {self.discrete_state_ticket(self._index["anchor"]),
               self.discrete_state_ticket(self._index["reference"]), self.time_ticket(),
               self.input_port_ticket(self._sample_port.get_index())}
        self.DeclareVectorOutputPort("command", sum(n for _, n in COMMAND), self._CalcCommand,
                                     prerequisites_of_calc=now)

    @property
    def params(self):
        """The CommandParams."""
        return self._params

    # ---------------------------------------------------------------- update
    def _Update(self, context, discrete_state, initializing):
        p = self._p_port.Eval(context)
        v_connected = self._v_port.HasValue(context)
        v = self._v_port.Eval(context) if v_connected else _ZERO3
        t = context.get_time()
        tick = initializing or \
            int(round(t / self._params.anchor_period)) % self._per_update == 0
        x = [discrete_state.get_mutable_value(i) for i in self._groups]
        kernel.call("governor_step_on_sample", p, v, v_connected, t, initializing, tick,
                    self._sample_port.Eval(context), *x, self._vector)

    def _Initialize(self, context, discrete_state):
        self._Update(context, discrete_state, True)

    def _Step(self, context, discrete_state):
        self._Update(context, discrete_state, False)

    # --------------------------------------------------------------- outputs
    def _CalcCommand(self, context, output):
        """[p_d, v_d, a_d, activation, p_r] (13,) at the context's time
        (:func:`~drake_flowfield.robot._command_kernel.command_on_sample`)."""
        state = context.get_discrete_state()
        kernel.call("command_on_sample", state.value(self._index["anchor"]),
                    state.value(self._index["reference"]), self._sample_port.Eval(context),
                    context.get_time(), self._vector, output.get_mutable_value())

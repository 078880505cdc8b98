"""Fault models for closed-loop tests: sensor noise and NaN samples, skipped field updates.

Each keeps its state in its Context (the noise table is fixed at
construction), so a faulty closed loop is as reproducible as a sound one.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_flowfield.robot.systems import FieldSampler, FlowFieldSource


class StateFaultInjector(LeafSystem):
    """Measured state = true state + sampled Gaussian noise, or NaN in a time window.

    Input ``state`` (14,) [q; v] of the plant; output ``measured_state`` (14,).
    The noise ``N(0, std_q)`` on q [rad] and ``N(0, std_v)`` on v [rad/s] is
    drawn every ``period`` [s] and held between draws: the draws come from a
    generator seeded with ``seed``, all made at construction (a fixed table,
    ``duration`` long), so the sample in use, the discrete state, is all
    there is to the injector's state. During ``[t_nan[0], t_nan[1])`` every
    output entry is NaN.
    """

    def __init__(self, nq, nv, *, std_q=0.0, std_v=0.0, period=1e-3, t_nan=None, seed=0,
                 duration=10.0):
        super().__init__()
        self._n = nq + nv
        self._std = np.concatenate([np.full(nq, std_q), np.full(nv, std_v)])
        self._period = period
        self._t_nan = t_nan
        self._in = self.DeclareVectorInputPort("state", self._n)
        self._noise = self.DeclareDiscreteState(self._n)
        if np.any(self._std > 0):
            n_draws = int(np.ceil(duration / period)) + 1
            self._draws = np.random.default_rng(seed).standard_normal((n_draws, self._n))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self.UpdateNoise)
        self.DeclareVectorOutputPort("measured_state", self._n, self.CalcMeasured)

    def UpdateNoise(self, context, discrete_state):
        k = int(round(context.get_time() / self._period))
        discrete_state.get_mutable_vector(self._noise).SetFromVector(self._std * self._draws[k])

    def CalcMeasured(self, context, output: BasicVector):
        t = context.get_time()
        if self._t_nan is not None and self._t_nan[0] <= t < self._t_nan[1]:
            output.SetFromVector(np.full(self._n, np.nan))
            return
        x = self._in.Eval(context)
        output.SetFromVector(x + context.get_discrete_state(self._noise).get_value())


def faulty_sensors(*, std_q=0.0, std_v=0.0, t_nan=None):
    """A measurement model for BuildArmDiagram: plant state -> noise -> NaN window.

    The controller reads the result as its estimated state, and the tip state
    the field is evaluated at is computed from it (NaN during the window).
    """
    def measurement(builder, state):
        nx = state.size()
        noisy = builder.AddSystem(StateFaultInjector(nx // 2, nx // 2, std_q=std_q,
                                                     std_v=std_v))
        builder.Connect(state, noisy.get_input_port(0))
        nan = builder.AddSystem(StateFaultInjector(nx // 2, nx // 2, t_nan=t_nan))
        builder.Connect(noisy.GetOutputPort("measured_state"), nan.get_input_port(0))
        return nan.GetOutputPort("measured_state")
    return measurement


class SkippingFieldSampler(FieldSampler):
    """A FieldSampler whose updates at the given times do not happen (state kept).

    How many were skipped is discrete state (:meth:`skipped`).
    """

    def __init__(self, field, params, skip_times, **kwargs):
        super().__init__(field, params, **kwargs)
        self._skip_times = np.asarray(skip_times, dtype=float)
        self._skipped = self.DeclareDiscreteState(1)

    def Update(self, context, discrete):
        t = context.get_time()
        if self._skip_times.size and np.min(np.abs(self._skip_times - t)) < 1e-7:
            count = discrete.get_mutable_vector(self._skipped)
            count.SetAtIndex(0, count.GetAtIndex(0) + 1.0)
            return                    # the new state starts as a copy of the old: kept
        super().Update(context, discrete)

    def skipped(self, root_context) -> int:
        """How many updates were skipped, in the diagram's ``root_context``."""
        context = self.GetMyContextFromRoot(root_context)
        return int(context.get_discrete_state(self._skipped).GetAtIndex(0))


def skipping_source_factory(skip_times=()):
    """A source factory for BuildArmDiagram whose field updates at ``skip_times`` [s] do
    not happen (:class:`SkippingFieldSampler`; none skipped for an empty list)."""
    def sampler(field, params, **kwargs):
        return SkippingFieldSampler(field, params, skip_times, **kwargs)

    def factory(field, period, **kwargs):
        return FlowFieldSource(field, period, sampler_factory=sampler, **kwargs)
    return factory

"""The field a source evaluates is an input of the sampler, held in the Context."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from drake_flowfield import FlowField
from drake_flowfield._validate import InputError
from drake_flowfield.robot.systems import FlowFieldCommand, HeldField


def _circle(radius, K=4, turn=1.0):
    t = np.linspace(0.0, 2.0 * np.pi, 200)
    X = np.column_stack([0.8 + 0.0 * t, radius * np.cos(t), 0.4 + radius * np.sin(t)])
    V = turn * np.column_stack([0.0 * t, -radius * np.sin(t), radius * np.cos(t)])
    return FlowField(K, "gated", random_state=0).fit(X, V)


def _source_at(field, held, p):
    source = FlowFieldCommand(field, p_WT_initial=p, field_input=True)
    context = source.CreateDefaultContext()
    source.GetInputPort("p_WT").FixValue(context, p)
    source.GetInputPort("v_WT").FixValue(context, np.zeros(3))
    source.GetInputPort("field").FixValue(context, AbstractValue.Make(HeldField(held)))
    return source, context


def test_the_sampler_evaluates_the_field_it_is_given():
    small, large = _circle(0.10), _circle(0.10, turn=-1.0)
    p = np.array([0.8, 0.11, 0.4])
    for held in (small, large):
        source, context = _source_at(small, held, p)
        Simulator(source, context).Initialize()
        motion = source.sampler.GetOutputPort("motion").Eval(
            source.sampler.GetMyContextFromRoot(context))
        np.testing.assert_allclose(motion[3:6], held.velocity(p), rtol=0, atol=1e-12)
    assert np.linalg.norm(small.velocity(p) - large.velocity(p)) > 0.1   # (they differ)


def test_a_held_field_of_another_size_is_refused():
    source, context = _source_at(_circle(0.10, K=4), _circle(0.10, K=5), np.array([0.8, 0.1, 0.4]))
    with pytest.raises(InputError, match="5 components, the sampler 4"):
        Simulator(source, context).Initialize()


def test_copies_of_a_context_share_the_held_field():
    held = HeldField(_circle(0.10))
    assert copy.deepcopy(held) is held
    value = AbstractValue.Make(held)
    assert value.Clone().get_value().field is held.field

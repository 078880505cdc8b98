"""Every public System lists in its ``pydrake_system`` block exactly the ports it declares."""

from __future__ import annotations

import re

import numpy as np
import pytest

from drake_flowfield.learning.fields import CircleField
from drake_flowfield.learning.stiffness import CovarianceGains
from drake_flowfield.robot.command_params import CommandParams
from drake_flowfield.robot.diagram import MakeArmDiagram
from drake_flowfield.robot.systems import (FieldSampler, FlowFieldCommand, ImpedanceController,
                                           ReferenceGovernor, TipStateSource)


def documented(cls):
    """(inputs, outputs) named in the class's ``pydrake_system`` block, each with its
    condition in parentheses, if any (e.g. "gains given")."""
    block = cls.__doc__.split(".. pydrake_system::")[1]
    ports = {"input_ports": {}, "output_ports": {}}
    current = None
    for line in block.splitlines()[1:]:
        stripped = line.strip()
        if stripped in ("input_ports:", "output_ports:"):
            current = ports[stripped[:-1]]
        elif stripped.startswith("- ") and current is not None:
            m = re.match(r"- (\w+)\s*(?:\((.*)\))?$", stripped)
            current[m.group(1)] = m.group(2)
        elif stripped and not stripped.startswith("name:") and current is not None:
            break
    return ports["input_ports"], ports["output_ports"]


def declared(system):
    return ({system.get_input_port(i).get_name() for i in range(system.num_input_ports())},
            {system.get_output_port(i).get_name() for i in range(system.num_output_ports())})


def _field():
    return CircleField([0.8, 0.0, 0.4], [1.0, 0.0, 0.0], 0.1, 0.1)


def test_the_source_and_its_parts_declare_what_they_document():
    from drake_flowfield import FlowField

    t = np.linspace(0.0, 2.0 * np.pi, 200)
    X = np.column_stack([0.8 + 0.0 * t, 0.1 * np.cos(t), 0.4 + 0.1 * np.sin(t)])
    V = np.column_stack([0.0 * t, -0.1 * np.sin(t), 0.1 * np.cos(t)])
    field = FlowField(4, "gated").fit(X, V)
    params = CommandParams(0.01, 0.001)
    for system, cls, given in (
            (FlowFieldCommand(field), FlowFieldCommand, ()),
            (FlowFieldCommand(field, gains=CovarianceGains(field)), FlowFieldCommand,
             ("gains given",)),
            (FlowFieldCommand(field, field_input=True), FlowFieldCommand, ("field_input=True",)),
            (FieldSampler(field, params), FieldSampler, ()),
            (FieldSampler(field, params, gains=CovarianceGains(field)), FieldSampler,
             ("gains given",)),
            (ReferenceGovernor(params), ReferenceGovernor, ())):
        inputs, outputs = documented(cls)
        want_in = {name for name, cond in inputs.items() if cond is None or cond in given}
        want_out = {name for name, cond in outputs.items() if cond is None or cond in given}
        assert declared(system) == (want_in, want_out), cls.__name__


def test_the_controller_and_the_tip_declare_what_they_document():
    built = MakeArmDiagram(_field())
    inputs, outputs = documented(ImpedanceController)
    assert declared(built.systems["controller"]) == (set(inputs), set(outputs))
    inputs, outputs = documented(TipStateSource)
    assert declared(built.systems["tip"]) == (set(inputs), set(outputs))


@pytest.mark.parametrize("cls", [FlowFieldCommand, FieldSampler, ReferenceGovernor,
                                 ImpedanceController, TipStateSource])
def test_every_block_names_its_system(cls):
    assert f"name: {cls.__name__}" in cls.__doc__


def test_the_refiner_declares_what_it_documents():
    from drake_flowfield.robot.systems.refiner import SkillRefiner

    field = _field()
    assert "name: SkillRefiner" in SkillRefiner.__doc__
    inputs, outputs = documented(SkillRefiner)
    for system, given in ((SkillRefiner(field, [(1.0, 2.0)]), ()),
                          (SkillRefiner(field, refining_input=True), ("refining_input=True",))):
        want_in = {name for name, cond in inputs.items() if cond is None or cond in given}
        assert declared(system) == (want_in, set(outputs))


def test_the_refiner_and_the_live_systems_declare_what_they_document():
    from pydrake.geometry import Meshcat

    from drake_flowfield.robot.live import LiveDisplay, MeshcatHandTeleop
    from drake_flowfield.robot.live_correction import CorrectionDisplay
    from drake_flowfield.robot.systems.refiner import SkillRefiner

    meshcat = Meshcat(0)
    for system, cls, given in (
            (SkillRefiner(_field(), [(1.0, 2.0)]), SkillRefiner, ()),
            (SkillRefiner(_field(), refining_input=True), SkillRefiner,
             ("refining_input=True",)),
            (MeshcatHandTeleop(meshcat, [0.6, 0.0, 0.5], [0.3, -0.4, 0.1], [0.8, 0.4, 0.9]),
             MeshcatHandTeleop, ()),
            (LiveDisplay(meshcat, 4), LiveDisplay, ()),
            (CorrectionDisplay(meshcat), CorrectionDisplay, ())):
        inputs, outputs = documented(cls)
        want_in = {name for name, cond in inputs.items() if cond is None or cond in given}
        want_out = {name for name, cond in outputs.items() if cond is None or cond in given}
        assert declared(system) == (want_in, want_out), cls.__name__
        assert f"name: {cls.__name__}" in cls.__doc__

"""The diagram builders: configuration as data, the keyword form, named ports (few diagrams)."""

import numpy as np
import pytest

from drake_flowfield.learning.fields import CircleField
from drake_flowfield.robot.arm import WAM_BOARD
from drake_flowfield.robot.diagram import (
    ArmConfig,
    ArmDiagram,
    ArmDiagramConfig,
    BuildArmDiagram,
    ControlConfig,
    HumanConfig,
    MakeArmDiagram,
    initial_context,
    simulate,
)
from drake_flowfield.robot.systems import PushSegment

CENTER = np.array([WAM_BOARD.drawing_x, 0.0, WAM_BOARD.center[2]])


def _field():
    return CircleField(CENTER, [1.0, 0.0, 0.0], 0.1, 0.1, gain=5.0)


@pytest.fixture(scope="module")
def both_forms():
    """The same loop from MakeArmDiagram's keywords and from an ArmDiagramConfig."""
    push = PushSegment(0.05, 0.15, [0.0, 5.0, 0.0])
    by_keywords = MakeArmDiagram(_field(), segments=[push], human_frame="forearm_link",
                                 controller=dict(K_trans=1200.0), log_period=0.005)
    config = ArmDiagramConfig(
        arm=ArmConfig(),
        control=ControlConfig(controller=dict(K_trans=1200.0)),
        human=HumanConfig(segments=[push], frame="forearm_link"),
        log_period=0.005)
    return by_keywords, BuildArmDiagram(config, _field())


def test_keywords_and_config_build_the_same_loop(both_forms):
    by_keywords, by_config = both_forms
    assert isinstance(by_config, ArmDiagram)
    names = [sorted(s.get_name() for s in b.diagram.GetSystems()) for b in both_forms]
    assert names[0] == names[1]
    assert sorted(by_config.systems) == ["controller", "human", "source", "tip"]
    a, b = (simulate(built, 0.2) for built in both_forms)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert {"t", "q", "v", "p_WT", "v_WT", "p_WT_desired", "v_WT_desired", "a_WT_desired",
            "weights", "source_fault", "tau", "fault", "f_human", "grasping", "p_WH",
            "activation", "power", "energy", "p_WT_reference", "drag"} <= a.keys()
    assert np.abs(a["f_human"]).max() == pytest.approx(5.0)


def test_exported_outputs_are_named_system_dot_port(both_forms):
    built = both_forms[1]
    assert set(built.exported) == {"plant.state", "tip.p_WT", "tip.v_WT", "tip_true.p_WT",
                                   "tip_true.v_WT", "controller.actuation",
                                   "controller.fault", "controller.power",
                                   "controller.energy", "source.weights", "source.fault",
                                   "source.activation", "source.desired_WT",
                                   "source.p_WT_reference", "source.drag", "human.f_human_W",
                                   "human.grasping", "human.p_WH", "scene_graph.query"}
    context = initial_context(built)
    p_WT = built.diagram.GetOutputPort("tip.p_WT").Eval(context)
    np.testing.assert_allclose(p_WT, built.tip_frame.CalcPoseInWorld(
        built.plant.GetMyContextFromRoot(context)).translation(), atol=1e-15)
    # Without a measurement model the measured tip is the plant's own.
    for name in ("p_WT", "v_WT"):
        np.testing.assert_array_equal(built.diagram.GetOutputPort(f"tip_true.{name}").Eval(context),
                                      built.diagram.GetOutputPort(f"tip.{name}").Eval(context))
    x = built.diagram.GetOutputPort("plant.state").Eval(context)
    np.testing.assert_array_equal(x[:7], built.q0)


def test_ports_use_drakes_names_and_one_name_per_signal(both_forms):
    built = both_forms[1]
    ctrl, source = built.systems["controller"], built.systems["source"]
    inputs = {ctrl.get_input_port(i).get_name() for i in range(ctrl.num_input_ports())}
    outputs = {ctrl.get_output_port(i).get_name() for i in range(ctrl.num_output_ports())}
    assert inputs == {"estimated_state", "desired_WT", "K_trans", "D_trans", "activation", "drag"}
    context = ctrl.GetMyContextFromRoot(built.diagram.CreateDefaultContext())
    connected = {name for name in inputs if ctrl.GetInputPort(name).HasValue(context)}
    assert connected == {"estimated_state", "desired_WT", "activation", "drag"}   # K, D constant
    assert outputs == {"actuation", "fault", "power", "energy", "p_WT", "v_WT"}
    point = built.diagram.GetSubsystemByName("human_point")
    assert point.HasOutputPort("p_WH") and point.HasOutputPort("v_WH")
    assert built.systems["human"].HasInputPort("p_WH")
    assert not source.HasOutputPort("K_trans")          # constant gains: no gain outputs


def test_config_errors_name_the_setting():
    with pytest.raises(ValueError, match="p_WT_hold"):
        BuildArmDiagram(ArmDiagramConfig(control=ControlConfig(p_WT_hold="initial")), _field())
    with pytest.raises(ValueError, match="covariance_gains"):
        BuildArmDiagram(ArmDiagramConfig(control=ControlConfig(covariance_gains={})))
    with pytest.raises(ValueError, match="log_period"):
        BuildArmDiagram(ArmDiagramConfig(log_period=0.0))
    with pytest.raises(ValueError, match="tip_frame"):
        BuildArmDiagram(ArmDiagramConfig(arm=ArmConfig(tip_frame="nowhere")))
    with pytest.raises(ValueError, match="context"):
        simulate(None, 1.0, q0=np.zeros(7), context=object())


def test_a_diagram_composed_in_python_is_bounded_as_a_scenario_is():
    """MakeArmDiagram and BuildArmDiagram command a field under the scenarios' 0.25 m/s bound
    unless asked for none; a field with a bound of its own keeps it."""
    from drake_flowfield.learning.safety import DEFAULT_MAX_SPEED, BoundedField

    field = _field()
    made = MakeArmDiagram(field)
    assert made.systems["source"].max_speed == DEFAULT_MAX_SPEED == 0.25
    assert BuildArmDiagram(ArmDiagramConfig(), field).systems["source"].max_speed == 0.25
    assert MakeArmDiagram(field, max_speed=0.0).systems["source"].max_speed is None
    own = MakeArmDiagram(BoundedField(field, max_speed=0.1))
    assert own.systems["source"].max_speed == 0.1

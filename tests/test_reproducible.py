"""The closed loop is reproducible from its Context: reset, cloned, with faults and variable gains.

No system keeps state outside its Context, so simulating a context, resetting
it to its initial value and simulating again gives the same logs bit for bit;
so does a clone of the initial context, and a clone taken midway and run on.
The loop here has every stateful part: the field's source with covariance
gains (variable gains into the controller), a scripted hand that grasps the
tip, sensor noise, a NaN in the measured state and a skipped field update.
And a run whose skill is refined by a correction while it runs (its field in the
refiner's state). Three diagrams only (Python LeafSystems are not freed in Drake 1.51).
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_flowfield.robot.arm import WamPenIK
from drake_flowfield.robot.diagram import (
    ArmConfig,
    ArmDiagramConfig,
    BuildArmDiagram,
    ControlConfig,
    HumanConfig,
    initial_context,
    read_logs,
    simulate,
)
from drake_flowfield.robot.systems import GraspSegment
from fault_models import faulty_sensors, skipping_source_factory

DURATION = 0.6      # [s]
NAN_WINDOW = (0.2995, 0.3005)


@pytest.fixture(scope="module")
def faulty_loop():
    from drake_flowfield.experiments.letters import letters_field

    field, p_start = letters_field(n_per_letter=4, n_demos=3)
    away = np.asarray(p_start) + [-0.05, 0.0, 0.05]
    config = ArmDiagramConfig(
        arm=ArmConfig(q0=WamPenIK(p_start)),
        control=ControlConfig(covariance_gains=dict(k_min=500.0, k_max=3000.0)),
        human=HumanConfig(segments=[GraspSegment(0.1, 0.5, away[None, :], times=[0.4],
                                                 from_tip=True)]),
        log_period=1e-3, estimator_cutoff_hz=30.0)

    return BuildArmDiagram(config, field,
                           measurement=faulty_sensors(std_q=1e-4, std_v=1e-2, t_nan=NAN_WINDOW),
                           source_factory=skipping_source_factory([0.25]))


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_faulty_loop_with_variable_gains_is_what_it_claims(faulty_loop):
    """The loop below does take every faulty and variable path."""
    built = faulty_loop
    assert built.systems["controller"].HasInputPort("K_trans")
    logs = simulate(built, DURATION, context=initial_context(built))
    assert logs["fault"].max() == 1.0 and logs["source_fault"].max() == 1.0   # the NaN
    assert np.abs(logs["f_human"]).max() > 1.0                                 # the hand
    assert np.all(np.isfinite(logs["tau"]))


def test_exported_tip_is_the_measured_one_and_tip_true_the_plants(faulty_loop):
    built = faulty_loop
    context = initial_context(built)
    context.SetTime(0.5 * sum(NAN_WINDOW))              # the measured state is NaN here
    measured = built.diagram.GetOutputPort("tip.p_WT").Eval(context)
    true = built.diagram.GetOutputPort("tip_true.p_WT").Eval(context)
    assert np.all(np.isnan(measured))
    np.testing.assert_allclose(true, built.tip_frame.CalcPoseInWorld(
        built.plant.GetMyContextFromRoot(context)).translation(), atol=1e-15)


def test_reset_context_gives_identical_logs(faulty_loop):
    built = faulty_loop
    initial = initial_context(built)
    simulator = Simulator(built.diagram, initial.Clone())
    context = simulator.get_mutable_context()
    runs = []
    for _ in range(2):
        context.SetTimeStateAndParametersFrom(initial)
        for logger in built.loggers.values():
            logger.FindMutableLog(context).Clear()
        simulator.Initialize()
        simulator.AdvanceTo(DURATION)
        runs.append(read_logs(built, context))
    assert len(runs[0]["t"]) == round(DURATION / 1e-3) + 1
    _assert_same(runs[0], runs[1])
    # And a fresh simulator on a clone of the initial context: the same again.
    _assert_same(runs[0], simulate(built, DURATION, context=initial.Clone()))


def test_context_cloned_midway_runs_on_identically(faulty_loop):
    built = faulty_loop
    straight = simulate(built, DURATION, context=initial_context(built))
    simulator = Simulator(built.diagram, initial_context(built))
    simulator.Initialize()
    # After the skipped update, before the NaN, between two events (none pending).
    simulator.AdvanceTo(0.2705)
    midway = simulator.get_context().Clone()
    simulator.AdvanceTo(DURATION)
    first = read_logs(built, simulator.get_context())
    _assert_same(straight, first)
    # simulate() does not re-run the initialisation events on a context that has been
    # initialised already (its time is past 0): the held orientation and the anchor stay.
    t_mid = midway.get_time()
    rest = simulate(built, DURATION - t_mid, context=midway)
    assert midway.get_time() == DURATION
    after = first["t"] > t_mid
    np.testing.assert_array_equal(rest["t"], first["t"][after])
    _assert_same({key: value[after] for key, value in first.items()}, rest)


# ------------------------------------------------------- a skill refined while it runs
REFINED_DURATION = 6.3      # [s] past the release of the correction at 6 s


@pytest.fixture(scope="module")
def refined_loop(tmp_path_factory):
    """examples/refine_B.yaml on the golden B: a correction from 4 to 6 s (a third diagram)."""
    import io

    from drake_flowfield.experiments._jobs import Progress
    from drake_flowfield.experiments.runs import scenario_diagram
    from drake_flowfield.experiments.teaching import teach_and_learn
    from refine_cases import refine_scenario

    cfg = refine_scenario(True, duration=REFINED_DURATION)
    demos, per_scheme = teach_and_learn(cfg, tmp_path_factory.mktemp("refined"),
                                        Progress(io.StringIO()), jobs=1)
    built, _, _ = scenario_diagram(cfg, per_scheme[cfg.weighting], demos)
    return built


def _refined_state(built, context):
    refiner = built.systems["source"].refiner
    field = refiner.held_field(context).field
    return refiner.corrections(context), {name: getattr(field, name) for name in
                                          ("means_", "covariances_", "A_", "b_")}


def _assert_same_refinement(a, b):
    assert a[0] == b[0] and a[0][0]["kind"] == "correction"
    for name in a[1]:
        np.testing.assert_array_equal(a[1][name], b[1][name], err_msg=name)


def test_a_refined_run_replays_after_a_reset_and_from_a_clone(refined_loop):
    built = refined_loop
    initial = initial_context(built)
    simulator = Simulator(built.diagram, initial.Clone())
    context = simulator.get_mutable_context()
    runs, states = [], []
    for _ in range(2):
        context.SetTimeStateAndParametersFrom(initial)
        for logger in built.loggers.values():
            logger.FindMutableLog(context).Clear()
        simulator.Initialize()
        simulator.AdvanceTo(REFINED_DURATION)
        runs.append(read_logs(built, context))
        states.append(_refined_state(built, context))
    _assert_same(runs[0], runs[1])
    _assert_same_refinement(states[0], states[1])
    original = built.systems["source"].refiner.held_field(initial).field
    assert np.abs(states[0][1]["means_"] - original.means_).max() > 0.01   # (it was refined)
    # A clone taken midway through the correction (the record in its discrete state) runs
    # on to the same release, the same refined field and the same logs.
    simulator = Simulator(built.diagram, initial_context(built))
    simulator.Initialize()
    simulator.AdvanceTo(5.0005)
    midway = simulator.get_context().Clone()
    rest = simulate(built, REFINED_DURATION - midway.get_time(), context=midway)
    after = runs[0]["t"] > 5.0005
    _assert_same({key: value[after] for key, value in runs[0].items()}, rest)
    _assert_same_refinement(states[0], _refined_state(built, midway))

"""A refining grasp in a scenario: the skill refined at the release, the run going on with it.

Four runs of B (about 6 s each): the correction of examples/refine_B.yaml (the
lower bowl guided 2 cm outward), the same grasp as a plain pull, and B
untouched, before and after the refinement. And the SkillRefiner alone.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_flowfield import FlowField
from drake_flowfield.experiments.runs import refined_skills
from drake_flowfield.robot.systems.refiner import SkillRefiner
from refine_cases import bulge, distances, refine_scenario, run, skill

T_START, T_END = 4.0, 6.0          # [s] the grasp of examples/refine_B.yaml


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("refine_run")
    refined, skills = run(refine_scenario(True), tmp)
    pulled, _ = run(refine_scenario(False), tmp)
    new = refined_skills(refine_scenario(True), skills, refined)["B"]
    path = new.save(tmp / "B_refined.json")
    before, _ = run(refine_scenario(grasps=False, duration=8.0), tmp)
    after, _ = run(refine_scenario(grasps=False, duration=8.0, skill_file=path), tmp)
    return dict(refined=refined, pulled=pulled, before=before, after=after, skill=new,
                original=skills["B"], path=path)


def _window(logs, t0, t1):
    t = logs["t"]
    return (t >= t0) & (t < t1)


def test_the_release_refines_the_skill(runs):
    logs = runs["refined"]
    (c,) = logs["corrections"]
    assert c["kind"] == "correction" and c["skill"] == "B"
    assert c["arc"][0] == pytest.approx(0.62, abs=0.02)
    assert c["arc"][1] == pytest.approx(0.89, abs=0.02)
    assert 0.015 < c["max_shift"] < 0.022                      # [m] about 2 cm outward
    assert c["t"] == [T_START, T_END] and c["recorded"] == 200     # every 10 ms of the grasp
    assert 150 < c["samples"] < 200          # less where the hand holds the tip still
    assert "corrections" not in runs["pulled"]                 # (a plain grasp: today's loop)
    new, old = runs["skill"], runs["original"]
    assert new.n_components_ == old.n_components_
    far = old.mahalanobis(logs["p_WT"][_window(logs, T_START, T_END)]).min(axis=0) > 3.0
    assert 0 < far.sum() < old.n_components_
    for name in ("means_", "covariances_", "A_", "b_", "attractors_"):
        np.testing.assert_allclose(getattr(new, name)[far], getattr(old, name)[far], rtol=0,
                                   atol=1e-12)
    assert np.abs(new.means_ - old.means_).max() > 0.01
    np.testing.assert_array_equal(FlowField.load(runs["path"]).means_, new.means_)


def test_the_run_goes_on_without_a_stop_and_finishes(runs):
    refined, pulled = runs["refined"], runs["pulled"]

    def step(logs):        # the largest torque step [N m] around the release
        jump = np.abs(np.diff(logs["tau"], axis=0)).max(axis=1)
        return jump[_window(logs, T_END - 0.05, T_END + 0.15)[1:]].max()

    assert step(refined) <= step(pulled)
    speed = np.linalg.norm(refined["v_WT"], axis=1)
    # The hand held the tip still before letting go; released, it moves on at once, until
    # it nears B's end.
    on_the_way = _window(refined, T_END + 0.03, np.inf) & (
        np.linalg.norm(refined["p_WT"] - refined["p_WT"][-1], axis=1) > 0.01)
    assert on_the_way.sum() > 30 and speed[on_the_way].min() > 0.02     # [m/s]
    assert speed[-1] < 1e-3
    assert np.linalg.norm(refined["p_WT"][-1] - runs["before"]["p_WT"][-1]) < 1e-3  # B's end


def test_untouched_the_refined_skill_draws_the_correction_and_elsewhere_the_original(runs):
    refined, before, after = runs["refined"], runs["before"], runs["after"]
    hand = refined["p_WT"][_window(refined, T_START, T_END)]
    d = distances(hand, after["p_WT"][::2])
    # A regression guard on what the method reaches now, not the bound (the test
    # below, expected to fail: 3.6 mm at the ramp back down to the letter).
    assert d.mean() < 2e-3 and d.max() < 4e-3                  # [m]
    p = before["p_WT"]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    u = s / s[-1]
    a, b = refined["corrections"][0]["arc"]
    elsewhere = (u < a - 0.05) | (u > b + 0.05)
    assert distances(p[elsewhere][::2], after["p_WT"]).max() < 1e-3     # [m]
    assert distances(p[~elsewhere][::2], after["p_WT"]).max() > 0.01    # (it did change)


@pytest.mark.xfail(strict=True, reason="issue 26 open: the untouched refined B leaves the "
                   "recorded correction by 3.6 mm at the ramp back down to the letter")
def test_untouched_the_refined_skill_follows_the_correction_within_3_mm(runs):
    refined, after = runs["refined"], runs["after"]
    hand = refined["p_WT"][_window(refined, T_START, T_END)]
    assert distances(hand, after["p_WT"][::2]).max() < 3e-3    # [m]


def _refiner_run(points, times, windows):
    """A SkillRefiner of the golden B fed the tip path ``points`` (N, 3) at ``times``."""
    field = skill("B")
    builder = DiagramBuilder()
    path = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times,
                                                                                 points.T)))
    refiner = builder.AddSystem(SkillRefiner(field, windows, 0.01))
    builder.Connect(path.get_output_port(), refiner.GetInputPort("p_WT"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(times[-1])
    context = simulator.get_context()
    return field, refiner, context


def test_the_refiner_serves_the_refined_field_from_its_state():
    X, t = bulge(skill("B"), arc=(0.62, 0.88), centre=[0.0, -0.155, 0.40])
    t = t + 1.0
    field, refiner, context = _refiner_run(X, t, [(1.0, t[-1] - 0.1)])
    (c,) = refiner.corrections(context)
    assert c["kind"] == "correction" and c["recorded"] == round((t[-1] - 1.1) / 0.01)
    held = refiner.held_field(context)
    assert held is not field and held.n_components_ == field.n_components_
    served = refiner.GetOutputPort("field").Eval(refiner.GetMyContextFromRoot(context))
    assert served.field is held
    n = c["recorded"]
    direct = copy.deepcopy(field).refine(X[:n], t[:n])
    for name in ("means_", "covariances_", "A_", "b_"):
        np.testing.assert_allclose(getattr(held, name), getattr(direct, name), rtol=0,
                                   atol=1e-12)


def test_a_refining_grasp_that_leaves_the_region_is_a_pull():
    X, t = bulge(skill("B"), arc=(0.62, 0.88), height=0.10, centre=[0.0, -0.155, 0.40])
    field, refiner, context = _refiner_run(X, t + 1.0, [(1.0, t[-1] + 0.9)])
    (c,) = refiner.corrections(context)
    assert c["kind"] == "pull" and "a pull, not a correction" in c["message"]
    assert refiner.held_field(context) is field


def test_the_refiner_can_take_the_grasp_from_an_input():
    """(For a live hand: a Correct button makes the next grasp a correction.)"""
    X, t = bulge(skill("B"), arc=(0.62, 0.88), centre=[0.0, -0.155, 0.40])
    t = t + 1.0
    field = skill("B")
    builder = DiagramBuilder()
    path = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, X.T)))
    on = np.array([[0.0, 1.0, 1.0, 0.0, 0.0]])
    flag = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, 1.0, t[-1] - 0.1, t[-1] - 0.05, t[-1] + 1.0], on)))
    refiner = builder.AddSystem(SkillRefiner(field, period=0.01, refining_input=True))
    builder.Connect(path.get_output_port(), refiner.GetInputPort("p_WT"))
    builder.Connect(flag.get_output_port(), refiner.GetInputPort("refining"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(t[-1])
    context = simulator.get_context()
    (c,) = refiner.corrections(context)
    assert c["kind"] == "correction" and c["t"][0] == pytest.approx(1.0)
    assert c["t"][1] == pytest.approx(t[-1] - 0.05, abs=0.011)     # the fall, seen at once
    n = c["recorded"]
    assert abs(n - round((t[-1] - 1.05) / 0.01)) <= 1
    direct = copy.deepcopy(field).refine(X[:n], t[:n])
    np.testing.assert_allclose(refiner.held_field(context).means_, direct.means_, rtol=0,
                               atol=1e-12)

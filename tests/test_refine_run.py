"""A refining grasp in a scenario: the skill refined at the release, the run going on with it.

For each shipped correction (examples/refine_B.yaml: B's lower bowl guided 2 cm
outward; examples/refine_A.yaml: A's left leg guided 2 cm across), four runs
(about 6-9 s each): the correction, the same grasp as a plain pull, and the
skill untouched, before and after the refinement. And the SkillRefiner alone.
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
from drake_flowfield.robot.systems.refiner import SkillRefiner
from refine_cases import ARM_CASES, arm_runs, bulge, distances, skill

#: What each correction records: the corrected arc fractions, the largest shift [m].
EXPECTED = {"B": dict(arc=(0.62, 0.89), shift=(0.015, 0.022)),
            "A": dict(arc=(0.05, 0.285), shift=(0.015, 0.022))}


@pytest.fixture(scope="module", params=sorted(ARM_CASES))
def runs(request, tmp_path_factory):
    return arm_runs(request.param, tmp_path_factory.mktemp(f"refine_run_{request.param}"))


def _window(logs, t0, t1):
    t = logs["t"]
    return (t >= t0) & (t < t1)


def test_the_release_refines_the_skill(runs):
    logs, name, t0, t1 = runs["refined"], runs["name"], runs["t_start"], runs["t_end"]
    (c,) = logs["corrections"]
    assert c["kind"] == "correction" and c["skill"] == name
    assert c["arc"][0] == pytest.approx(EXPECTED[name]["arc"][0], abs=0.02)
    assert c["arc"][1] == pytest.approx(EXPECTED[name]["arc"][1], abs=0.02)
    lo, hi = EXPECTED[name]["shift"]
    assert lo < c["max_shift"] < hi                            # [m] about 2 cm
    recorded = round((t1 - t0) / 0.01)
    assert c["t"] == [t0, t1] and abs(c["recorded"] - recorded) <= 1     # every 10 ms
    # Fewer where the hand holds the tip still (B: 181 of 200; A: all 124).
    assert 0.75 * c["recorded"] < c["samples"] <= c["recorded"]
    assert "corrections" not in runs["pulled"]                 # (a plain grasp: today's loop)
    new, old = runs["skill"], runs["original"]
    assert new.n_components_ == old.n_components_
    far = old.mahalanobis(logs["p_WT"][_window(logs, t0, t1)]).min(axis=0) > 3.0
    assert 0 < far.sum() < old.n_components_
    for attr in ("means_", "covariances_", "A_", "b_", "attractors_"):
        np.testing.assert_allclose(getattr(new, attr)[far], getattr(old, attr)[far], rtol=0,
                                   atol=1e-12)
    assert np.abs(new.means_ - old.means_).max() > 0.01
    np.testing.assert_array_equal(FlowField.load(runs["path"]).means_, new.means_)


def test_the_run_goes_on_without_a_stop_and_finishes(runs):
    refined, pulled, t1 = runs["refined"], runs["pulled"], runs["t_end"]

    def step(logs):        # the largest torque step [N m] around the release
        jump = np.abs(np.diff(logs["tau"], axis=0)).max(axis=1)
        return jump[_window(logs, t1 - 0.05, t1 + 0.15)[1:]].max()

    assert step(refined) <= step(pulled)
    speed = np.linalg.norm(refined["v_WT"], axis=1)
    # Released, it moves on at once, until it nears the skill's end.
    on_the_way = _window(refined, t1 + 0.03, np.inf) & (
        np.linalg.norm(refined["p_WT"] - refined["p_WT"][-1], axis=1) > 0.01)
    assert on_the_way.sum() > 30 and speed[on_the_way].min() > 0.02     # [m/s]
    assert speed[-1] < 1e-3
    assert np.linalg.norm(refined["p_WT"][-1] - runs["before"]["p_WT"][-1]) < 1e-3  # its end


def test_untouched_the_refined_skill_draws_the_correction_and_elsewhere_the_original(runs):
    refined, before, after = runs["refined"], runs["before"], runs["after"]
    hand = refined["p_WT"][_window(refined, runs["t_start"], runs["t_end"])]
    d = distances(hand, after["p_WT"][::2])
    # The bound: within 3 mm of the tip's whole recorded path (measured by
    # examples/refine_numbers.py: B 2.17 mm, where the hand holds the tip still before
    # letting go, 1.78 mm where it guides it; A 2.09 mm).
    assert d.max() < 3e-3 and d.mean() < 1e-3                  # [m]
    p = before["p_WT"]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    u = s / s[-1]
    a, b = refined["corrections"][0]["arc"]
    elsewhere = (u < a - 0.05) | (u > b + 0.05)
    # Measured: B 0.68 mm, A 0.31 mm.
    assert distances(p[elsewhere][::2], after["p_WT"]).max() < 1e-3     # [m]
    assert distances(p[~elsewhere][::2], after["p_WT"]).max() > 0.01    # (it did change)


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

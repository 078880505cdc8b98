"""``run``'s per-skill results: the campaign's own measures (skill_progress) on each skill's
stretch of a run, with units; no simulation (hand-made tip paths)."""

import numpy as np
import pytest

from drake_flowfield.experiments.config import GraspConfig, ScenarioConfig, SkillConfig
from drake_flowfield.experiments.metrics import format_table, skill_results, skill_runs
from drake_flowfield.experiments.robustness import skill_progress
from drake_flowfield.learning.flowfield import FlowField
from drake_flowfield.learning.learn import learn_from_demonstrations


@pytest.fixture(scope="module")
def pooled():
    """Two arcs on the board [m] learned and pooled as a scenario pools them, and the arcs."""
    t = 0.01 * np.arange(200)
    a = np.pi * t / t[-1]
    arcs = {}
    fields = []
    for name, z in (("A", 0.5), ("B", 0.8)):
        demos = [np.column_stack([np.full(200, 0.6), 0.1 * np.cos(a),
                                  z + 0.1 * np.sin(a) + 0.002 * i]) for i in range(3)]
        arcs[name] = demos[1]
        fields.append(learn_from_demonstrations(demos, [t] * 3, n_components=6).field)
    return FlowField.union(fields, names=["A", "B"], weighting="gated"), arcs


def _logs(path, rest=1.0, dt=0.01):
    """A run that follows ``path`` (one sample per step), then rests for ``rest`` seconds."""
    p = np.vstack([path, np.repeat(path[-1:], int(rest / dt), axis=0)])
    return {"t": dt * np.arange(len(p)), "p_WT": p}


def test_a_skill_drawn_whole_has_passed_its_arc_and_rests_at_its_end(pooled):
    field, arcs = pooled
    cfg = ScenarioConfig(skills=[SkillConfig("A"), SkillConfig("B")], start_skill="A")
    logs = _logs(arcs["A"])
    r = skill_results(cfg, logs, field)
    assert list(r) == ["A"]
    a = r["A"]
    assert a["from_s"] == 0.0 and a["to_s"] == pytest.approx(logs["t"][-1])
    assert a["arc_passed_percent"] == pytest.approx(100.0, abs=1.0)
    assert a["end_distance_mm"] < 1.0 and a["max_deviation_mm"] < 0.5
    # It moves until the last step of the arc (1.99 s), then rests.
    assert a["time_to_rest_s"] == pytest.approx(1.99, abs=0.011)
    # One implementation: the campaign's skill_progress, in its units.
    ref = skill_progress(field, "A", logs["t"], logs["p_WT"])
    assert a["end_distance_mm"] == 1e3 * ref["end_error"]
    assert a["arc_passed_percent"] == 100.0 * ref["arc_passed"]


def test_each_skill_is_measured_over_its_own_stretch(pooled):
    field, arcs = pooled
    # A runs from 0 until a grasp at 1 s (half of it) takes the tip to B's start, released
    # at 2 s; B then runs to its end.
    cfg = ScenarioConfig(skills=[SkillConfig("A"), SkillConfig("B")], start_skill="A",
                         grasps=[GraspConfig(t_start=1.0, t_end=2.0, to="B")])
    hand = np.linspace(arcs["A"][100], arcs["B"][0], 100)
    logs = _logs(np.vstack([arcs["A"][:100], hand, arcs["B"]]))
    assert skill_runs(cfg, logs["t"]) == {"A": (0.0, 1.0), "B": (2.0, pytest.approx(4.99))}
    r = skill_results(cfg, logs, field)
    assert 45 < r["A"]["arc_passed_percent"] < 55 and r["A"]["time_to_rest_s"] is None
    assert r["A"]["end_distance_mm"] > 100
    assert r["B"]["arc_passed_percent"] == pytest.approx(100.0, abs=1.0)
    assert r["B"]["end_distance_mm"] < 1.0 and r["B"]["time_to_rest_s"] == pytest.approx(
        1.99, abs=0.011)
    table = format_table({"gated": {"skills": ["A", "B"], "scenario": "s",
                                    "skill_results": r}})
    rows = {line[:42].strip(): line[42:].split() for line in table.splitlines()}
    assert rows["A: time to rest [s]"] == ["never"]
    assert rows["B: arc passed [%]"] == [f"{r['B']['arc_passed_percent']:.0f}"]
    assert "B: end to the skill's end [mm]" in rows
    assert "B: largest deviation from demos [mm]" in rows

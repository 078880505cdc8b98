"""Scenario YAML: pushes (parsed, validated, turned into the scripted hand's PushSegments),
guide-back targets inside a skill (``to: A@0.5``), the teaching's K; the example scenarios.

No simulation here: the segments are checked as the hand applies them
(``PushSegment.force``), the physics of the examples in the campaign's tests.
"""

import numpy as np
import pytest

from drake_flowfield._validate import InputError
from drake_flowfield.experiments.config import (PUSH_DIRECTIONS, load_scenario, parse_target,
                                                push_direction)

PUSH = """
skills:
  - name: B
start_skill: B
duration: 12.0
pushes:
  - t_start: 3.0
    t_end: 3.2
    direction: away_from_board
    magnitude: 10.0
  - t_start: 5.0
    t_end: 5.4
    force: [0.0, 4.0, -3.0]
    ramp: 0.1
"""


def _load(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_scenario(path)


def _demos():
    """Two straight demonstrations (T, 3) [m] along +y, 0.1 m long, the second 2 mm higher."""
    s = np.linspace(0.0, 1.0, 51)[:, None]
    return [np.hstack([np.full_like(s, 0.8), 0.1 * s, np.full_like(s, 0.4 + 0.002 * i)])
            for i in range(2)]


def test_pushes_become_push_segments_of_the_scripted_hand(tmp_path):
    from drake_flowfield.experiments.runs import human_segments
    from drake_flowfield.robot.arm import WAM_BOARD
    from drake_flowfield.robot.systems import PushSegment

    cfg = _load(tmp_path, PUSH)
    segs = human_segments(cfg, {"B": _demos()})
    assert [type(s) for s in segs] == [PushSegment, PushSegment]
    away, side = segs
    # Away from the board: along its normal towards the writer (the drawing plane's side).
    towards_writer = np.sign(WAM_BOARD.drawing_x - WAM_BOARD.surface_x)
    np.testing.assert_allclose(away.f_W, [10.0 * towards_writer, 0.0, 0.0])
    assert (away.t_start, away.t_end, away.ramp) == (3.0, 3.2, 0.0)
    np.testing.assert_allclose(away.force(3.1, np.zeros(3), np.zeros(3)), away.f_W)
    np.testing.assert_allclose(side.f_W, [0.0, 4.0, -3.0])
    # A linear ramp inside the interval: half way up 0.05 s in, full force in the middle.
    np.testing.assert_allclose(side.force(5.05, np.zeros(3), np.zeros(3)), 0.5 * side.f_W)
    np.testing.assert_allclose(side.force(5.2, np.zeros(3), np.zeros(3)), side.f_W)
    np.testing.assert_allclose(side.force(5.35, np.zeros(3), np.zeros(3)), 0.5 * side.f_W)


def test_grasps_and_pushes_are_in_time_order(tmp_path):
    from drake_flowfield.experiments.runs import human_segments
    from drake_flowfield.robot.systems import GraspSegment, PushSegment

    cfg = _load(tmp_path, PUSH + "grasps:\n  - t_start: 4.0\n    t_end: 4.5\n    to: B@0.5\n")
    segs = human_segments(cfg, {"B": _demos()})
    assert [type(s) for s in segs] == [PushSegment, GraspSegment, PushSegment]
    assert [s.t_start for s in segs] == [3.0, 4.0, 5.0]


def test_named_directions_are_unit_vectors_of_the_board():
    for name in PUSH_DIRECTIONS:
        assert np.linalg.norm(push_direction(name)) == pytest.approx(1.0)
    np.testing.assert_allclose(push_direction("into_board"), -push_direction("away_from_board"))
    assert push_direction("away_from_board")[0] < 0          # the writer is at x < the board
    np.testing.assert_allclose(push_direction("up"), [0, 0, 1])
    np.testing.assert_allclose(push_direction("left"), -push_direction("right"))


_F = "force: [1.0, 0.0, 0.0]"


@pytest.mark.parametrize("push, message", [
    (f"t_start: 1.0\n    t_end: 0.5\n    {_F}", r"pushes\[0\]: needs 0 <= t_start < t_end"),
    (f"t_start: 20.0\n    t_end: 20.2\n    {_F}", r"pushes\[0\]: t_start 20.0 s is not before"),
    ("t_start: 1.0\n    t_end: 1.2", r"pushes\[0\]: give force"),
    ("t_start: 1.0\n    t_end: 1.2\n    force: [1.0, 0.0]", r"pushes\[0\]: force must be 3 finite"),
    ("t_start: 1.0\n    t_end: 1.2\n    force: [1.0, .nan, 0.0]", r"pushes\[0\]: force must be 3"),
    ("t_start: 1.0\n    t_end: 1.2\n    force: 10.0", r"pushes\[0\]: force must be 3 finite"),
    ("t_start: 1.0\n    t_end: 1.2\n    direction: sideways\n    magnitude: 5.0",
     r"pushes\[0\]: direction: unknown direction 'sideways'"),
    ("t_start: 1.0\n    t_end: 1.2\n    direction: up", r"pushes\[0\]: magnitude must be a num"),
    (f"t_start: 1.0\n    t_end: 1.2\n    direction: up\n    magnitude: 5.0\n    {_F}",
     r"pushes\[0\]: give either force or direction"),
    (f"t_start: 1.0\n    t_end: 1.2\n    {_F}\n    magnitude: 5.0",
     r"pushes\[0\]: magnitude goes with direction"),
    (f"t_start: 1.0\n    t_end: 1.2\n    {_F}\n    ramp: 0.15",
     r"pushes\[0\]: ramp must lie in \[0, \(t_end - t_start\) / 2\]"),
    (f"t_start: 1.0\n    t_end: 1.2\n    {_F}\n    ramp: -0.01", r"pushes\[0\]: ramp"),
    (f"t_start: 4.2\n    t_end: 4.4\n    {_F}", r"pushes\[0\]: \[4.2, 4.4\) s overlaps grasps\[0"),
    (f"t_start: 1.0\n    t_end: 1.2\n    {_F}\n    strength: 3.0", "strength"),
])
def test_bad_pushes_are_refused_naming_the_field(tmp_path, push, message):
    text = ("skills:\n  - name: A\nduration: 10.0\ngrasps:\n  - t_start: 4.0\n    t_end: 5.0\n"
            f"    to: away\npushes:\n  - {push}\n")
    with pytest.raises(InputError, match=message):
        _load(tmp_path, text)


def test_overlapping_pushes_are_refused(tmp_path):
    text = ("skills:\n  - name: A\npushes:\n"
            "  - t_start: 1.0\n    t_end: 1.5\n    force: [1, 0, 0]\n"
            "  - t_start: 1.4\n    t_end: 1.6\n    force: [1, 0, 0]\n")
    with pytest.raises(InputError, match=r"pushes\[1\]: .* overlaps pushes\[0\]"):
        _load(tmp_path, text)


# ------------------------------------------------------------- guide-back targets

@pytest.mark.parametrize("to, parsed", [("away", ("away", "")), ("B", ("skill", "B", 0.0)),
                                        ("A@0.5", ("skill", "A", 0.5)),
                                        ("A@1", ("skill", "A", 1.0)),
                                        ("my@skill", ("skill", "my@skill", 0.0))])
def test_targets_parse(to, parsed):
    kind, skill, fraction = parse_target(to, names=("A", "B", "my@skill"))
    assert (kind, skill) == parsed[:2]
    if kind == "skill":
        assert fraction == parsed[2]


@pytest.mark.parametrize("to, message", [("A@half", "arc fraction in"),
                                         ("A@1.5", r"lie in \[0, 1\]"),
                                         ("C@0.5", "neither 'away' nor a skill name")])
def test_bad_targets_are_refused_naming_the_grasp(tmp_path, to, message):
    text = f"skills:\n  - name: A\ngrasps:\n  - t_start: 1.0\n    t_end: 2.0\n    to: {to!r}\n"
    with pytest.raises(InputError, match=r"grasps\[0\]: .*" + message):
        _load(tmp_path, text)


def test_a_target_inside_a_skill_is_on_its_mean_path_at_the_arc_fraction(tmp_path):
    from drake_flowfield.experiments.runs import human_segments, path_point

    demos = _demos()
    np.testing.assert_allclose(path_point(demos, 0.0), np.mean([d[0] for d in demos], axis=0))
    np.testing.assert_allclose(path_point(demos, 1.0), np.mean([d[-1] for d in demos], axis=0))
    np.testing.assert_allclose(path_point(demos, 0.25), [0.8, 0.025, 0.401], atol=1e-12)
    cfg = _load(tmp_path, "skills:\n  - name: A\ngrasps:\n  - t_start: 1.0\n    t_end: 2.0\n"
                          "    to: A@0.25\n")
    (grasp,) = human_segments(cfg, {"A": demos})
    assert grasp.from_tip
    np.testing.assert_allclose(grasp.p_W_hand[-1], [0.8, 0.025, 0.401], atol=1e-12)
    assert grasp.times[-1] == pytest.approx(1.8)           # moves in 80 %, holds in the rest


@pytest.mark.parametrize("value, expected", [("auto", "auto"), ("BIC", "bic"), ("7", 7)])
def test_teaching_components_accept_auto_bic_or_an_int(tmp_path, value, expected):
    cfg = _load(tmp_path, f"teaching:\n  n_components: {value}\n")
    assert cfg.teaching.n_components == expected


@pytest.mark.parametrize("value", ["0", "many"])
def test_bad_teaching_components_are_refused(tmp_path, value):
    with pytest.raises(InputError, match="teaching.n_components"):
        _load(tmp_path, f"teaching:\n  n_components: {value}\n")


# ------------------------------------------------------------- the example scenarios

def test_the_resume_switch_and_push_examples_script_what_they_say():
    from drake_flowfield.resources import examples_dir

    resume = load_scenario(examples_dir() / "resume.yaml")
    assert [s.name for s in resume.skills] == ["A"] and resume.start_skill == "A"
    pull, back = resume.grasps
    assert pull.to == "away" and back.to == "A@0.5" and back.t_start - pull.t_end >= 2.0
    switch = load_scenario(examples_dir() / "switch.yaml")
    (guide,) = switch.grasps
    assert switch.start_skill == "A" and guide.to == "B" and not switch.pushes
    push = load_scenario(examples_dir() / "push.yaml")
    (p,) = push.pushes
    assert push.start_skill == "B" and not push.grasps
    np.testing.assert_allclose(p.force_W(), 10.0 * push_direction("away_from_board"))
    assert p.t_end - p.t_start == pytest.approx(0.2)
    for cfg in (resume, switch, push):
        assert cfg.duration >= max(s.t_end for s in [*cfg.grasps, *cfg.pushes]) + 6.0


# ------------------------------------------------------------------ one default weighting

@pytest.fixture(scope="module")
def skill_files(tmp_path_factory):
    """Small skills on the board [m] learned under gated and independent weights, and a
    planar one."""
    from drake_flowfield.learning.learn import learn_from_demonstrations

    tmp = tmp_path_factory.mktemp("skills")
    t = 0.01 * np.arange(100)
    a = np.pi * t / t[-1]
    demos = [np.column_stack([np.full(100, 0.6), 0.1 * np.cos(a), 0.5 + 0.1 * np.sin(a) + 0.002 * i])
             for i in range(3)]
    files = {}
    for scheme in ("gated", "independent"):
        learned = learn_from_demonstrations(demos, [t] * 3, weighting=scheme, n_components=4)
        files[scheme] = learned.field.save(tmp / f"{scheme}.json")
    flat = learn_from_demonstrations([d[:, 1:] for d in demos], [t] * 3, n_components=4, dim=2)
    files["planar"] = flat.field.save(tmp / "planar.json")
    return files


def _skills_yaml(files, weighting=""):
    lines = ["skills:"] + [f"  - {{name: S{i}, file: {f}}}" for i, f in enumerate(files)]
    lines += ["start_skill: S0"] + ([f"weighting: {weighting}"] if weighting else [])
    return "\n".join(lines) + "\n"


def test_a_scenario_without_weighting_runs_its_files_under_their_own_scheme(tmp_path,
                                                                            skill_files):
    assert _load(tmp_path, _skills_yaml([skill_files["gated"]])).weighting == "gated"
    assert _load(tmp_path, _skills_yaml([skill_files["independent"]])).weighting == "independent"
    # The built-in letters alone keep independent; with a file, the file's scheme.
    assert _load(tmp_path, "skills:\n  - {name: A}\n").weighting == "independent"
    text = f"skills:\n  - {{name: A}}\n  - {{name: S, file: {skill_files['gated']}}}\n"
    assert _load(tmp_path, text).weighting == "gated"
    assert _load(tmp_path, _skills_yaml([skill_files["gated"]], "gated")).weighting == "gated"


def test_mixed_or_mismatched_schemes_are_refused_naming_weighting(tmp_path, skill_files):
    with pytest.raises(InputError, match=r"weighting: not set, and the skill files were learned "
                                         r"under different schemes \(gated.json: gated, "
                                         r"independent.json: independent\)"):
        _load(tmp_path, _skills_yaml([skill_files["gated"], skill_files["independent"]]))
    with pytest.raises(InputError, match=r"weighting: 'independent' is set, but skill file "
                                         r"'gated.json' was learned under 'gated' weights; "
                                         r"remove weighting:"):
        _load(tmp_path, _skills_yaml([skill_files["gated"]], "independent"))


def test_a_planar_skill_file_is_refused_before_the_run(tmp_path, skill_files):
    with pytest.raises(InputError, match=r"skill file 'planar.json' has 2 coordinates; a skill "
                                         r"of the arm needs 3"):
        _load(tmp_path, _skills_yaml([skill_files["planar"]]))

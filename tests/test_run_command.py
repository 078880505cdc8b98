"""``drake-flowfield run``: another arm from a scenario file, the figures, units in the summary.

The skills are the demo's (the session's ``demo_out``), given as files, so no
teaching runs here.
"""

import json

import numpy as np
import pytest


ARM7_SCENARIO = """
name: arm7_switch
arm:
  model: arm7
weighting: gated
skills:
  - {{name: A, file: {a}}}
  - {{name: B, file: {b}}}
start_skill: A
duration: 8.0
grasps:
  - {{t_start: 2.0, t_end: 4.0, to: B}}
"""


@pytest.fixture(scope="module")
def arm7_run(demo_out, tmp_path_factory):
    """The output folder and printed table of an 8 s switch from A to B on arm7."""
    import subprocess
    import sys

    tmp = tmp_path_factory.mktemp("arm7")
    (tmp / "s.yaml").write_text(ARM7_SCENARIO.format(a=demo_out / "skill_A_gated.json",
                                                     b=demo_out / "skill_B_gated.json"))
    proc = subprocess.run([sys.executable, "-m", "drake_flowfield.cli", "run",
                           str(tmp / "s.yaml"), "--out", str(tmp / "out")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "%|" not in proc.stderr            # no progress bar in a pipe
    return tmp / "out", proc.stdout


def test_arm7_from_a_scenario_file_switches_to_b_and_draws_it(arm7_run):
    out, stdout = arm7_run
    s = json.loads((out / "summary_arm7_switch_gated.json").read_text())
    print(f"\narm7: {s}")
    assert s["arm"] == "arm7" and s["skills"] == ["A", "B"] and s["drawn_skill"] == "B"
    run = np.load(out / "arm7_switch_gated.npz")
    assert run["q"].shape[1] == 7 and np.all(np.isfinite(run["p_WT"]))
    # Released at B's start, the tip follows B: close to its demonstrations (the
    # stand-in path of a skill file: start, component means, end).
    assert s["drawn_mean_distance_mm"] < 10
    assert s["drawn_arc_ratio"] > 0.25
    assert s["rms_velocity_error_mm_per_s"] < 20
    # The printed table names the skills, the arm and the drawn skill.
    assert "skills A, B on arm7" in stdout and "drawn B:" in stdout


def test_run_writes_the_figures_labelled_with_scheme_and_skills(arm7_run):
    from drake_flowfield.experiments.run_figures import FIGURES

    out, stdout = arm7_run
    for name in FIGURES:
        path = out / f"arm7_switch_gated_{name}.png"
        assert path.stat().st_size > 20_000, name
        assert str(path) in stdout


def test_summary_keys_carry_their_units(arm7_run, demo_out):
    from drake_flowfield.experiments.metrics import UNITS

    out, _ = arm7_run
    for summary in (json.loads((out / "summary_arm7_switch_gated.json").read_text()),
                    json.loads((demo_out / "summary.json").read_text())["gated"]):
        for key in UNITS:
            assert key not in summary, key            # only the unit-suffixed names
        numbers = [k for k, v in summary.items() if isinstance(v, (int, float, list))
                   and not isinstance(v, bool) and k != "skills"]
        unitless = {"drawn_arc_ratio", "drawn_arc_ratio_remaining", "drawn_arc_passed_remaining",
                    "push_weight_sum"}
        for key in numbers:
            assert key in unitless or key.rsplit("_", 1)[-1] in (
                "N", "J", "W", "mm", "s", "m", "s2") or "_mm_per_s" in key \
                or key.endswith("_N_m"), key
    s = json.loads((demo_out / "summary.json").read_text())["independent"]
    # Millimetres in the file, as in the printed table: under 2 mm after the release.
    assert 0 <= s["release_displacement_mm"] < 2 and s["release_distance_to_skills_mm"] > 250


@pytest.mark.parametrize("arm_yaml, message", [
    ("arm:\n  model: nowhere.urdf\n  tip_frame: t\n", "arm.model"),
    ("arm:\n  model: arm7\n  tip_frame: nope\n", "no frame named 'nope'"),
    ("arm:\n  model: arm7\n  q0: [0.0, 1.0]\n", "7 joints"),
    ("arm:\n  model: {arm7_file}\n", "arm.tip_frame: needed"),
    ("arm:\n  q0: [0, 0, 0, 0, 0, 0, 0]\nq0: [0, 0, 0, 0, 0, 0, 0]\n", "q0 or arm.q0"),
])
def test_scenario_arm_errors_name_the_field(tmp_path, arm_yaml, message):
    from drake_flowfield import InputError
    from drake_flowfield.experiments.config import load_scenario
    from drake_flowfield.resources import models_dir

    path = tmp_path / "s.yaml"
    path.write_text(arm_yaml.format(arm7_file=models_dir() / "arm7" / "arm7.urdf"))
    with pytest.raises(InputError, match=message):
        load_scenario(path)


def test_a_relative_model_file_is_relative_to_the_scenario(tmp_path):
    import shutil

    from drake_flowfield.experiments.config import load_scenario
    from drake_flowfield.resources import models_dir

    (tmp_path / "robots").mkdir()
    shutil.copy(models_dir() / "arm7" / "arm7.urdf", tmp_path / "robots" / "mine.urdf")
    (tmp_path / "s.yaml").write_text("arm:\n  model: robots/mine.urdf\n  tip_frame: tool_tip\n")
    cfg = load_scenario(tmp_path / "s.yaml")
    assert cfg.arm.resolved() == (str(tmp_path / "robots" / "mine.urdf"), "tool_tip")
    assert cfg.arm.label() == "mine.urdf"


def test_progress_bars_show_on_a_terminal_only(monkeypatch):
    import io
    import sys

    from drake_flowfield.experiments._jobs import progress_bar

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        bar = progress_bar(4, "teaching", "demo")
        for _ in range(4):
            bar.update()
        bar.close()
        assert ("teaching" in stream.getvalue()) == shown


def test_simulate_reports_its_progress_without_changing_the_run():
    from drake_flowfield.learning.fields import CircleField
    from drake_flowfield.robot.arm import WAM_BOARD
    from drake_flowfield.robot.diagram import MakeArmDiagram, simulate

    center = np.array([WAM_BOARD.drawing_x, 0.0, WAM_BOARD.center[2]])
    built = MakeArmDiagram(CircleField(center, [1.0, 0.0, 0.0], 0.1, 0.1, gain=5.0),
                           log_period=0.01)
    seen = []
    with_bar = simulate(built, 1.2, on_advance=seen.append)
    without = simulate(built, 1.2)
    assert seen == [0.5, 1.0, 1.2]
    np.testing.assert_array_equal(with_bar["p_WT"], without["p_WT"])

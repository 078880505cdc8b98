"""The paper's experiments end to end, through the command line (one full demo run).

Asserted: with independent and gated weights the arm stays within
2 mm of where it is released far away and the commanded speed falls below
1 mm/s within 1 s; with both the drawn B lies within 5 mm (mean) of the B
demonstrations, covers at least 95 % of the arc still ahead of it at the
release (0.85 of the whole letter: it is released a little way in) and ends
within 10 mm of the demonstrations' end; with gmm weights it moves on (> 5 cm in 3 s) and
pulling it away costs the hand more effort than with independent weights.
Outside the regions (independent, gated): the pull costs <= 6 N mean hand
force, a 10 N push moves the tip at >= 250 mm/s, it coasts <= 10 cm and
rests within 1 s, released at rest it moves < 0.5 mm in 3 s; every scheme
keeps the energy tank's invariant, and gmm injects <= 5 J in the pull and
the 3 s after it.
"""

import json

import numpy as np
import pytest

from drake_flowfield.cli import main


@pytest.fixture(scope="module")
def summary(demo_out):
    return json.loads((demo_out / "summary.json").read_text())


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_released_far_away_the_arm_stays_still(summary, weighting):
    s = summary[weighting]
    print(f"\n{weighting}: released {s['release_distance_to_skills_mm']:.0f} mm from the skills; "
          f"moved {s['release_displacement_mm']:.2f} mm in 3 s; commanded speed < 1 mm/s after "
          f"{s['release_settle_time_s']} s")
    assert s["release_distance_to_skills_mm"] >= 250
    assert s["release_displacement_mm"] < 2
    assert s["release_settle_time_s"] is not None and s["release_settle_time_s"] <= 1.0


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_outside_the_regions_the_arm_is_light_and_stays_put(summary, weighting):
    """docs/method.md, section 11: the pull costs <= 6 N mean hand force, a 10 N push moves
    the tip at >= 250 mm/s after 0.3 s, it coasts <= 10 cm and rests within 1 s, and the
    arm released at rest outside moves < 0.5 mm in 3 s."""
    s = summary[weighting]
    print(f"\n{weighting}: pull {s['pull_force_mean_N']:.2f} N mean; push "
          f"{s['push_speed_mm_per_s']:.0f} mm/s at 0.3 s, coast {s['push_coast_mm']:.1f} mm, "
          f"at rest {s['push_rest_time_s']} s after; released: "
          f"{s['release_displacement_mm']:.3f} mm in 3 s")
    assert s["pull_force_mean_N"] <= 6.0
    assert s["push_speed_mm_per_s"] >= 250 and s["push_weight_sum"] < 1e-3
    assert s["push_coast_mm"] <= 100
    assert s["push_rest_time_s"] is not None and s["push_rest_time_s"] <= 1.0
    assert s["release_displacement_mm"] < 0.5


@pytest.mark.parametrize("weighting", ["independent", "gmm", "gated"])
def test_the_energy_tank_bounds_what_the_controller_injects(summary, weighting):
    """The net energy the controller injects (net of gravity compensation): the tank's
    invariant in the whole run, and at most 5 J in the gmm pull and the 3 s after it."""
    s = summary[weighting]
    print(f"\n{weighting}: injected {s['energy_pull_J']:.2f} J in the pull, "
          f"{s['energy_after_release_J']:.2f} J in 3 s after, {s['energy_run_J']:.2f} J in the "
          f"run; peak {s['power_peak_W']:.1f} W; tank >= {s['tank_level_min_J']:.2f} J, "
          f"invariant margin >= {s['tank_margin_min_J']:.3f} J")
    assert s["tank_margin_min_J"] >= 0.0 and s["tank_level_min_J"] >= 0.0
    assert s["energy_pull_J"] <= 5.0 and s["energy_after_release_J"] <= 5.0
    assert summary["_info"]["energy_tank"] is True


def test_gmm_moves_on_and_costs_more_effort(summary):
    g, i = summary["gmm"], summary["independent"]
    ratio = g["pull_work_J"] / i["pull_work_J"]
    print(f"\ngmm: moved {g['release_displacement_mm']:.0f} mm in 3 s after release; "
          f"hand effort {g['pull_work_J']:.1f} J vs {i['pull_work_J']:.1f} J (ratio {ratio:.1f}), "
          f"mean force {g['pull_force_mean_N']:.1f} N vs {i['pull_force_mean_N']:.1f} N")
    assert g["release_displacement_mm"] > 50
    # The damping no longer resists a hand that drags the reference, under any scheme
    # (docs/method.md, section 11): what makes the gmm pull dearer is its field's leashed
    # pull everywhere, 2.2 times the mean force and 1.5 times the work of independent
    # weights (before the release 11 and 3.5 times).
    assert ratio > 1.2
    assert g["pull_force_mean_N"] > 1.5 * i["pull_force_mean_N"]


def test_outputs_follow_the_documented_format(demo_out, summary):
    run = np.load(demo_out / "stop_and_switch_independent.npz")
    n = len(run["t"])
    shapes = {"q": (n, 7), "p_WT": (n, 3), "v_WT": (n, 3), "p_WT_desired": (n, 3),
              "v_WT_desired": (n, 3), "a_WT_desired": (n, 3), "tau": (n, 7), "f_human": (n, 3)}
    for key, shape in shapes.items():
        assert run[key].shape == shape, key
        assert np.all(np.isfinite(run[key])), key
    assert run["weights"].shape[0] == n and run["weights"].shape[1] >= 2
    demos = np.load(demo_out / "demos_A.npz")
    assert demos["demo_0"].ndim == 2 and demos["demo_0"].shape[1] == 3
    for name in ("fig2_fields_2d.png", "fig3_skills_weights.png", "fig4_tip_paths.png",
                 "fig5_tracking.png", "diagram.dot", "summary.json"):
        assert (demo_out / name).stat().st_size > 1000, name
    for w in ("independent", "gmm", "gated"):     # --html: offline Meshcat replays
        html = (demo_out / f"replay_stop_and_switch_{w}.html").read_text(encoding="utf-8")
        assert len(html) > 1e6 and "meshcat" in html.lower()
    limits = np.array([62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36])
    for w in ("independent", "gmm", "gated"):
        assert np.all(np.array(summary[w]["peak_torque_abs_N_m"]) <= limits + 1e-9)


def test_switching_to_b_draws_b(summary):
    for w in ("independent", "gated"):
        s = summary[w]
        print(f"\n{w}: drawn B mean distance {s['drawn_mean_distance_mm']:.1f} mm, "
              f"arc ratio {s['drawn_arc_ratio']:.3f} (of what remained after the release "
              f"{s['drawn_arc_ratio_remaining']:.3f}; passed {s['drawn_arc_passed_remaining']:.3f}"
              f"); ends "
              f"{s['drawn_end_error_mm']:.1f} mm "
              f"from the demonstrations' ends; RMS velocity error "
              f"{s['rms_velocity_error_mm_per_s']:.1f} mm/s")
    # Both schemes' chained skills finish B from where the hand releases it (about
    # 4 cm up its stem: the field drives the tip while the hand still holds it): the
    # skills issue's criteria, from the release (>= 95 % of the remaining arc passed
    # within 10 mm, ending within 10 mm of the ends, near the demonstrations). The drawn path is
    # shorter than the demonstrations' (their hand's tremor is not drawn): the length
    # ratio is not a criterion, but a letter cut short would show in it too.
    for w in ("independent", "gated"):
        s = summary[w]
        assert s["drawn_mean_distance_mm"] < 3
        assert s["drawn_arc_passed_remaining"] >= 0.95
        assert s["drawn_arc_ratio"] >= 0.85 and s["drawn_arc_ratio_remaining"] >= 0.9
        assert s["drawn_end_error_mm"] < 10


@pytest.mark.parametrize("argv, message", [
    (["run", "missing.yaml", "--out", "{tmp}"], "no file"),
    (["learn", "missing.npz", "--out", "{tmp}/s.json"], "no file"),
    (["demo", "--out", "/nonexistent/parent/out"], "parent folder"),
])
def test_cli_user_errors_print_one_line(tmp_path, capsys, argv, message):
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("yaml_text, message", [
    ("duration: abc\n", "could not convert"),
    ("duration: -1.0\n", "duration must be a number > 0"),
    ("field_period: 0.0\n", "field_period must be a number > 0"),
    ("skills: 3\n", "invalid scenario"),
    ("grasps:\n  - t_start: 2.0\n    t_end: 1.0\n    to: away\n", "t_start < t_end"),
    ("grasps:\n  - t_start: 0.0\n    t_end: 1.0\n    to: Z\n", "neither 'away' nor a skill"),
    ("skills:\n  - name: mine\n    file: nowhere.json\n", "does not exist"),
    ("gains:\n  K_rot: [1.0, 2.0]\n", "must have 3 values"),
    ("gains:\n  from_covariances: true\n  k_min: 4000.0\n", "k_min must be > 0 and <= gains.k_max"),
    ("max_speed: -0.1\n", "max_speed must be >= 0"),
    ("gains:\n  free_space_damping: -5.0\n", "gains.free_space_damping must be >= 0"),
    ("gains:\n  tank_capacity: 0.0\n", "gains.tank_capacity must be > 0"),
    ("gains:\n  activation: sigmoid\n", "gains.activation: unknown activation function"),
    ("name: [unclosed\n", "s.yaml:2:1: scenario YAML syntax error"),
])
def test_scenario_yaml_errors_name_the_problem(tmp_path, yaml_text, message):
    from drake_flowfield.experiments.config import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(yaml_text)
    with pytest.raises(ValueError, match=message):
        load_scenario(path)


def test_skill_file_that_is_a_pickle_is_refused_by_the_cli(tmp_path, capsys):
    import pickle

    (tmp_path / "evil.json").write_bytes(pickle.dumps(object()))
    (tmp_path / "s.yaml").write_text("skills:\n  - name: mine\n    file: evil.json\nstart_skill: mine\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "never loaded" in err and "Traceback" not in err


def test_cli_run_rejects_bad_yaml(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nweighting: softmax\n")
    assert main(["run", str(bad), "--out", str(tmp_path)]) == 2
    assert "unknown scheme 'softmax'" in capsys.readouterr().err
    bad.write_text("name: x\nskils: []\n")
    assert main(["run", str(bad), "--out", str(tmp_path)]) == 2
    assert "skils" in capsys.readouterr().err
    bad.write_text("name: x\nskills:\n  - name: Q\n")
    assert main(["run", str(bad), "--out", str(tmp_path)]) == 2
    assert "unknown skill 'Q'" in capsys.readouterr().err


def test_cli_learn_fits_and_saves(tmp_path, capsys):
    from drake_flowfield import FlowField, load_letter
    from drake_flowfield.data.demos import save_demonstrations

    letter = load_letter("A")
    demos = [np.column_stack([d / 100.0, np.zeros(len(d))]) for d in letter.demos]
    save_demonstrations(tmp_path / "a.npz", demos, dt=letter.dt)
    assert main(["learn", str(tmp_path / "a.npz"), "--out", str(tmp_path / "a.json"),
                 "--components", "6"]) == 0
    field = FlowField.load(tmp_path / "a.json")
    assert field.n_components_ == 6 and field.dim_ == 3
    assert "velocity RMSE" in capsys.readouterr().out


def test_example_scenarios_load_and_validate():
    from drake_flowfield.resources import examples_dir
    from drake_flowfield.experiments.config import ScenarioConfig, load_scenario

    files = sorted(examples_dir().glob("*.yaml"))
    assert {"stop_and_switch", "stop_and_switch_unbounded", "resume", "switch", "push"} <= \
        {f.stem for f in files}
    for path in files:
        cfg = load_scenario(path)
        assert cfg.name == path.stem
        assert cfg.duration > max(s.t_end for s in [*cfg.grasps, *cfg.pushes])
    # The speed bound is on by default (ISO 10218-1's 0.25 m/s); the paper's setting is 0.
    assert load_scenario(examples_dir() / "stop_and_switch.yaml").max_speed == 0.25
    assert load_scenario(examples_dir() / "stop_and_switch_unbounded.yaml").max_speed == 0.0
    assert ScenarioConfig().max_speed == 0.25 and ScenarioConfig().max_acceleration == 2.0


def test_a_skill_from_a_file_starts_at_its_stored_start_point(tmp_path):
    """Not at a component mean: the file keeps the mean first demonstration position."""
    from drake_flowfield import FlowField, demonstrations_to_xy, load_letter
    from drake_flowfield.experiments.runs import _start_point
    from drake_flowfield.experiments.teaching import _stand_in_demos

    letter = load_letter("A")
    demos = [np.column_stack([d / 100.0, np.zeros(len(d))]) for d in letter.demos]
    field = FlowField(6).fit(*demonstrations_to_xy(demos, dt=letter.dt, return_groups=True))
    field.save(tmp_path / "a.json")
    loaded = FlowField.load(tmp_path / "a.json")
    start = np.mean([d[0] for d in demos], axis=0)
    np.testing.assert_allclose(_start_point(_stand_in_demos(loaded)), start, atol=1e-12)
    assert np.min(np.linalg.norm(loaded.means_ - start, axis=1)) > 1e-3


def test_teaching_more_demonstrations_than_the_data_hold_is_a_user_error():
    from drake_flowfield import InputError
    from drake_flowfield.experiments.letters import letter_paths

    with pytest.raises(InputError, match="teaching.demonstrations"):
        letter_paths("A", 1000, height=0.16)

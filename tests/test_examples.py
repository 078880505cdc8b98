"""The Python examples run and do what they say (short runs)."""

import importlib.util

import numpy as np
import pytest

from drake_flowfield.resources import examples_dir


def _load(name):
    spec = importlib.util.spec_from_file_location(name, examples_dir() / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("arm", ["wam", "arm7"])
def test_own_skill_example_draws_then_stays_where_released(tmp_path, arm):
    r = _load("own_skill").main(["--out", str(tmp_path), "--arm", arm, "--duration", "10"])
    print(f"\n{arm}: {r}")
    assert (tmp_path / "demos_circle.npz").is_file() and (tmp_path / "skill_gated.json").is_file()
    assert r["start_error_m"] < 1e-3                # the arm starts at the skill's start
    assert r["drawn_m"] > 0.15                      # more than 40 % of a 6 cm circle
    assert r["tracking_rms_m"] < 0.002
    assert r["released_distance_m"] > 0.2
    assert r["moved_after_release_m"] < 0.002


def test_own_skill_example_reads_a_users_csv(tmp_path):
    own = _load("own_skill")
    _, p0 = own.initial_tip(*own.ARMS["wam"])
    demos, dt = own.circle_demonstrations(p0 - np.array([0.0, 0.06, 0.0]), seed=3)
    rows = ["demo,t,x,y,z"] + [f"{i},{k * dt:.3f},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f}"
                               for i, d in enumerate(demos) for k, p in enumerate(d)]
    (tmp_path / "mine.csv").write_text("\n".join(rows) + "\n")
    r = own.main(["--out", str(tmp_path / "o"), "--demos", str(tmp_path / "mine.csv"),
                  "--weighting", "independent", "--duration", "10"])
    assert (tmp_path / "o" / "skill_independent.json").is_file()
    assert r["drawn_m"] > 0.1 and r["tracking_rms_m"] < 0.002
    assert r["moved_after_release_m"] < 0.002
    # Demonstrations the arm cannot reach: a clear message, not a NaN.
    far = [d + np.array([0.0, 1.2, 0.0]) for d in demos]
    np.savez(tmp_path / "far.npz", **{f"demo_{i}": d for i, d in enumerate(far)}, dt=dt)
    with pytest.raises(SystemExit, match="the arm does not reach the skill's start"):
        own.main(["--out", str(tmp_path / "f"), "--demos", str(tmp_path / "far.npz")])


@pytest.mark.parametrize("argv, message", [
    (["--duration", "4"], "more than 4 s"),
    (["--model", "x.urdf"], "needs --tip-frame"),
    (["--q0", "0,1"], "go with --model"),
    (["--arm", "wam", "--tip-frame", "tool0"], "go with --model"),
    (["--model", "{arm7}", "--tip-frame", "nope"], "no frame named 'nope'"),
    (["--model", "{arm7}", "--tip-frame", "tool_tip", "--q0", "0,1"], "7 joints"),
    (["--model", "{arm7}", "--tip-frame", "tool_tip", "--q0", "a,b"], "comma-separated"),
    (["--demos", "missing.npz"], "no file"),
    (["--demos", "{flat}"], "3-D"),
])
def test_own_skill_example_refuses_bad_arguments(tmp_path, capsys, argv, message):
    from drake_flowfield.resources import models_dir

    flat = tmp_path / "flat.npz"
    np.savez(flat, demo_0=np.zeros((50, 2)) + np.arange(50)[:, None] * 1e-3, dt=0.01)
    argv = [a.replace("{arm7}", str(models_dir() / "arm7" / "arm7.urdf"))
             .replace("{flat}", str(flat)) for a in argv]
    with pytest.raises(SystemExit) as exc:
        _load("own_skill").main(["--out", str(tmp_path / "o"), *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()          # nothing written before the checks


def test_compare_weightings_example_on_a_letter_and_on_3d_demonstrations(tmp_path):
    cmp = _load("compare_weightings")
    r = cmp.main(["--letter", "A", "--folds", "2", "--out", str(tmp_path / "a")])
    print(f"\n{r}")
    assert (tmp_path / "a" / "compare.png").stat().st_size > 10_000
    assert (tmp_path / "a" / "compare.json").is_file()
    assert r["gated"]["far_max_speed_rel"] == 0.0
    assert r["gmm"]["far_max_speed_rel"] > 1.0 and r["independent"]["far_max_speed_rel"] < 0.1
    # gated shares gmm's mixture and local systems inside the region.
    assert r["gated"]["velocity_rmse"] <= 1.1 * r["gmm"]["velocity_rmse"]
    own = _load("own_skill")
    demos, dt = own.circle_demonstrations(np.array([0.8, 0.0, 0.45]))
    np.savez(tmp_path / "c.npz", **{f"demo_{i}": d for i, d in enumerate(demos)}, dt=dt)
    r3 = cmp.main(["--demos", str(tmp_path / "c.npz"), "--folds", "1", "--out",
                   str(tmp_path / "c")])
    assert r3["gated"]["rollout_mean_distance"] < 0.01          # [m], a 6 cm circle
    assert not (tmp_path / "c" / "compare.png").exists()        # d = 3: no 2-D figure
    with pytest.raises(SystemExit):
        cmp.main(["--components", "many", "--out", str(tmp_path / "x")])


def test_arc_demos_example_writes_planar_demonstrations(tmp_path, capsys):
    from drake_flowfield.data.demos import load_demonstrations

    _load("arc_demos").main(["--out", str(tmp_path / "arc.npz"), "--sweep", "180"])
    demos, _ = load_demonstrations(tmp_path / "arc.npz")
    assert len(demos) == 5
    for d in demos:
        assert np.ptp(d[:, 0]) < 0.01                     # planar, x = 0.78 m, 1 mm noise
        r = np.linalg.norm(d[:, 1:] - [0.0, 0.45], axis=1)
        assert np.all(np.abs(r - 0.08) < 0.02)
    with pytest.raises(SystemExit) as err:
        _load("arc_demos").main(["--out", str(tmp_path / "b.npz"), "--sweep", "400"])
    assert err.value.code == 2 and "sweep_deg" in capsys.readouterr().err
    assert not (tmp_path / "b.npz").exists()


def test_pull_torque_example_measures_the_demos_pull(demo_out):
    """The README's torque rows: under the scenario's default speed bound the pull is smooth
    under every scheme (gmm included), and the bound holds for what the controller gets."""
    for r in _load("pull_torque").main([str(demo_out), "--weightings", "gated", "gmm",
                                        "--until", "4.6"]):
        print(f"\n{r}")
        assert r["max_speed_m_per_s"] == 0.25
        assert len(r["rms_second_difference_N_m"]) == 7
        assert 0.0 < r["worst_N_m"] <= 0.05
        assert r["commanded_speed_max_m_per_s"] <= 0.25 + 1e-9

"""The command line's exit status: 0 on success, 2 and one line for a user error,
1 and a traceback for a bug; ``--version``; the figures leave the backend alone."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drake_flowfield
from drake_flowfield._validate import InputError
from drake_flowfield.cli import main

REPO = Path(__file__).resolve().parents[1]


def _run(*argv, code=None, env=None):
    """Run the command in a fresh process (``code``: Python run before it, e.g. a patch)."""
    script = "import sys\nfrom drake_flowfield import cli\n" + (code or "") + \
        "\nraise SystemExit(cli.main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True,
                          timeout=300, env=env)


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    """A small 3-D demonstration file of letter A [m]."""
    from drake_flowfield.data.demos import save_demonstrations

    letter = drake_flowfield.load_letter("A")
    demos = [np.column_stack([d / 100.0, np.zeros(len(d))]) for d in letter.demos[:4]]
    path = tmp_path_factory.mktemp("demos") / "a.npz"
    save_demonstrations(path, demos, dt=letter.dt)
    return path


def test_version_is_the_packages_and_pyproject_reads_it():
    proc = _run("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"drake-flowfield {drake_flowfield.__version__}"
    tomllib = pytest.importorskip("tomllib")         # Python >= 3.11
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert "version" not in project["project"] and project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "drake_flowfield.__version__"}


def test_success_exits_with_0(demos_file, tmp_path):
    proc = _run("learn", str(demos_file), "--out", str(tmp_path / "a.json"), "--components", "4")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a.json").is_file() and "wrote" in proc.stdout


@pytest.mark.parametrize("argv, message", [
    (["learn", "{demos}", "--out", "{tmp}/a.txt"], "skill files end in .json"),
    (["learn", "{tmp}/missing.npz", "--out", "{tmp}/a.json"], "no file"),
    (["demo", "--out", "{tmp}/o", "--jobs", "0"], "--jobs"),
    (["bench", "nope"], "unknown suite"),
    (["bench", "lasa", "--out", "{tmp}/o", "--seeds", "0"], "--seeds"),
])
def test_user_errors_exit_with_2_and_one_line(demos_file, tmp_path, capsys, argv, message):
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{demos}", str(demos_file)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("drake-flowfield: error: ") and message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()            # refused before anything was written


def test_an_input_error_from_any_layer_is_a_user_error(demos_file, tmp_path, monkeypatch, capsys):
    from drake_flowfield.learning.flowfield import FlowField

    def refuse(self, X, Xdot, *args, **kwargs):
        raise InputError("X: deliberately refused")

    monkeypatch.setattr(FlowField, "fit", refuse)
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json")]) == 2
    assert capsys.readouterr().err.strip() == "drake-flowfield: error: X: deliberately refused"


def test_an_internal_value_error_is_a_bug_not_a_user_error(demos_file, tmp_path, monkeypatch):
    from drake_flowfield.learning.flowfield import FlowField

    def broken(self, X, Xdot, *args, **kwargs):
        raise ValueError("an internal inconsistency")

    monkeypatch.setattr(FlowField, "fit", broken)
    with pytest.raises(ValueError, match="an internal inconsistency"):
        main(["learn", str(demos_file), "--out", str(tmp_path / "a.json")])


def test_a_bug_exits_with_1_and_its_traceback(demos_file, tmp_path):
    patch = ("from drake_flowfield.learning.flowfield import FlowField\n"
             "def broken(self, *args, **kwargs):\n"
             "    raise ValueError('an internal inconsistency')\n"
             "FlowField.fit = broken\n")
    proc = _run("learn", str(demos_file), "--out", str(tmp_path / "a.json"), code=patch)
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "an internal inconsistency" in proc.stderr
    assert "drake-flowfield: error" not in proc.stderr


def test_figures_leave_the_matplotlib_backend_to_the_caller():
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    code = ("import matplotlib\nmatplotlib.use('svg')\n"
            "import drake_flowfield.experiments.figures\n"
            "import drake_flowfield.bench.lasa_report\n"
            "print(matplotlib.get_backend())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "svg"


# ------------------------------------------------------------------ learn's defaults

def _learn_help():
    from drake_flowfield.cli import build_parser

    parser = build_parser()
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["learn", "--help"])
    assert exit_.value.code == 0


def _record_fit(monkeypatch):
    """Patch the fit to record the estimator's parameters and what the velocity estimate
    was asked for and chose, then refuse (a user error), so nothing is fitted."""
    import drake_flowfield.learning.learn as learn_module
    from drake_flowfield.learning.flowfield import FlowField

    seen = {}
    estimate = learn_module.estimate_velocities

    def recording_estimate(demos, times, smoothing="auto"):
        out = estimate(demos, times, smoothing)
        seen["smoothing"], seen["choice"] = smoothing, out[3]
        return out

    def recording_fit(self, X, Xdot, groups=None):
        seen["params"] = self.get_params()
        raise InputError("X: stopped by the test")

    monkeypatch.setattr(learn_module, "estimate_velocities", recording_estimate)
    monkeypatch.setattr(FlowField, "fit", recording_fit)
    return seen


def test_learn_defaults_are_the_chained_fit_with_smoothing_from_the_data(demos_file, tmp_path,
                                                                         monkeypatch):
    seen = _record_fit(monkeypatch)
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json")]) == 2
    params = seen["params"]
    assert params["dynamics"] == "chained" and params["n_components"] == "auto"
    assert params["weighting"] == "gated" and params["min_width"] == "auto"
    assert params["lookahead_time"] == 0.3
    # The window is chosen from the data: here the letters, noise-free, get the least one.
    assert seen["smoothing"] == "auto" and seen["choice"].how == "auto"
    assert seen["choice"].window == seen["choice"].windows[0] == 5
    assert seen["choice"].period == pytest.approx(drake_flowfield.load_letter("A").dt)


def test_learn_options_reach_the_estimator(demos_file, tmp_path, monkeypatch):
    seen = _record_fit(monkeypatch)
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json"), "--dynamics",
                 "free", "--components", "AUTO", "--smoothing", "0", "--weighting",
                 "independent"]) == 2
    # The free fit has no 'auto' K: BIC chooses it; --smoothing 0 differentiates the times.
    assert seen["params"]["n_components"] == "bic" and seen["params"]["dynamics"] == "free"
    assert seen["params"]["weighting"] == "independent"
    assert seen["smoothing"] == 0.0 and seen["choice"].window == 0
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json"), "--smoothing",
                 "0.3"]) == 2
    dt = drake_flowfield.load_letter("A").dt
    assert seen["choice"].window == 2 * int(round(0.3 / dt, 6) // 2) + 1
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json"), "--min-width",
                 "0.004", "--lookahead-time", "0.5", "--smoothing", "0.3",
                 "--smoothing-window", "9"]) == 2
    assert seen["params"]["min_width"] == 0.004 and seen["params"]["lookahead_time"] == 0.5
    assert seen["choice"].window == 9          # the window in samples wins
    # --across-contraction: 'auto' by the weighting, a number as given.
    assert seen["params"]["across_contraction"] == 0.0                 # the default
    for argv, expected in (([], 0.0), (["--across-contraction", "1.5"], 1.5)):
        assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json"),
                     "--weighting", "independent", *argv]) == 2
        assert seen["params"]["across_contraction"] == expected


@pytest.mark.parametrize("text, expected", [("AUTO", "auto"), ("Auto", "auto"), ("BIC", "bic"),
                                            ("bic", "bic"), ("12", 12)])
def test_components_words_are_case_insensitive(text, expected):
    from drake_flowfield.cli import build_parser

    args = build_parser().parse_args(["learn", "d.npz", "--out", "s.json", "--components", text])
    assert args.components == expected


@pytest.mark.parametrize("argv", [["--components", "0"], ["--components", "many"],
                                  ["--dynamics", "seds"], ["--smoothing", "-1"],
                                  ["--smoothing-window", "8"], ["--lookahead-time", "0"],
                                  ["--min-width", "wide"], ["--min-width", "-0.01"],
                                  ["--across-contraction", "-1"],
                                  ["--across-contraction", "strong"]])
def test_bad_learn_options_are_refused_by_the_parser(argv, capsys):
    from drake_flowfield.cli import build_parser

    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(["learn", "d.npz", "--out", "s.json", *argv])
    assert exit_.value.code == 2
    assert argv[0] in capsys.readouterr().err


def test_learn_help_shows_every_default(capsys):
    _learn_help()
    text = capsys.readouterr().out
    # One block per option: its flag line and the indented lines that follow.
    blocks, current = {}, None
    for line in text.splitlines():
        stripped = line.strip()
        if line.startswith("  -") and not line.startswith("  -h"):
            current = stripped.split()[0].rstrip(",")
            blocks[current] = stripped
        elif current and line.startswith("   ") and stripped:
            blocks[current] += " " + stripped
        else:
            current = None
    expected = {"--dynamics": "(default: chained)", "--components": "(default: auto)",
                "--weighting": "(default: gated)", "--smoothing": "(default: auto)",
                "--smoothing-window": "(default: from --smoothing)",
                "--lookahead-time": "(default: 0.3 s)", "--min-width": "(default: auto)",
                "--across-contraction": "(default: 0)",
                "--seed": "(default: 0)", "--name": "(default: file stem)",
                "--dim": "(default: 3)"}
    for flag, default in expected.items():
        assert default in blocks[flag], (flag, blocks[flag])
    assert set(blocks) - {"--out"} == set(expected)          # --out is required
    assert "'auto': 5% of the data's extent" in blocks["--min-width"]


@pytest.mark.parametrize("seconds, dt, window", [(0.3, 0.01, 31), (0.29, 0.01, 29),
                                                 (0.3, 0.1, 5), (0.05, 0.01, 5),
                                                 (0.3, 0.002, 151), (0.0, 0.01, 0)])
def test_smoothing_seconds_become_an_odd_window(seconds, dt, window):
    from drake_flowfield.learning.defaults import smoothing_window

    assert smoothing_window(seconds, dt) == window


def test_learn_reports_the_fit_with_units(demos_file, tmp_path, capsys):
    from drake_flowfield.learning.flowfield import FlowField

    out = tmp_path / "a.json"
    assert main(["learn", str(demos_file), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    field = FlowField.load(out)
    assert field.dynamics == "chained" and field.weighting_ == "gated"
    assert np.all(np.isfinite(field.attractors_))
    lines = {line.strip().split(" ")[0].rstrip(":"): line.strip() for line in text.splitlines()}
    assert lines["velocities"].startswith("velocities: Savitzky-Golay") and "s at dt" in text
    assert "chosen from the data: position noise" in lines["velocities"]
    assert f"K = {field.n_components_} components (auto" in text
    assert f"c = {field.c_:.4g}" in text
    assert f"lookahead: {field.lookahead_:.4g} m (0.3 s at the mean demonstration speed" in text
    assert f"region's minimum width: {field.min_width_:.4g} m (auto" in text
    rmse = [ln for ln in text.splitlines() if "velocity RMSE" in ln][0]
    assert " m/s (" in rmse and "% of the mean speed" in rmse and rmse.endswith("m/s)")
    assert f"wrote {out}" in text


def test_learn_free_dynamics_reports_no_chained_quantities(demos_file, tmp_path, capsys):
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "a.json"), "--dynamics",
                 "free", "--components", "4"]) == 0
    text = capsys.readouterr().out
    assert "K = 4 components (as given)" in text and "free dynamics" in text
    assert "lookahead" not in text and "minimum width" not in text


@pytest.fixture(scope="module")
def uneven_demos_file(tmp_path_factory):
    """Demonstrations of an arc [m] at non-uniform sample times [s]."""
    from drake_flowfield.data.demos import save_demonstrations

    rng = np.random.default_rng(0)
    demos, times = [], []
    for i in range(3):
        t = np.cumsum(rng.uniform(0.008, 0.012, 150))
        angle = np.pi * t / t[-1]
        demos.append(np.column_stack([0.1 * np.cos(angle), 0.1 * np.sin(angle) + 0.002 * i]))
        times.append(t)
    path = tmp_path_factory.mktemp("uneven") / "arc.npz"
    save_demonstrations(path, demos, times=times)
    return path


def test_uneven_sample_times_fall_back_to_no_smoothing_with_a_note(uneven_demos_file, tmp_path,
                                                                   capsys):
    assert main(["learn", str(uneven_demos_file), "--out", str(tmp_path / "arc.json"),
                 "--components", "6", "--dim", "2"]) == 0
    out = capsys.readouterr().out
    note = [ln for ln in out.splitlines() if "not uniform" in ln]
    assert len(note) == 1 and "differences on the sample times" in note[0]


@pytest.mark.parametrize("option", [["--smoothing", "0.3"], ["--smoothing-window", "9"]])
def test_uneven_sample_times_refuse_smoothing_asked_for(uneven_demos_file, tmp_path, capsys,
                                                        option):
    assert main(["learn", str(uneven_demos_file), "--out", str(tmp_path / "arc.json"),
                 "--dim", "2", *option]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and option[0] in err
    assert "constant sample period" in err
    assert not (tmp_path / "arc.json").exists()

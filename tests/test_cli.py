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

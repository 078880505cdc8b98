"""What a new user runs into on the command line: help, case, --jobs, failed commands,
unwritable outputs, bad CSV rows, the examples' errors."""

import importlib.util
import os

import numpy as np
import pytest

from drake_flowfield.cli import main
from drake_flowfield.resources import examples_dir


def _one_line_error(capsys, *words):
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, (word, err)
    return err


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    from drake_flowfield import load_letter
    from drake_flowfield.data.demos import save_demonstrations

    letter = load_letter("A")
    demos = [np.column_stack([d / 100.0, np.zeros(len(d))]) for d in letter.demos[:3]]
    path = tmp_path_factory.mktemp("demos") / "a.npz"
    save_demonstrations(path, demos, dt=letter.dt)
    return path


@pytest.mark.parametrize("argv", [["bench", "--help"], ["bench", "-h"], ["bench", "LASA", "--help"]])
def test_bench_help_exits_0(argv, capsys):
    assert main(argv) == 0
    assert "lasa" in capsys.readouterr().out.lower()


def test_choices_are_case_insensitive():
    from drake_flowfield.cli import build_parser

    args = build_parser().parse_args(["learn", "d.npz", "--out", "s.json", "--weighting", "GATED",
                                      "--dynamics", "Chained", "--components", "BIC"])
    assert (args.weighting, args.dynamics, args.components) == ("gated", "chained", "bic")


@pytest.mark.parametrize("argv", [
    ["demo", "--out", "{tmp}/o", "--jobs", "0"],
    ["robustness", "s.json", "--n", "1", "--out", "{tmp}/o", "--jobs", "0"],
    ["bench", "lasa", "--out", "{tmp}/o", "--jobs", "0"],
    ["demo", "--out", "{tmp}/o", "--jobs", "two"],
])
def test_jobs_is_checked_by_the_parser(tmp_path, capsys, argv):
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    _one_line_error(capsys, "--jobs", "expected an integer >= 1")
    assert not (tmp_path / "o").exists()


def test_a_failed_run_leaves_no_empty_folder(tmp_path, capsys):
    (tmp_path / "bad.json").write_text("{}")
    (tmp_path / "s.yaml").write_text("skills:\n  - name: mine\n    file: bad.json\n"
                                     "start_skill: mine\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys, "bad.json")
    assert not (tmp_path / "o").exists()
    (tmp_path / "kept").mkdir()                      # a folder that was there stays
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "kept")]) == 2
    assert (tmp_path / "kept").is_dir()


def test_a_csv_error_names_its_line_and_column(tmp_path, capsys):
    rows = ["demo,t,x,y,z"] + [f"0,{k * 0.01:.2f},{k * 0.001},0,0" for k in range(20)]
    rows[7] = "0,0.06,0.006,nan,0"
    (tmp_path / "d.csv").write_text("\n".join(rows) + "\n")
    assert main(["learn", str(tmp_path / "d.csv"), "--out", str(tmp_path / "s.json")]) == 2
    _one_line_error(capsys, "line 8", "column 'y'", "nan")
    rows[7] = "0,0.06,0.006,zero,0"
    (tmp_path / "d.csv").write_text("\n".join(rows) + "\n")
    assert main(["learn", str(tmp_path / "d.csv"), "--out", str(tmp_path / "s.json")]) == 2
    _one_line_error(capsys, "line 8", "column 'y'", "'zero' is not a number")
    assert not (tmp_path / "s.json").exists()


def test_learn_into_an_unwritable_folder_names_the_file(demos_file, tmp_path, capsys,
                                                         monkeypatch):
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(tmp_path)
                        else real_access(p, mode))
    assert main(["learn", str(demos_file), "--out", str(tmp_path / "s.json")]) == 2
    _one_line_error(capsys, f"cannot write {tmp_path / 's.json'}")


def test_an_atomic_write_that_cannot_start_names_the_target(tmp_path, monkeypatch):
    import tempfile

    from drake_flowfield._files import atomic_write_text

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".s.json.abc123"))
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(PermissionError) as err:
        atomic_write_text(tmp_path / "s.json", "{}")
    assert str(tmp_path / "s.json") in str(err.value) and "abc123" not in str(err.value)


def _load(name):
    spec = importlib.util.spec_from_file_location(name, examples_dir() / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("example, extra", [("own_skill", []),
                                            ("compare_weightings", ["--letter", "a"])])
def test_the_examples_refuse_an_unwritable_out_in_one_line(example, extra, tmp_path, capsys,
                                                            monkeypatch):
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit) as exit_:
        _load(example).main(["--out", str(tmp_path / "file"), *extra])
    assert exit_.value.code == 2
    _one_line_error(capsys, "exists and is not a folder")
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(tmp_path)
                        else real_access(p, mode))
    with pytest.raises(SystemExit) as exit_:
        _load(example).main(["--out", str(tmp_path / "new" / "out"), *extra])
    assert exit_.value.code == 2
    _one_line_error(capsys, "cannot write in", "permission denied")
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("text, line, column", [
    ("name: x\nskills:\n  - name: A\n   file: y\n", 4, 4),      # a wrong indentation
    ("name: x\nduration: [1, 2\n", 3, 1),                       # an unclosed list
    ("name: x\n\tduration: 2\n", 2, 1),                         # a tab
])
def test_a_yaml_syntax_error_is_one_line_with_file_line_and_column(tmp_path, capsys, text, line,
                                                                    column):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = _one_line_error(capsys, f"{path}:{line}:{column}: scenario YAML syntax error")
    assert "<unicode string>" not in err and "\n" not in err.strip()

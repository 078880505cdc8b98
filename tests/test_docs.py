"""The README as a new user reads it: its Python snippets run as written, its commands
name real subcommands, options, examples and files, it shows the demo's diagram as SVG
(rendered by Graphviz's ``dot``, required in CI) and it says how to cite."""

import os
import re
import shlex
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")


def _blocks(language):
    return re.findall(rf"```{language}\n(.*?)```", README, re.S)


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_every_python_snippet_runs_as_written(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                  # it may write files (the snippet saves B.json)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    code = _blocks("python")[index]
    exec(compile(code, f"README.md python block {index}", "exec"), {"__name__": "__readme__"})


def _shell_commands():
    """Each command line of the README's bash blocks (comments and continuations joined)."""
    commands = []
    for block in _blocks("bash"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #")[0].strip()
            if line and not line.startswith("#"):
                commands.extend(part.strip() for part in line.split("&&"))
    return commands


def test_the_readme_shows_shell_commands():
    commands = _shell_commands()
    assert any(c.startswith("drake-flowfield demo") for c in commands)
    assert any(c.startswith("python examples/own_skill.py") for c in commands)


@pytest.mark.parametrize("command", [c for c in _shell_commands()
                                     if c.startswith("drake-flowfield ")])
def test_readme_cli_commands_parse(command):
    """What they run is tested elsewhere (the demo, run, learn, bench tests)."""
    from drake_flowfield.cli import build_parser

    argv = shlex.split(command)[1:]
    args, rest = build_parser().parse_known_args(argv)
    assert not rest or args.command == "bench"


@pytest.mark.parametrize("command", [c for c in _shell_commands()
                                     if c.startswith("python examples/")])
def test_readme_example_commands_name_scripts_that_exist(command):
    script = shlex.split(command)[1]
    assert (REPO / script).is_file(), script


def test_files_named_in_the_readme_exist():
    for path in set(re.findall(r"`(examples/[\w./-]+\.(?:yaml|py|md|svg|png))`", README)) | \
            set(re.findall(r"\]\((examples/[\w./-]+)\)", README)):
        assert (REPO / path).is_file(), path


def test_the_readme_shows_the_demos_diagram_as_svg():
    assert "![The demo's diagram](examples/figures/diagram.svg)" in README
    svg = (REPO / "examples" / "figures" / "diagram.svg").read_text(encoding="utf-8")
    assert "<svg" in svg
    for name in ("flow_field_source", "impedance_controller", "plant"):
        assert name in svg


def test_the_diagram_export_renders_svg_where_dot_is_installed(tmp_path):
    """CI installs Graphviz (.ci/run) and sets DRAKE_FLOWFIELD_REQUIRE_DOT=1."""
    import numpy as np

    from drake_flowfield.learning.fields import CircleField
    from drake_flowfield.robot.diagram import MakeArmDiagram, write_graphviz
    from drake_flowfield.robot.systems import GraspSegment

    if shutil.which("dot") is None:
        if os.environ.get("DRAKE_FLOWFIELD_REQUIRE_DOT") == "1":
            pytest.fail("Graphviz's dot is not on PATH (.ci/run installs it)")
        pytest.skip("Graphviz's dot is not installed")
    built = MakeArmDiagram(CircleField([0.82, 0, 0.42], [1, 0, 0], 0.1, 0.1),
                           segments=[GraspSegment(0.0, 1.0, np.zeros(3))])
    svg = write_graphviz(built.diagram, tmp_path / "diagram.dot")
    assert svg is not None and "<svg" in svg.read_text()


def test_the_ci_script_installs_graphviz():
    ci = (REPO / ".ci" / "run").read_text()
    assert "apt-get install -y" in ci and "graphviz" in ci
    assert "DRAKE_FLOWFIELD_REQUIRE_DOT=1" in ci


def test_the_readme_says_how_to_cite_as_citation_cff_does():
    cff = (REPO / "CITATION.cff").read_text(encoding="utf-8")
    assert "## Cite" in README and "```bibtex" in README
    cite = README[README.index("## Cite"):]
    version = re.search(r"^version: (\S+)", cff, re.M).group(1)
    paper = re.search(r'preferred-citation:.*?title: "([^"]+)"', cff, re.S).group(1)
    year = re.search(r"preferred-citation:.*?year: (\d+)", cff, re.S).group(1)
    assert f"version = {{{version}}}" in cite
    assert " ".join(paper.split()) in " ".join(cite.split())
    assert f"year      = {{{year}}}" in cite


def test_one_set_of_timings_for_the_demo():
    intro = README[:README.index("## What it is")]
    minutes = set(re.findall(r"about ([\d.]+) min", intro))
    assert len(minutes) == 1
    assert "30 s\nfor the whole command" not in README and "about 1 min after" not in README

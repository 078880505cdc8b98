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


def test_the_docs_show_the_demos_diagram_as_svg():
    concepts = (REPO / "docs" / "guide" / "concepts.md").read_text(encoding="utf-8")
    assert "![The demo's diagram](../../examples/figures/diagram.svg)" in concepts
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


MAIN_JOB = ("python3.11 -m venv .venv && . .venv/bin/activate && pip install -e . && "
            "drake-flowfield demo --out out")
TESTS = ("python3.11 -m venv .venv && . .venv/bin/activate && pip install -e '.[test,lasa]' && "
         "python -m pytest -q")


def test_the_readme_is_short_and_opens_with_the_two_commands():
    assert len(README.splitlines()) <= 250
    assert README.count("![") == 1               # what it is, with one picture
    first, second = _blocks("bash")[:2]
    assert [line for line in first.splitlines() if not line.startswith("#")] == [MAIN_JOB]
    assert [line for line in second.splitlines() if not line.startswith("#")] == [TESTS]
    assert README.index(MAIN_JOB) < README.index("## What it is")


def test_the_ci_runs_the_readmes_test_command_then_builds_the_docs():
    lines = [line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()]
    test_line = "pip install --quiet -e '.[test,lasa]' && python -m pytest -q"
    tests_at = lines.index(test_line)
    docs_at = next(i for i, line in enumerate(lines) if "sphinx-build -W" in line)
    assert docs_at > tests_at and "'.[docs]'" in lines[docs_at]
    assert "docs" in (REPO / "pyproject.toml").read_text()


def test_the_readme_states_no_timing_and_no_measurement_history():
    """Timings are stated with their load, on the results pages; the README points there."""
    assert not re.search(r"\babout [\d.]+ (min|s)\b", README)
    assert not re.search(r"\b\d+(\.\d+)? ?(min|ms|us)\b measured", README)
    for phrase in ("History (", "this version", "measured on", "Measured on"):
        assert phrase not in README, phrase
    assert "## Benchmarks" in README and "docs/results/benchmarks.md" in README


def _markdown_files():
    yield REPO / "README.md"
    yield from sorted((REPO / "docs").glob("**/*.md"))


@pytest.mark.parametrize("path", [p for p in _markdown_files()
                                  if "_build" not in p.parts and "generated" not in p.parts],
                         ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(path):
    text = path.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        target = target.split("#")[0]
        if target.startswith(("../generated/", "generated/", "../auto_examples/",
                              "auto_examples/")):
            continue                        # generated when the docs are built
        assert (path.parent / target).exists(), (path.name, target)


#: What measurement history looks like: a short commit hash (7-12 hex digits with a
#: letter and a digit, standing alone) or the phrase "at this" + " version".
_HASH = re.compile(r"(?<![0-9A-Za-z_./-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,12}"
                   r"(?![0-9A-Za-z_])")


_AT_THIS_VERSION = " ".join(["at", "this", "version"])     # (this file holds neither)


def _history_hits(text):
    hits = [m.group(0) for m in _HASH.finditer(text)]
    return hits + ([_AT_THIS_VERSION] if _AT_THIS_VERSION in text.lower() else [])


def test_the_history_detector_finds_what_it_should():
    sha = "631a" + "93a"
    assert _history_hits(f"against {sha} (the version before)") == [sha]
    assert _history_hits(f"182/182 {_AT_THIS_VERSION.title()}") == [_AT_THIS_VERSION]
    assert _history_hits("q2 = 0.8821666707313173, id abcdefabc, 1234567") == []


def test_no_commit_hash_and_no_at_this_version_outside_changelog_and_results():
    import subprocess

    try:
        files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                               check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    found = {}
    for name in files:
        if not name.endswith((".md", ".py", ".rst", ".yaml", ".toml", ".txt", ".cfg")):
            continue
        if name == "CHANGELOG.md" or name.startswith(("docs/results/", "tests/golden")):
            continue
        path = REPO / name
        if path.is_file():
            hits = _history_hits(path.read_text(encoding="utf-8", errors="replace"))
            if hits:
                found[name] = hits[:3]
    assert not found, found

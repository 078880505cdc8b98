"""The docs site's generated pages: the scenario reference holds every key of the config
dataclasses (a key without an entry fails), the CLI reference every option, the API
reference every public name; the pydrake_system blocks are read as the directive reads
them. (The build itself, ``sphinx-build -W``, runs in .ci/run.)"""

import argparse
import dataclasses as dc
import importlib
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "docs" / "_ext"))

import ff_reference  # noqa: E402

from drake_flowfield.experiments import config as C  # noqa: E402
from drake_flowfield.experiments import scenario_reference as S  # noqa: E402


def test_the_scenario_reference_has_every_key_with_type_default_and_unit():
    page = S.scenario_reference()
    keys = S.scenario_keys()
    assert len(keys) == sum(len(dc.fields(cls)) for cls in S.SECTIONS.values())
    for path, (field, _) in keys.items():
        section = path.rpartition(".")[0]
        title = f"## `{section}`" if section else "## Top level"
        body = page[page.index(title):]
        body = body[:body.find("\n## ", 1)]
        row = next((line for line in body.splitlines() if line.startswith(f"| `{field.name}` |")),
                   None)
        assert row is not None, path
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert len(cells) == 5 and all(cells[i] for i in (1, 2, 3, 4)), row
    # units where the key has one
    assert "| `duration` | float | `10` | s |" in page
    assert "| `K_trans` | float | `1500` | N/m |" in page
    for key in ("waypoints", "p0", "q0", "away_direction"):
        assert f"| `{key}` |" in page


def test_a_key_missing_from_the_scenario_reference_fails(monkeypatch):
    @dc.dataclass
    class Gains(C.GainsConfig):
        new_gain: float = 1.0

    monkeypatch.setitem(S.SECTIONS, "gains", Gains)
    with pytest.raises(KeyError, match="gains.new_gain"):
        S.scenario_reference()


def test_an_entry_for_no_key_fails(monkeypatch):
    monkeypatch.setitem(S.KEYS, "gains.removed_gain", ("N", "gone"))
    with pytest.raises(KeyError, match="gains.removed_gain"):
        S.scenario_reference()


def test_the_scenario_references_example_loads(tmp_path):
    page = S.scenario_reference()
    example = page.split("```yaml\n")[1].split("```")[0]
    (tmp_path / "s.yaml").write_text(example)
    assert C.load_scenario(tmp_path / "s.yaml").name == "resume"


def _options(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _options(sub)
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            yield from action.option_strings or [action.dest]


def test_the_cli_reference_has_every_subcommand_and_option():
    from drake_flowfield.bench.__main__ import build_parser as perf
    from drake_flowfield.bench.lasa import build_parser as lasa
    from drake_flowfield.cli import build_parser

    page = ff_reference.cli_reference()
    for name in ("demo", "run", "live", "learn", "robustness", "bench lasa"):
        assert f"## `drake-flowfield {name}`" in page
    for parser in (build_parser(), lasa(), perf()):
        for option in _options(parser):
            if option in ("command", "suite"):
                continue
            assert re.search(rf"`{re.escape(option)}[ `]", page), option
    assert "## `python -m drake_flowfield.results`" in page


def test_the_api_reference_documents_every_public_name():
    pages = ff_reference.api_pages()
    text = "\n".join(pages.values())
    for name in ff_reference.public_modules():
        assert f"api/{name}.rst" in pages
        module = importlib.import_module(name)
        for public in getattr(module, "__all__", []):
            assert re.search(rf"\b{re.escape(public)}\b", pages[f"api/{name}.rst"]), \
                (name, public)
    assert ".. automodule:: drake_flowfield.robot.systems.impedance" in text


def _system_blocks():
    import inspect
    import textwrap

    for name in ff_reference.public_modules():
        module = importlib.import_module(name)
        for _, obj in inspect.getmembers(module, inspect.isclass):
            doc = inspect.getdoc(obj) or ""
            if obj.__module__ == name and ".. pydrake_system::" in doc:
                block = doc.split(".. pydrake_system::", 1)[1]
                lines = []
                for line in block.splitlines()[1:]:
                    if line.strip() and not line.startswith(" "):
                        break
                    lines.append(line)
                yield obj, textwrap.dedent("\n".join(lines))


def test_every_pydrake_system_block_is_read_by_the_directive():
    pytest.importorskip("sphinx")
    from pydrake_system import parse_block

    blocks = list(_system_blocks())
    assert len(blocks) >= 6
    for cls, text in blocks:
        block = parse_block(text)
        assert block["name"] == cls.__name__, (cls, block["name"])
        assert block["input_ports"] or block["output_ports"]
        for port, note in block["input_ports"] + block["output_ports"]:
            assert re.fullmatch(r"[A-Za-z_][\w.]*", port), (cls, port, note)


def test_the_directive_refuses_a_block_without_a_name():
    pytest.importorskip("sphinx")
    from pydrake_system import parse_block

    with pytest.raises(ValueError, match="name"):
        parse_block("input_ports:\n- u\n")
    assert parse_block("name: S\ninput_ports:\n- u (flag=True)\noutput_ports:\n- y\n") == {
        "name": "S", "input_ports": [("u", "flag=True")], "output_ports": [("y", "")]}

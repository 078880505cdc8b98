"""The results pages of the docs (docs/results): each is rendered from its committed JSON
record, which says the command line, the version, the machine and its load, and the date;
re-rendering gives every page byte for byte."""

import copy
import json
from pathlib import Path

import pytest

from drake_flowfield import results

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _records():
    return {kind: json.loads((RESULTS / f"{kind}.json").read_text(encoding="utf-8"))
            for kind in results.KINDS}


@pytest.mark.parametrize("kind", results.KINDS)
def test_every_results_page_is_rerendered_byte_for_byte_from_its_file(kind):
    page = (RESULTS / f"{kind}.md").read_text(encoding="utf-8")
    assert results.render_file(RESULTS / f"{kind}.json") == page
    assert results.render_dir(RESULTS, check=True) == []


@pytest.mark.parametrize("kind", results.KINDS)
def test_every_record_says_where_it_comes_from(kind):
    record = _records()[kind]
    assert record["kind"] == kind
    p = record["provenance"]
    assert p["command"].split()[0] in ("drake-flowfield", "python")
    assert "--results" in p["command"]
    assert p["version"] and p["date"].endswith("Z")
    machine = p["machine"]
    assert machine["cpus"] >= 1
    assert len(machine["load_average_start"]) == 3 and len(machine["load_average_end"]) == 3
    page = (RESULTS / f"{kind}.md").read_text(encoding="utf-8")
    assert f"`{p['command']}`" in page and p["date"] in page
    assert " / ".join(f"{v:.2f}" for v in machine["load_average_start"]) in page


def test_a_changed_number_changes_the_page(tmp_path):
    """The check can fail: a record edited by hand no longer renders its page."""
    record = copy.deepcopy(_records()["demo"])
    (tmp_path / "demo.json").write_text(json.dumps(record))
    (tmp_path / "demo.md").write_text(results.render(record, "demo.json"))
    assert results.render_dir(tmp_path, check=True) == []
    record["data"]["gated"]["pull_force_mean_N"] += 1.0
    (tmp_path / "demo.json").write_text(json.dumps(record))
    assert results.render_dir(tmp_path, check=True) == [tmp_path / "demo.md"]
    assert results.main(["--check", str(tmp_path)]) == 1
    assert results.main([str(tmp_path)]) == 0 and results.render_dir(tmp_path, check=True) == []


def test_write_results_writes_the_record_and_its_page(tmp_path):
    prov = results.Provenance(["drake-flowfield", "demo", "--results", str(tmp_path)])
    record = _records()["robustness"]
    json_path, page = results.write_results("robustness", record["data"], tmp_path, prov)
    written = json.loads(json_path.read_text())
    assert written["provenance"]["command"] == f"drake-flowfield demo --results {tmp_path}"
    assert page.read_text() == results.render_file(json_path)


def test_the_commands_offer_results():
    from drake_flowfield.bench.__main__ import build_parser as perf
    from drake_flowfield.bench.lasa import build_parser as lasa
    from drake_flowfield.cli import build_parser

    parser = build_parser()
    for argv in (["demo", "--out", "o", "--results", "r"],
                 ["robustness", "s.json", "--out", "o", "--results", "r"]):
        assert parser.parse_args(argv).results == "r"
    assert str(lasa().parse_args(["--out", "o", "--results", "r"]).results) == "r"
    assert perf().parse_args(["--results", "r"]).results == "r"

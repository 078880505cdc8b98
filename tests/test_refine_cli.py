"""``run`` with a refining grasp writes the refined skill; ``refine`` gives it again offline."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_flowfield import FlowField
from drake_flowfield.cli import main
from refine_cases import GOLDEN

SCENARIO = "examples/refine_B.yaml"


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    """``drake-flowfield run`` of examples/refine_B.yaml on the golden B, 6.3 s."""
    from pathlib import Path

    tmp = tmp_path_factory.mktemp("refine_cli")
    text = (Path(__file__).parents[1] / SCENARIO).read_text()
    text = text.replace("  - name: B                   # built-in letter, taught in simulation "
                        "(as by the demo)",
                        f"  - name: B\n    file: {GOLDEN / 'skill_B_gated.json'}")
    text = text.replace("duration: 10.0", "duration: 6.3")          # past the release
    assert "file:" in text
    scenario = tmp / "refine_B.yaml"
    scenario.write_text(text)
    assert main(["run", str(scenario), "--out", str(tmp / "out")]) == 0
    return tmp, scenario


def test_run_writes_the_refined_skill_and_says_what_was_corrected(run_out):
    tmp, _ = run_out
    out = tmp / "out"
    summary = json.loads((out / "summary_refine_B_gated.json").read_text())
    (c,) = summary["corrections"]
    assert c["kind"] == "correction" and c["skill"] == "B"
    assert 0.6 < c["arc"][0] < c["arc"][1] < 0.92 and 0.015 < c["max_shift"] < 0.022
    refined = FlowField.load(out / "B_refined.json")
    original = FlowField.load(GOLDEN / "skill_B_gated.json")
    assert refined.n_components_ == original.n_components_
    assert np.abs(refined.means_ - original.means_).max() > 0.01
    untouched = np.setdiff1d(np.arange(original.n_components_), c["components"])
    np.testing.assert_array_equal(refined.means_[untouched], original.means_[untouched])


def test_refine_offline_gives_the_skill_run_refined(run_out, capsys):
    tmp, scenario = run_out
    new = tmp / "B_offline.json"
    assert main(["refine", str(GOLDEN / "skill_B_gated.json"), str(scenario),
                 str(tmp / "out" / "refine_B_gated.npz"), "--out", str(new)]) == 0
    assert "corrected B over 0.6" in capsys.readouterr().out
    offline, online = FlowField.load(new), FlowField.load(tmp / "out" / "B_refined.json")
    # The run's logs sample the tip a plant step after the refiner does: a fraction of a mm.
    assert np.abs(offline.means_ - online.means_).max() < 5e-4           # [m]


def test_refine_refuses_what_is_not_a_correction(run_out, tmp_path, capsys):
    tmp, scenario = run_out
    skill_A = str(GOLDEN / "skill_A_gated.json")          # the grasp is not in A's region
    assert main(["refine", skill_A, str(scenario), str(tmp / "out" / "refine_B_gated.npz"),
                 "--out", str(tmp_path / "A.json")]) == 2
    err = capsys.readouterr()
    assert "a pull, not a correction" in err.out and "no file written" in err.err
    assert not (tmp_path / "A.json").exists()
    assert main(["refine", skill_A, str(scenario), str(tmp / "out" / "refine_B_gated.npz"),
                 "--out", str(tmp_path / "A.txt")]) == 2
    assert "--out: expected a .json" in capsys.readouterr().err

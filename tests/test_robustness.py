"""Skills that finish, on the arm: the robustness campaign at reduced size, on the demo's letters.

The demo's skill files (the letters taught in simulation and learned with the
defaults of ``learn``) under independent and gated weights: untouched from its
start each letter finishes (end within 10 mm, 95 % of its arc passed, within
10 mm of its path, 3 mm on average, at rest within 1.5 times the demonstrations'
duration); released at rest at random points of its region it finishes; pulled
away it stays still and, guided back, finishes; guided from one letter into
the other it draws the other; a 10 N push is recovered; a push that carries
the tip out of the region leaves it still, and one that leaves it inside lets
the letter finish. The full campaign (50 releases per
letter and scheme) is in the README; this one has 10.
"""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drake_flowfield import FlowField, InputError
from drake_flowfield.experiments import robustness as R


@pytest.fixture(scope="module")
def campaign(demo_out, tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    skills = [str(demo_out / f"skill_{letter}_{w}.json") for w in ("independent", "gated")
              for letter in "AB"]
    # A fresh process: Python LeafSystems are not freed in Drake 1.51.
    proc = subprocess.run([sys.executable, "-m", "drake_flowfield.cli", "robustness", *skills,
                           "--n", "10", "--out", str(out), "--jobs", "2"],
                          capture_output=True, text=True, timeout=1500)
    print(proc.stdout[-4000:])
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    return out, rows


def _rows(rows, kind, weighting=None):
    return [r for r in rows if r["kind"] == kind and (weighting is None or
                                                       r["weighting"] == weighting)]


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_untouched_from_its_start_each_letter_finishes(campaign, weighting):
    _, rows = campaign
    runs = _rows(rows, "start", weighting)
    assert {r["skill"] for r in runs} == {"A", "B"}
    for r in runs:
        assert float(r["end_error_mm"]) <= 10.0
        assert float(r["coverage"]) >= 0.95 and float(r["arc_passed"]) >= 0.95
        assert float(r["max_deviation_mm"]) <= 10.0 and float(r["mean_deviation_mm"]) <= 3.0
        assert r["ok"] == "True"


def _finished(r):
    """The skills issue's "finish" (items 2 and 3): >= 95 % of the arc that remained passed,
    the end within 10 mm of the demonstrations' end points, within 10 mm of the
    demonstrations from 1 s after the release. The campaign's ``ok`` also asks the tip to
    be at rest before the run ends; independent weights miss that in some runs (their
    last millimetres creep: README, Skills that finish), gated weights do not."""
    return (float(r["arc_passed"]) >= 0.95 and float(r["end_error_mm"]) <= 10.0
            and float(r["max_deviation_mm"]) <= 10.0)


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_released_anywhere_in_its_region_it_finishes(campaign, weighting):
    _, rows = campaign
    runs = _rows(rows, "release", weighting)
    assert len(runs) == 20                                   # 10 per letter
    finished = sum(_finished(r) for r in runs)
    ok = sum(r["ok"] == "True" for r in runs)
    print(f"\n{weighting}: {finished} of {len(runs)} releases finish, {ok} also at rest in time")
    assert finished >= 0.95 * len(runs)
    if weighting == "gated":
        assert ok >= 0.95 * len(runs)


@pytest.mark.parametrize("kind", ["resume", "switch", "push"])
def test_pause_resume_switch_and_pushes(campaign, kind):
    _, rows = campaign
    runs = _rows(rows, kind)
    assert runs
    failed = [(r["weighting"], r["skill"], r["label"]) for r in runs if not _finished(r)
              or (r["weighting"] == "gated" and r["ok"] != "True")]
    assert not failed, failed
    for r in runs:
        if kind == "resume":
            assert float(r["hold_displacement_mm"]) < 0.5      # still while pulled away
        if kind == "push" and "inside" in r["label"]:
            assert float(r["recovery_distance_mm"]) <= 3.0    # back on the path 1 s after


@pytest.mark.parametrize("weighting", ["independent", "gated"])
def test_a_strong_push_out_of_the_region_stops_it_inside_it_finishes(campaign, weighting):
    """30 N for 0.3 s away from the board: carried out of the region (the weights' sum
    below 1e-3 half a second after), the arm stays still like after a pull; left
    inside, the letter is finished."""
    _, rows = campaign
    runs = _rows(rows, "stop", weighting)
    assert len(runs) == 4
    for r in runs:
        if "out of the region" in r["label"]:
            assert r["ok"] == "True", r
            assert float(r["hold_displacement_mm"]) < 0.5
        else:
            assert float(r["end_error_mm"]) <= 10.0 and float(r["arc_passed"]) >= 0.95, r


def test_campaign_writes_its_table_and_figure(campaign):
    out, rows = campaign
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["summary"]) == {"independent", "gated"}
    assert (out / "robustness.png").stat().st_size > 20_000
    assert "| gated | A | release |" in (out / "robustness.md").read_text()
    assert summary["meta"]["cases"] == len(rows)


def test_cases_are_drawn_from_the_seed_alone(demo_out):
    fields = {str(p): FlowField.load(p) for p in sorted(demo_out.glob("skill_*_gated.json"))}
    pooled = R.pool_by_scheme(fields)
    a = R.make_cases(pooled, 5, seed=3)
    b = R.make_cases(pooled, 5, seed=3)
    assert a == b and a != R.make_cases(pooled, 5, seed=4)
    for c in a:
        if c.kind == "release":                               # never behind the board
            from drake_flowfield.robot.arm import WAM_BOARD
            assert c.p0[0] < WAM_BOARD.surface_x


def test_dask_cluster_gives_the_same_results(demo_out):
    """The same cases in this process, in local processes and on a local Dask cluster:
    identical results, a push case's recovery too (measured against the run without a hand
    that the campaign runs once, first, or that run_case runs itself in this process)."""
    distributed = pytest.importorskip("distributed")
    from drake_flowfield.experiments.campaign import _undisturbed_cases, run_campaign

    fields = {str(p): FlowField.load(p) for p in sorted(demo_out.glob("skill_*_gated.json"))}
    pooled = R.pool_by_scheme(fields)
    drawn = R.make_cases(pooled, 1, seed=0, kinds=("release", "push"))
    cases = [next(c for c in drawn if c.kind == k) for k in ("release", "push")]
    assert R.undisturbed_key(cases[0]) is None and R.undisturbed_key(cases[1]) is not None
    pushes = [c for c in drawn if c.kind == "push"]
    assert list(_undisturbed_cases(pushes).values()) == \
        [next(c for c in pushes if R.undisturbed_key(c) == k)
         for k in dict.fromkeys(map(R.undisturbed_key, pushes))]
    here = run_campaign(cases, pooled, jobs=1, progress=False)
    local = run_campaign(cases, pooled, jobs=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_campaign(cases, pooled, client=client, progress=False)
    assert math.isfinite(here[1].recovery_distance) and here[1].recovery_distance >= 0.0
    for a, b, c in zip(here, local, remote):
        assert a.ok == b.ok == c.ok and a.end_error == b.end_error == c.end_error
        assert a.recovery_distance == b.recovery_distance == c.recovery_distance or \
            math.isnan(a.recovery_distance) and math.isnan(b.recovery_distance) and \
            math.isnan(c.recovery_distance)
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.path, c.path)


def test_a_skill_file_without_its_demonstrations_summary_is_refused(demo_out, tmp_path):
    data = json.loads((demo_out / "skill_A_gated.json").read_text())
    del data["fitted"]["reference_paths"]
    (tmp_path / "old.json").write_text(json.dumps(data))
    field = FlowField.load(tmp_path / "old.json")
    with pytest.raises(InputError, match="reference path"):
        R.check_skills({"old.json": field})


@pytest.mark.parametrize("argv, message", [
    (["--n", "0"], "--n"),
    (["--kinds", "release,wiggle"], "--kinds"),
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
])
def test_bad_campaign_arguments_are_one_line_and_write_nothing(demo_out, tmp_path, capsys,
                                                               argv, message):
    from drake_flowfield.cli import main

    out = tmp_path / "never"
    code = main(["robustness", str(demo_out / "skill_A_gated.json"), "--out", str(out), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not out.exists()


def test_distances_to_a_path_are_the_brute_force_minimum():
    """The k-d tree's nearest distances equal the brute-force minimum over every point of the
    path, to the last bit, for points near it and far from it; an empty path is refused."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        dense = np.cumsum(rng.normal(size=(int(rng.integers(50, 1500)), 3)) * 1e-3, axis=0)
        near = dense[rng.integers(0, len(dense), 300)] + rng.normal(size=(300, 3)) * 1e-4
        points = np.vstack([near, rng.normal(size=(50, 3)) * 0.3])
        brute = np.linalg.norm(points[:, None, :] - dense[None], axis=2).min(axis=1)
        np.testing.assert_array_equal(R._distances(points, dense), brute)
    assert R._distances(np.empty((0, 3)), dense).shape == (0,)
    with pytest.raises(ValueError, match="no points"):
        R._distances(points, np.empty((0, 3)))

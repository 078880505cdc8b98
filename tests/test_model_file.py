"""The model file, version 2: what it stores, what it refuses, and version-1 files."""

import json

import numpy as np
import pytest

from drake_flowfield import FlowField, demonstrations_to_xy, load_letter
from drake_flowfield._validate import InputError
from drake_flowfield.learning.model_file import FORMAT_VERSION

V2_KEYS = ("weighting", "start_points", "end_points", "bic", "bic_scores")


@pytest.fixture(scope="module")
def skill():
    letter = load_letter("A")
    X, Xdot, groups = demonstrations_to_xy(letter.demos, dt=letter.dt, return_groups=True)
    return FlowField(n_components=6, weighting="gated").fit(X, Xdot, groups)


def _round_trip(field, tmp_path, name="m.json"):
    return FlowField.load(field.save(tmp_path / name))


def test_version_2_stores_the_fitted_scheme_the_ends_and_the_bic(skill, tmp_path):
    assert FORMAT_VERSION == 2
    data = json.loads(skill.save(tmp_path / "m.json").read_text())
    assert data["version"] == 2 and data["fitted"]["weighting"] == "gated"
    back = _round_trip(skill, tmp_path)
    assert back.weighting_ == "gated"
    np.testing.assert_array_equal(back.start_points_, skill.start_points_)
    np.testing.assert_array_equal(back.end_points_, skill.end_points_)
    assert back.bic_ == skill.bic_ and back.bic_scores_ == skill.bic_scores_
    assert back.c_ == skill.c_


def test_a_union_round_trips_its_skills_points(skill, tmp_path):
    both = FlowField.union([skill, skill], names=["A", "A2"])
    back = _round_trip(both, tmp_path)
    assert back.skill_names_ == ["A", "A2"] and back.start_points_.shape == (2, 2)
    np.testing.assert_array_equal(back.start_points_, both.start_points_)
    assert np.isnan(back.bic_) and back.bic_scores_ == {}


def _version_1(field):
    """``field`` as a version-1 file held it."""
    data = field.to_dict()
    data["version"] = 1
    for key in V2_KEYS:
        del data["fitted"][key]
    return data


def test_version_1_files_still_load(skill, tmp_path):
    old = FlowField.from_dict(_version_1(skill))
    assert old.weighting_ == old.weighting == "gated"         # the file's scheme
    assert old.start_points_.shape == old.end_points_.shape == (1, 2)
    assert np.all(np.isnan(old.start_points_)) and np.all(np.isnan(old.end_points_))
    assert np.isnan(old.bic_) and old.bic_scores_ == {}
    X = skill.means_ + 0.1
    np.testing.assert_array_equal(old.velocity(X), skill.velocity(X))
    # Saved again (version 2): the unknown points are written as null, read back as NaN.
    path = old.save(tmp_path / "again.json")
    data = json.loads(path.read_text())
    assert data["version"] == 2 and data["fitted"]["start_points"] == [None]
    assert data["fitted"]["bic"] is None
    again = FlowField.load(path)
    assert np.all(np.isnan(again.start_points_))
    # A union of a version-1 skill and a fitted one: known and unknown rows side by side.
    both = FlowField.union([old, skill])
    assert np.all(np.isnan(both.start_points_[0]))
    np.testing.assert_array_equal(both.start_points_[1], skill.start_points_[0])
    np.testing.assert_array_equal(_round_trip(both, tmp_path, "u.json").start_points_[1],
                                  skill.start_points_[0])


@pytest.mark.parametrize("edit, match", [
    (lambda f: f.update(weighting="softmax"), "fitted.weighting must be one of"),
    (lambda f: f.pop("start_points"), "fitted.start_points must be a list of 1"),
    (lambda f: f.update(end_points=[[1.0, 2.0, 3.0]]), r"fitted.end_points has shape \(3,\)"),
    (lambda f: f.update(start_points=[[1.0, float("nan")]]), "start_points contains NaN"),
    (lambda f: f.update(bic="low"), "fitted.bic must be a number or null"),
    (lambda f: f.update(bic_scores={"three": 1.0}), "bic_scores must map"),
])
def test_bad_version_2_fields_are_refused(skill, edit, match):
    data = skill.to_dict()
    edit(data["fitted"])
    with pytest.raises(InputError, match=match):
        FlowField.from_dict(data)


def test_the_fitted_gate_radii_are_stored_and_older_files_take_the_params(skill, tmp_path):
    data = json.loads(skill.save(tmp_path / "m.json").read_text())
    assert data["fitted"]["gate_radii"] == [3.0, 5.0]
    assert _round_trip(skill, tmp_path).gate_radii_ == (3.0, 5.0)
    older = skill.to_dict()
    del older["fitted"]["gate_radii"]                 # a version-2 file written before
    older["params"]["gate_radii"] = [2.5, 6.0]
    back = FlowField.from_dict(older)
    assert back.gate_radii_ == (2.5, 6.0)             # the params' radii
    assert FlowField.from_dict(_version_1(skill)).gate_radii_ == (3.0, 5.0)
    edited = skill.to_dict()
    edited["params"]["gate_radii"] = [3.0, 9.0]       # a gated file edited by hand
    with pytest.raises(InputError, match=r"gate_radii: the gated local systems were fitted "
                                         r"under gate radii \(3.0, 5.0\)"):
        FlowField.from_dict(edited)
    edited = skill.to_dict()
    edited["fitted"]["gate_radii"] = [5.0, 3.0]
    with pytest.raises(InputError, match="fitted.gate_radii: need 0 < inner < outer"):
        FlowField.from_dict(edited)


def test_a_file_whose_scheme_is_not_the_fitted_one_is_refused(skill):
    data = skill.to_dict()
    data["params"]["weighting"] = "independent"      # a file edited by hand
    with pytest.raises(InputError, match="fitted under 'gated' weights, not under "
                                         "params.weighting 'independent'"):
        FlowField.from_dict(data)


def test_a_refined_skill_keeps_its_corrections_in_the_file(tmp_path):
    import copy
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from refine_cases import GOLDEN, bulge

    field = FlowField.load(GOLDEN / "skill_B_gated.json")
    assert not hasattr(field, "corrections_")        # an original's file holds none
    X, t = bulge(field, arc=(0.62, 0.88), centre=[0.0, -0.155, 0.40])
    refined = copy.deepcopy(field).refine(X, t)
    loaded = FlowField.load(refined.save(tmp_path / "B_refined.json"))
    (c,) = loaded.corrections_
    assert c["skill"] == "B" and c["components"] == refined.corrections_[0]["components"]
    assert c["arc"] == pytest.approx(refined.corrections_[0]["arc"], abs=0)
    np.testing.assert_array_equal(loaded.means_, refined.means_)
    data = json.loads((tmp_path / "B_refined.json").read_text())
    data["fitted"]["corrections"] = [{"skill": "B", "arc": "wide"}, 3]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="fitted.corrections must be a list of objects"):
        FlowField.load(tmp_path / "bad.json")

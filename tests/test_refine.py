"""FlowField.refine: a hand's correction replaces the stretch it covers, and only that."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from drake_flowfield._validate import InputError
from drake_flowfield.learning.refine import PullNotCorrection, own_path
from refine_cases import bulge, distances, skill

# B's lower bowl (a quarter of the arc, 2 cm outward from the bowl's centre); A's right leg.
CASES = {"B": dict(arc=(0.62, 0.88), centre=[0.0, -0.155, 0.40]),
         "A": dict(arc=(0.05, 0.27), direction=[0.0, 0.85, 0.53])}


@pytest.fixture(scope="module", params=sorted(CASES))
def refined(request):
    name = request.param
    field = skill(name)
    X, t = bulge(field, **CASES[name])
    new = copy.deepcopy(field).refine(X, t)
    return name, field, new, X, t


def _stretch_masks(field, arc, margin=0.05):
    P, s = own_path(field, 0)
    u = s / s[-1]
    return P, (u < arc[0] - margin) | (u > arc[1] + margin)


def test_the_refined_skill_draws_the_hand_path(refined):
    name, field, new, X, _ = refined
    P2, _ = own_path(new, 0)
    # The hand's path is drawn: 0.85 mm (B) and 1.13 mm (A) at most, measured.
    assert distances(X, P2).max() < 1.5e-3                   # [m]
    assert new.corrections_[0]["residual"] == pytest.approx(distances(X, P2).max(), abs=5e-4)
    assert new.corrections_[0]["skill"] == name
    a, b = new.corrections_[0]["arc"]
    assert abs(a - CASES[name]["arc"][0]) < 0.01 and abs(b - CASES[name]["arc"][1]) < 0.01
    assert new.corrections_[0]["max_shift"] == pytest.approx(0.02, abs=1e-3)


def test_elsewhere_the_path_is_the_original(refined):
    name, field, new, X, _ = refined
    P, far = _stretch_masks(field, CASES[name]["arc"])
    P2, _ = own_path(new, 0)
    assert distances(P[far], P2).max() < 1e-3                 # [m]
    assert np.linalg.norm(P2[-1] - P[-1]) < 1e-3                 # it still finishes there


def test_components_far_from_the_hand_are_unchanged(refined):
    _, field, new, X, _ = refined
    far = field.mahalanobis(X).min(axis=0) > 3.0
    assert far.sum() > field.n_components_ // 2
    for name in ("means_", "covariances_", "A_", "b_", "attractors_", "component_c_"):
        np.testing.assert_allclose(getattr(new, name)[far], getattr(field, name)[far],
                                   rtol=0, atol=1e-12)
    moved = np.linalg.norm(new.means_ - field.means_, axis=1) > 1e-3
    assert moved.sum() >= 5 and not np.any(moved & far)
    assert new.n_components_ == field.n_components_


def test_every_local_system_still_contracts_at_its_rate(refined):
    _, field, new, _, _ = refined
    sym = lambda A: np.linalg.eigvalsh(A + np.swapaxes(A, 1, 2))      # noqa: E731
    np.testing.assert_allclose(sym(new.A_), sym(field.A_), rtol=0, atol=1e-9)
    assert np.all(sym(new.A_)[field.weights(field.means_).sum(0) > 0].max(axis=1) < 0)


def test_the_offsets_give_the_target_velocity_along_the_corrected_path(monkeypatch):
    """fit_offsets: the field's velocity along the target path, before and after the fit."""
    from drake_flowfield.learning import refine

    field = skill("B")
    X, t = bulge(field, **CASES["B"])
    seen = {}
    fit = refine.fit_offsets

    def spy(f, update, target, **kw):
        seen.update(target=target, before=f.velocity(target.points), b=f.b_.copy(),
                    attractors=f.attractors_.copy(), update=list(update))
        return fit(f, update, target, **kw)

    monkeypatch.setattr(refine, "fit_offsets", spy)
    new = copy.deepcopy(field).refine(X, t)
    target = seen["target"]
    speed = np.linalg.norm(target.velocities, axis=1)
    error = lambda V: np.median(np.linalg.norm(V - target.velocities, axis=1) / speed)  # noqa
    # Measured: the median relative error 0.153 before the fit, 0.037 after.
    assert error(seen["before"]) > 0.1 and error(new.velocity(target.points)) < 0.06
    untouched = np.setdiff1d(np.arange(field.n_components_), seen["update"])
    np.testing.assert_array_equal(new.b_[untouched], seen["b"][untouched])
    # The attractor and offset of each refitted chained system stay consistent.
    np.testing.assert_allclose(np.einsum("kij,kj->ki", new.A_, new.attractors_), -new.b_,
                               rtol=0, atol=1e-12)


def test_a_second_correction_moves_the_stretch_closer_to_the_second_hand():
    field = skill("B")
    X1, t = bulge(field, height=0.02, **CASES["B"])
    once = copy.deepcopy(field).refine(X1, t)
    X2, t2 = bulge(field, height=0.01, **CASES["B"])
    P1, _ = own_path(once, 0)
    twice = copy.deepcopy(once).refine(X2, t2)
    P2, _ = own_path(twice, 0)
    before, after = distances(X2, P1).max(), distances(X2, P2).max()
    assert after < 1.5e-3 and after < 0.2 * before           # [m] (0.73 mm from 10.2 mm)
    assert len(twice.corrections_) == 2


def test_a_hand_that_holds_the_tip_still_for_most_of_the_grasp_still_corrects():
    """(A person in live grasps, waits, guides, waits: the median rate is a hold's 0.)"""
    field = skill("B")
    X, t = bulge(field, **CASES["B"])
    hold = 2 * len(X)
    Xh = np.vstack([np.repeat(X[:1], hold, axis=0), X, np.repeat(X[-1:], hold, axis=0)])
    th = np.arange(len(Xh)) * 0.01
    once = copy.deepcopy(field).refine(Xh, th)
    plain = copy.deepcopy(field).refine(X, t)
    c = once.corrections_[0]
    assert c["samples"] <= len(X) + 2 and c["arc"] == pytest.approx(
        plain.corrections_[0]["arc"], abs=0.01)
    np.testing.assert_allclose(once.means_, plain.means_, rtol=0, atol=1e-3)


def test_a_path_that_leaves_the_region_is_a_pull():
    field = skill("B")
    X, t = bulge(field, height=0.10, **CASES["B"])
    before = copy.deepcopy(field)
    with pytest.raises(PullNotCorrection, match="a pull, not a correction"):
        field.refine(X, t)
    np.testing.assert_array_equal(field.means_, before.means_)
    assert not hasattr(field, "corrections_")


@pytest.mark.parametrize("bad, match", [
    (lambda X, t: (X[:4], t[:4]), "at least 5 samples"),
    (lambda X, t: (np.where(np.arange(len(X))[:, None] == 3, np.nan, X), t),
     "X: .*NaN|X: .*finite"),
    (lambda X, t: (X[:, :2], t), "X: .*3"),
    (lambda X, t: (X, t[::-1]), "t: sample times must be finite and strictly increasing"),
    (lambda X, t: (X, t[:-1]), "t: expected"),
])
def test_bad_corrections_are_refused_by_name(bad, match):
    field = skill("B")
    X, t = bulge(field, **CASES["B"])
    with pytest.raises(InputError, match=match):
        field.refine(*bad(X, t))

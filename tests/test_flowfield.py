"""The FlowField learning core: weights, c, derivatives, far field, letters, files."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.distance import cdist
from sklearn.exceptions import NotFittedError

from drake_flowfield import WEIGHTINGS, FlowField, demonstrations_to_xy, load_letter
from drake_flowfield._validate import InputError
from drake_flowfield.learning.flowfield import FORMAT_VERSION


@pytest.fixture(scope="module")
def letter_data():
    out = {}
    for name in "AB":
        letter = load_letter(name)
        X, Xdot = demonstrations_to_xy(letter.demos, dt=letter.dt)
        out[name] = (letter, X, Xdot)
    return out


@pytest.fixture(scope="module")
def fields_a(letter_data):
    _, X, Xdot = letter_data["A"]
    return {w: FlowField(n_components=8, weighting=w).fit(X, Xdot) for w in WEIGHTINGS}


def _points_near_and_between(field, rng, n=40):
    mu = field.means_
    K = len(mu)
    i, j = rng.integers(0, K, n), rng.integers(0, K, n)
    t = rng.uniform(0, 1, (n, 1))
    between = mu[i] + t * (mu[j] - mu[i])
    near = mu[i] + np.einsum("nij,nj->ni", np.linalg.cholesky(field.covariances_[i]),
                             rng.normal(size=(n, field.dim_)) * 2.0)
    return np.vstack([between, near])


def test_import_does_not_load_drake():
    code = "import sys, drake_flowfield; print(any(m.startswith('pydrake') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_independent_weights_bounded_and_one_at_own_mean(fields_a):
    field = fields_a["independent"]
    rng = np.random.default_rng(0)
    X = np.vstack([_points_near_and_between(field, rng, 200), rng.uniform(-50, 50, (500, 2))])
    H = field.weights(X)
    assert H.shape == (len(X), field.n_components_)
    assert H.min() >= 0.0 and H.max() <= 1.0
    H_at_means = field.weights(field.means_)
    assert np.all(np.diag(H_at_means) == 1.0)


def test_independent_weight_unchanged_when_another_component_removed(fields_a):
    field = fields_a["independent"]
    data = field.to_dict()
    drop = 3
    for key in ("means", "covariances", "A", "b", "component_c", "component_skill", "attractors"):
        data["fitted"][key] = [v for i, v in enumerate(data["fitted"][key]) if i != drop]
    reduced = FlowField.from_dict(data)
    X = _points_near_and_between(field, np.random.default_rng(1), 100)
    keep = [k for k in range(field.n_components_) if k != drop]
    np.testing.assert_array_equal(field.weights(X)[:, keep], reduced.weights(X))


def test_gmm_weights_sum_to_one_everywhere(fields_a):
    field = fields_a["gmm"]
    rng = np.random.default_rng(2)
    X = np.vstack([_points_near_and_between(field, rng, 200), rng.uniform(-1e4, 1e4, (500, 2))])
    np.testing.assert_allclose(field.weights(X).sum(axis=1), 1.0, rtol=0, atol=1e-12)


def test_c_minimises_corrected_criterion_not_printed_one(letter_data, fields_a):
    _, X, _ = letter_data["A"]
    field = fields_a["independent"]
    lo, hi = field.c_bounds
    grid = np.geomspace(lo, hi, 2000)
    corrected = field.c_criterion(grid, X)
    at_c = field.c_criterion(field.c_, X)
    print(f"\nc_ = {field.c_:.4f}, L(c_) = {at_c:.3f}, grid min {corrected.min():.3f} "
          f"at c = {grid[np.argmin(corrected)]:.4f}")
    assert at_c <= corrected.min() * (1 + 1e-9)
    assert 1.0 < field.c_ < 5.0
    # The criterion as printed, sum_i sum_k (h_k - 1)^2, runs to the search bound.
    r2 = field.mahalanobis(X) ** 2
    printed = [np.sum((np.exp(-0.5 * r2 / c) - 1.0) ** 2) for c in grid]
    assert np.argmin(printed) == len(grid) - 1
    assert np.all(np.diff(printed) < 0)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_acceleration_matches_finite_difference(fields_a, weighting):
    field = fields_a[weighting]
    rng = np.random.default_rng(3)
    X = _points_near_and_between(field, rng, 60)
    Xdot = rng.normal(size=X.shape) * 20.0
    acc = field.acceleration(X, Xdot)
    h = 1e-6
    v = lambda s: field.velocity(X + s * Xdot)  # noqa: E731
    # Fourth-order central difference (Richardson), truncation error O(h^4).
    fd = (8 * (v(h) - v(-h)) - (v(2 * h) - v(-2 * h))) / (12 * h)
    scale = np.maximum(np.linalg.norm(acc, axis=1), 1e-3 * np.abs(acc).max())
    rel = np.linalg.norm(acc - fd, axis=1) / scale
    print(f"\n{weighting}: max relative FD error {rel.max():.2e} over {len(X)} points")
    assert rel.max() < 1e-6


def _far_points(field, k_sigma, n=2000, seed=4):
    """Points at least k_sigma Mahalanobis units from every component."""
    rng = np.random.default_rng(seed)
    lo, hi = field.means_.min(0), field.means_.max(0)
    span = hi - lo
    X = rng.uniform(lo - 3 * span, hi + 3 * span, (n, field.dim_))
    X = np.vstack([X, field.means_ + 40 * np.sqrt(np.diagonal(field.covariances_, axis1=1, axis2=2))])
    return X[field.mahalanobis(X).min(axis=1) > k_sigma]


def test_far_field(letter_data, fields_a):
    _, _, Xdot = letter_data["A"]
    mean_speed = np.linalg.norm(Xdot, axis=1).mean()
    far = _far_points(fields_a["independent"], 12.0)
    assert len(far) > 100
    v_ind = np.linalg.norm(fields_a["independent"].velocity(far), axis=1)
    far_g = _far_points(fields_a["gated"], fields_a["gated"].gate_radii[1])
    v_gated = np.linalg.norm(fields_a["gated"].velocity(far_g), axis=1)
    v_gmm = np.linalg.norm(fields_a["gmm"].velocity(far), axis=1)
    print(f"\nmean demo speed {mean_speed:.2f}; beyond 12 sd: independent max {v_ind.max():.2e}, "
          f"gmm median {np.median(v_gmm):.1f}; gated max beyond gate {v_gated.max():.1e}")
    assert v_ind.max() < 1e-6 * mean_speed
    assert np.all(v_gated == 0.0)
    assert np.all(fields_a["gated"].acceleration(far_g, np.ones_like(far_g)) == 0.0)
    assert np.median(v_gmm) > 0.5 * mean_speed


def test_letters_rollouts_gated_at_least_as_accurate_as_independent(letter_data):
    rows = []
    for name in "AB":
        letter, X, Xdot = letter_data[name]
        res = {}
        for w in WEIGHTINGS:
            field = FlowField(n_components=8, weighting=w).fit(X, Xdot)
            dist, end = [], []
            for demo in letter.demos:
                path = field.rollout(demo[0], letter.dt, len(demo) - 1)
                dist.append(cdist(demo, path).min(axis=1).mean())
                end.append(np.linalg.norm(path[-1] - demo[-1]))
            res[w] = (np.mean(dist), np.mean(end))
            rows.append(f"{name} {w:12s} mean distance {res[w][0]:.3f}  end-point error {res[w][1]:.3f}")
        assert res["gated"][0] <= res["independent"][0] * 1.05
    print("\n" + "\n".join(rows))


def test_save_load_round_trip_bit_identical(tmp_path, fields_a):
    rng = np.random.default_rng(5)
    for w, field in fields_a.items():
        path = field.save(tmp_path / f"{w}.json")
        back = FlowField.load(path)
        X = _points_near_and_between(field, rng, 50)
        V = rng.normal(size=X.shape)
        assert back.c_ == field.c_ and back.weighting == field.weighting
        np.testing.assert_array_equal(back.weights(X), field.weights(X))
        np.testing.assert_array_equal(back.velocity(X), field.velocity(X))
        np.testing.assert_array_equal(back.acceleration(X, V), field.acceleration(X, V))


def test_saved_files_get_the_usual_permissions_and_no_temporary_is_left(tmp_path, fields_a):
    import os

    from drake_flowfield._files import atomic_path

    mask = os.umask(0o022)
    try:
        path = fields_a["gated"].save(tmp_path / "s.json")
        assert path.stat().st_mode & 0o777 == 0o644      # not mkstemp's 0600
    finally:
        os.umask(mask)
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="midway"):
        with atomic_path(path) as tmp:
            open(tmp, "w").write("half")
            raise RuntimeError("midway")
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_single_point_shapes(fields_a):
    field = fields_a["gated"]
    x = field.means_[0]
    assert field.weights(x).shape == (field.n_components_,)
    assert field.velocity(x).shape == (2,)
    assert field.acceleration(x, x).shape == (2,)
    np.testing.assert_array_equal(field.velocity(x), field.velocity(x[None])[0])


@pytest.mark.parametrize("d", [1, 3])
def test_other_dimensions_fit_a_linear_system(d):
    rng = np.random.default_rng(6)
    A = -np.eye(d) * 2.0
    X = rng.normal(size=(400, d))
    Xdot = X @ A.T + 0.5
    field = FlowField(n_components=3, weighting="gmm").fit(X, Xdot)
    np.testing.assert_allclose(field.velocity(X), Xdot, atol=1e-2)


def test_bic_chooses_number_of_clusters():
    rng = np.random.default_rng(7)
    centers = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.vstack([c + rng.normal(scale=0.5, size=(150, 2)) for c in centers])
    field = FlowField(n_components="bic", max_components=6).fit(X, np.ones_like(X))
    assert field.n_components_ == 3


def test_union_weights(fields_a, letter_data):
    _, XB, VB = letter_data["B"]
    shifted_b = FlowField(n_components=8).fit(XB + [30.0, 0.0], VB)
    both = FlowField.union([fields_a["independent"], shifted_b], names=["A", "B"])
    assert both.n_components_ == 16 and both.skill_names_ == ["A", "B"]
    assert list(both.component_skill_) == [0] * 8 + [1] * 8
    X = np.random.default_rng(8).uniform(-10, 40, (300, 2))
    np.testing.assert_array_equal(both.weights(X)[:, :8], fields_a["independent"].weights(X))
    np.testing.assert_array_equal(both.weights(X)[:, 8:], shifted_b.weights(X))
    # Under gmm weights the skills compete: the union's weights sum to one. The
    # skills' local systems are fitted under the union's scheme (another is refused).
    shifted_b_gmm = FlowField(n_components=8, weighting="gmm").fit(XB + [30.0, 0.0], VB)
    gmm = FlowField.union([fields_a["gmm"], shifted_b_gmm], weighting="gmm")
    np.testing.assert_allclose(gmm.weights(X).sum(axis=1), 1.0, atol=1e-12)
    with pytest.raises(InputError, match="fitted under 'independent' weights; refit"):
        FlowField.union([fields_a["independent"], shifted_b], weighting="gmm")
    with pytest.raises(InputError, match="different weighting schemes.*refit"):
        FlowField.union([fields_a["independent"], shifted_b_gmm])


def test_points_on_a_line_fit_with_regularised_covariances():
    t = np.linspace(0, 1, 200)
    X = np.column_stack([t, 2 * t])
    Xdot = np.tile([1.0, 2.0], (200, 1))
    for w in WEIGHTINGS:
        field = FlowField(n_components=4, weighting=w).fit(X, Xdot)
        assert np.all(np.linalg.eigvalsh(field.covariances_) > 0)
        probe = np.random.default_rng(9).uniform(-2, 3, (500, 2))
        assert np.all(np.isfinite(field.velocity(probe)))
        assert np.all(np.isfinite(field.acceleration(probe, probe)))
        V = field.velocity(X[20:-20])
        if w == "independent":
            # Its weights do not sum to one: right direction, speed off by the sum.
            cos = np.sum(V * Xdot[20:-20], axis=1) / np.linalg.norm(V, axis=1) / np.sqrt(5)
            assert cos.min() > 0.999
        else:
            np.testing.assert_allclose(V, Xdot[20:-20], rtol=0.02)


# ----------------------------------------------------------- bad input
GOOD_X = np.random.default_rng(10).normal(size=(50, 2))


@pytest.mark.parametrize("kwargs, X, Xdot, match", [
    ({}, np.full((50, 2), np.nan), GOOD_X, "X: contains NaN"),
    ({}, GOOD_X, np.where(np.eye(50, 2) > 0, np.inf, GOOD_X), "Xdot: contains NaN or inf"),
    ({}, GOOD_X, GOOD_X[:, :1], "Xdot: shape"),
    ({}, GOOD_X[:, 0], GOOD_X[:, 0], "X: expected a 2-D array"),
    ({}, np.zeros((0, 2)), np.zeros((0, 2)), "X: the array is empty"),
    ({"n_components": 8}, GOOD_X[:10], GOOD_X[:10], "too few for n_components=8"),
    ({"n_components": 0}, GOOD_X, GOOD_X, "n_components: must be >= 1"),
    ({"n_components": "many"}, GOOD_X, GOOD_X, "n_components: expected an int"),
    ({"weighting": "softmax"}, GOOD_X, GOOD_X, "weighting: unknown scheme 'softmax'"),
    ({"gate_radii": (5, 3)}, GOOD_X, GOOD_X, "gate_radii"),
    ({"c_bounds": (0, 1)}, GOOD_X, GOOD_X, "c_bounds"),
    ({}, np.ones((50, 2)), GOOD_X, "all positions are equal"),
    ({}, [["a", "b"]] * 50, GOOD_X, "X: expected an array of numbers"),
])
def test_fit_rejects_bad_input(kwargs, X, Xdot, match):
    with pytest.raises(ValueError, match=match):
        FlowField(**kwargs).fit(X, Xdot)


def test_unfitted_model_raises_not_fitted():
    with pytest.raises(NotFittedError):
        FlowField().velocity(np.zeros(2))


def test_predict_rejects_wrong_dimension_and_nan(fields_a):
    field = fields_a["gmm"]
    with pytest.raises(ValueError, match="expected 2 columns"):
        field.velocity(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="single point must have shape"):
        field.velocity(np.zeros(3))
    with pytest.raises(ValueError, match="X: contains NaN"):
        field.weights([np.nan, 0.0])
    with pytest.raises(ValueError, match="Xdot: shape"):
        field.acceleration(np.zeros((4, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="dt: must be"):
        field.rollout(np.zeros(2), -0.01, 10)
    with pytest.raises(ValueError, match="n_steps"):
        field.rollout(np.zeros(2), 0.01, -1)


def _saved(tmp_path, field):
    path = field.save(tmp_path / "m.json")
    return path, json.loads(path.read_text())


def test_load_rejects_truncated_file(tmp_path, fields_a):
    path, _ = _saved(tmp_path, fields_a["gmm"])
    path.write_text(path.read_text()[:200])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        FlowField.load(path)


def test_load_rejects_pickle(tmp_path, fields_a):
    import pickle
    path = tmp_path / "m.pkl"
    path.write_bytes(pickle.dumps({"format": "drake_flowfield.FlowField"}))
    with pytest.raises(ValueError, match="never loaded|not a valid"):
        FlowField.load(path)


def test_load_rejects_foreign_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="not a FlowField model"):
        FlowField.load(path)


def test_load_rejects_newer_version(tmp_path, fields_a):
    path, data = _saved(tmp_path, fields_a["gmm"])
    data["version"] = FORMAT_VERSION + 1
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="newer than this"):
        FlowField.load(path)


def test_load_rejects_inconsistent_shapes(tmp_path, fields_a):
    path, data = _saved(tmp_path, fields_a["gmm"])
    data["fitted"]["A"] = data["fitted"]["A"][:-1]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="fitted.A has shape"):
        FlowField.load(path)


def test_load_rejects_non_spd_covariance(tmp_path, fields_a):
    path, data = _saved(tmp_path, fields_a["gmm"])
    data["fitted"]["covariances"][0] = [[1.0, 2.0], [2.0, 1.0]]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="positive definite"):
        FlowField.load(path)


def test_load_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no model file"):
        FlowField.load(tmp_path / "absent.json")


def test_save_into_missing_folder(tmp_path, fields_a):
    with pytest.raises(ValueError, match="does not exist"):
        fields_a["gmm"].save(tmp_path / "no" / "such" / "m.json")


# ------------------------------------------------- type-stable attributes
def test_c_is_a_float_and_component_c_an_array(fields_a, letter_data):
    for field in fields_a.values():
        assert type(field.c_) is float
        assert field.component_c_.shape == (field.n_components_,)
        assert np.all(field.component_c_ == field.c_)
    _, XB, VB = letter_data["B"]
    b = FlowField(n_components=8).fit(XB + [30.0, 0.0], VB)
    assert b.c_ != fields_a["independent"].c_
    both = FlowField.union([fields_a["independent"], b], names=["A", "B"])
    np.testing.assert_array_equal(both.component_c_, np.repeat([fields_a["independent"].c_,
                                                                b.c_], 8))
    with pytest.raises(AttributeError, match="different scale factors.*component_c_"):
        both.c_
    assert "per component" in both.describe()
    same = FlowField.union([fields_a["independent"], fields_a["independent"]])
    assert same.c_ == fields_a["independent"].c_
    with pytest.raises(NotFittedError):
        FlowField().c_


def test_bic_is_the_chosen_models_and_bic_scores_the_search(fields_a):
    rng = np.random.default_rng(7)
    X = np.vstack([c + rng.normal(scale=0.5, size=(150, 2)) for c in ([0, 0], [10, 0], [0, 10])])
    searched = FlowField(n_components="bic", max_components=5).fit(X, np.ones_like(X))
    assert sorted(searched.bic_scores_) == [1, 2, 3, 4, 5]
    assert type(searched.bic_) is float
    assert searched.bic_ == searched.bic_scores_[searched.n_components_] == \
        min(searched.bic_scores_.values())
    fixed = FlowField(n_components=3).fit(X, np.ones_like(X))
    assert fixed.bic_scores_ == {3: fixed.bic_} and np.isfinite(fixed.bic_)
    assert fixed.bic_ == searched.bic_scores_[3]           # the same mixture, the same BIC
    both = FlowField.union([fields_a["gmm"], fields_a["gmm"]])
    assert np.isnan(both.bic_) and both.bic_scores_ == {}


def test_c_criterion_needs_the_positions(fields_a):
    with pytest.raises(TypeError):
        fields_a["independent"].c_criterion(2.0)


# ------------------------------------------------- start and end points
def test_start_and_end_points_are_the_demonstrations_mean_first_and_last(letter_data):
    letter, _, _ = letter_data["A"]
    X, Xdot, groups = demonstrations_to_xy(letter.demos, dt=letter.dt, return_groups=True)
    assert groups.shape == (len(X),) and list(np.unique(groups)) == list(range(len(letter.demos)))
    field = FlowField(n_components=8).fit(X, Xdot, groups=groups)
    np.testing.assert_allclose(field.start_points_, [np.mean([d[0] for d in letter.demos], 0)])
    np.testing.assert_allclose(field.end_points_, [np.mean([d[-1] for d in letter.demos], 0)])
    # Groups change nothing else, and without them X is one demonstration.
    plain = FlowField(n_components=8).fit(X, Xdot)
    np.testing.assert_array_equal(plain.velocity(X), field.velocity(X))
    np.testing.assert_array_equal(plain.start_points_, X[:1])
    np.testing.assert_array_equal(plain.end_points_, X[-1:])
    # Interleaved samples: first and last occurrence of each group, in sample order.
    inter = FlowField(n_components=2).fit(X[:8], Xdot[:8], groups=[0, 1] * 4)
    np.testing.assert_allclose(inter.start_points_, [(X[0] + X[1]) / 2])
    np.testing.assert_allclose(inter.end_points_, [(X[6] + X[7]) / 2])


def test_a_union_stacks_the_skills_start_and_end_points(letter_data):
    fields = []
    for name in "AB":
        letter, _, _ = letter_data[name]
        X, Xdot, groups = demonstrations_to_xy(letter.demos, dt=letter.dt, return_groups=True)
        fields.append(FlowField(n_components=6).fit(X, Xdot, groups))
    both = FlowField.union(fields, names=["A", "B"])
    np.testing.assert_array_equal(both.start_points_, np.vstack([f.start_points_ for f in fields]))
    np.testing.assert_array_equal(both.end_points_, np.vstack([f.end_points_ for f in fields]))
    three = FlowField.union([both, fields[0]], names=["AB", "A2"])
    assert three.skill_names_ == ["AB.A", "AB.B", "A2"]
    assert three.start_points_.shape == (3, 2)
    np.testing.assert_array_equal(three.start_points_[2], fields[0].start_points_[0])


@pytest.mark.parametrize("groups, match", [
    (np.zeros(49), r"groups: expected shape \(50,\)"),
    (np.full(50, 0.5), "groups: expected integer labels"),
    (np.array(["a"] * 50), "groups: expected integer labels"),
])
def test_fit_rejects_bad_groups(groups, match):
    with pytest.raises(InputError, match=match):
        FlowField(n_components=2).fit(GOOD_X, GOOD_X, groups=groups)

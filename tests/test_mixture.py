"""The batched EM equals scikit-learn's GaussianMixture (full covariances) to rounding."""

import warnings

import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from drake_flowfield.learning.mixture import fit_gaussian_mixture


def _sklearn(Z, k, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return GaussianMixture(k, covariance_type="full", **kw).fit(Z)


def _spirals(n_demos=4, n=400, seed=0):
    """Trajectory-like data, as demonstrations are: dense, correlated, (N, 2)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    out = []
    for _ in range(n_demos):
        r = (60.0 + 10.0 * rng.standard_normal()) * (1.0 - t) ** 1.5
        th = np.pi * (0.8 + 0.1 * rng.standard_normal()) * (1.0 - t)
        out.append(np.column_stack([r * np.cos(th), r * np.sin(th)]))
    return np.vstack(out)


def _blobs(d, n=900, seed=1):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-3.0, 3.0, size=(4, d))
    A = rng.standard_normal((4, d, d)) * 0.4
    return np.vstack([c + rng.standard_normal((n // 4, d)) @ a for c, a in zip(centers, A)])


CASES = [
    ("spirals 2-D, mm", _spirals(), 6, dict(reg_covar=1e-6, random_state=0)),
    ("spirals standardised, K = 12", None, 12, dict(reg_covar=1e-4, random_state=3)),
    ("blobs 3-D, n_init = 3", _blobs(3), 4, dict(reg_covar=1e-6, random_state=1, n_init=3)),
    ("joint [x, xdot] 6-D", _blobs(6), 5, dict(reg_covar=1e-6, random_state=2, max_iter=200)),
    ("far from the origin", _blobs(3) + 1e5, 4, dict(reg_covar=1e-6, random_state=4)),
]


@pytest.mark.parametrize("name, Z, k, kw", CASES, ids=[c[0] for c in CASES])
def test_equals_sklearn(name, Z, k, kw):
    if Z is None:
        Z = _spirals(seed=5)
        Z = (Z - Z.mean(axis=0)) / Z.std()
    ref = _sklearn(Z, k, **kw)
    ours = fit_gaussian_mixture(Z, k, **kw)
    assert ours.n_iter_ == ref.n_iter_
    assert ours.converged_ == ref.converged_
    scale = float(np.max(np.abs(ref.covariances_)))
    np.testing.assert_allclose(ours.weights_, ref.weights_, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.means_, ref.means_, rtol=0, atol=1e-9 * max(1.0, np.abs(Z).max()))
    np.testing.assert_allclose(ours.covariances_, ref.covariances_, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(ours.precisions_cholesky_, ref.precisions_cholesky_, rtol=1e-7,
                               atol=1e-9 * float(np.max(np.abs(ref.precisions_cholesky_))))
    assert ours.lower_bound_ == pytest.approx(ref.lower_bound_, rel=1e-10, abs=1e-10)
    assert ours.bic(Z) == pytest.approx(ref.bic(Z), rel=1e-10)
    np.testing.assert_allclose(ours.score_samples(Z[:50]), ref.score_samples(Z[:50]),
                               rtol=1e-10, atol=1e-9)
    assert ours.n_parameters() == ref._n_parameters()


def test_bic_search_picks_sklearns_k():
    Z = _spirals(seed=7)
    Z = (Z - Z.mean(axis=0)) / Z.std()
    ours = [fit_gaussian_mixture(Z, k, reg_covar=1e-4, random_state=0).bic(Z) for k in range(1, 9)]
    ref = [_sklearn(Z, k, reg_covar=1e-4, random_state=0).bic(Z) for k in range(1, 9)]
    assert int(np.argmin(ours)) == int(np.argmin(ref))
    np.testing.assert_allclose(ours, ref, rtol=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    (dict(Z=np.array([[0.0, np.nan], [1.0, 2.0], [2.0, 1.0]])), "NaN"),
    (dict(Z=np.ones(5)), r"\(N, d\)"),
    (dict(Z=np.zeros((0, 2))), r"\(N, d\)"),
    (dict(Z=[["a", "b"]]), "numeric"),
    (dict(Z=np.random.default_rng(0).normal(size=(3, 2)), n_components=4), "too few"),
    (dict(Z=np.random.default_rng(0).normal(size=(1, 2)), n_components=1), "too few"),
    (dict(n_components=0), "n_components"),
    (dict(n_components=True), "n_components"),
    (dict(n_components=2.5), "n_components"),
    (dict(reg_covar=-1e-6), "reg_covar"),
    (dict(tol=float("nan")), "tol"),
    (dict(max_iter=-1), "max_iter"),
    (dict(n_init="3"), "n_init"),
])
def test_bad_arguments_are_named(kwargs, match):
    args = dict(Z=_blobs(2, n=40), n_components=2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        fit_gaussian_mixture(args.pop("Z"), args.pop("n_components"), **args)


def test_collapsed_component_is_refused_with_sklearns_message():
    Z = np.vstack([np.zeros((10, 2)), np.ones((10, 2))])    # two points, repeated
    with pytest.raises(ValueError, match="ill-defined empirical covariance"):
        fit_gaussian_mixture(Z, 2, reg_covar=0.0, random_state=0)
    # With the default regularisation the same data fit, like sklearn's.
    fit = fit_gaussian_mixture(Z, 2, random_state=0)
    np.testing.assert_allclose(np.sort(fit.means_[:, 0]), [0.0, 1.0], atol=1e-12)


def test_tight_components_far_apart_match_sklearn():
    """Clusters at +-1000 with sd 1e-3: centred sums keep sklearn's precision."""
    rng = np.random.default_rng(8)
    Z = np.vstack([c + 1e-3 * rng.standard_normal((300, 2)) for c in (-1000.0, 1000.0)])
    kw = {"reg_covar": 1e-10, "random_state": 0}
    ref = _sklearn(Z, 2, **kw)
    ours = fit_gaussian_mixture(Z, 2, **kw)
    order = np.argsort(ours.means_[:, 0])
    ref_order = np.argsort(ref.means_[:, 0])
    np.testing.assert_allclose(ours.covariances_[order], ref.covariances_[ref_order], rtol=1e-7)
    assert ours.bic(Z) == pytest.approx(ref.bic(Z), rel=1e-9)
    np.testing.assert_allclose(ours.score_samples(Z), ref.score_samples(Z), rtol=1e-9)


def test_max_iter_zero_and_convergence_warning_as_sklearn():
    Z = _blobs(2, n=200)
    ref = _sklearn(Z, 3, max_iter=0, random_state=0)
    ours = fit_gaussian_mixture(Z, 3, max_iter=0, random_state=0)
    assert ours.n_iter_ == 0 and not ours.converged_
    np.testing.assert_allclose(ours.means_, ref.means_, atol=1e-12)
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        fit_gaussian_mixture(Z, 3, max_iter=1, tol=0.0, random_state=0)

"""Tests of the Gaussian-mixture-regression baseline (drake_flowfield.learning.gmr)."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from drake_flowfield.learning.gmr import GMRField

A_TRUE = np.array([[-1.5, 0.8], [-0.4, -2.0]])  # [1/s]
B_TRUE = np.array([3.0, -1.0])  # [mm/s]


def _linear_data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(scale=[20.0, 10.0], size=(n, 2)) + [5.0, -3.0]  # [mm]
    return X, X @ A_TRUE.T + B_TRUE


@pytest.mark.parametrize("k", [1, 3])
def test_recovers_a_linear_system(k):
    X, Xdot = _linear_data()
    gmr = GMRField(n_components=k, random_state=0).fit(X, Xdot)
    assert gmr.n_components_ == k
    # Every component's regression is the true A (the joint data lie on the
    # plane xdot = A x + b, so each local regression is that plane).
    np.testing.assert_allclose(gmr.regression_, np.broadcast_to(A_TRUE, (k, 2, 2)), atol=1e-6)
    # On new points, in and somewhat beyond the data, the field is A x + b.
    X_new = np.random.default_rng(1).uniform(-60.0, 60.0, size=(200, 2))
    np.testing.assert_allclose(
        gmr.velocity(X_new), X_new @ A_TRUE.T + B_TRUE, rtol=0, atol=1e-4
    )


def test_weights_sum_to_one_and_velocities_finite_kilometres_away():
    X, Xdot = _linear_data()
    gmr = GMRField(n_components=4, random_state=0).fit(X, Xdot)
    far = np.array([[1e6, 0.0], [-3e6, 2e6], [0.0, -5e6]])  # kilometres [mm]
    h = gmr.weights(far)
    assert np.all(np.isfinite(h))
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    v = gmr.velocity(far)
    assert np.all(np.isfinite(v))
    # Far away the field is the affine regression of one component, here the
    # true linear system: the baseline keeps pushing, fast.
    np.testing.assert_allclose(v, far @ A_TRUE.T + B_TRUE, rtol=1e-4)
    assert np.all(np.linalg.norm(v, axis=1) > 1e5)


def test_mahalanobis_on_position_marginals():
    X, Xdot = _linear_data()
    gmr = GMRField(n_components=1).fit(X, Xdot)
    mu, S = gmr.means_[0], gmr.covariances_[0]
    np.testing.assert_allclose(mu, X.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(S, np.cov(X.T, bias=True), rtol=1e-5)
    x = np.array([[mu[0] + 3.0 * np.sqrt(S[0, 0]), mu[1]]])
    d_expected = np.sqrt((x - mu) @ np.linalg.solve(S, (x - mu).T))[0, 0]
    np.testing.assert_allclose(gmr.mahalanobis(x)[0, 0], d_expected, rtol=1e-10)


def test_bic_selects_the_number_of_clusters():
    rng = np.random.default_rng(2)
    centres = np.array([[-100.0, 0.0], [0.0, 80.0], [100.0, 0.0]])
    X = np.vstack([c + rng.normal(scale=3.0, size=(200, 2)) for c in centres])
    Xdot = np.vstack([np.tile([10.0 * i, -5.0], (200, 1)) for i in range(3)])
    Xdot = Xdot + rng.normal(scale=0.5, size=Xdot.shape)
    gmr = GMRField(n_components="bic", max_components=6, random_state=0).fit(X, Xdot)
    assert gmr.n_components_ == 3
    assert set(gmr.bic_scores_) == set(range(1, 7))
    assert gmr.bic_ == gmr.bic_scores_[3] == min(gmr.bic_scores_.values())
    # Each cluster's velocity is recovered at its centre.
    np.testing.assert_allclose(
        gmr.velocity(centres), [[0.0, -5.0], [10.0, -5.0], [20.0, -5.0]], atol=0.3
    )


def test_rollout_is_explicit_euler():
    X, Xdot = _linear_data()
    gmr = GMRField(n_components=1).fit(X, Xdot)
    x0 = np.array([10.0, 20.0])
    path = gmr.rollout(x0, 0.01, 5)
    assert path.shape == (6, 2)
    x = x0.copy()
    for i in range(5):
        x = x + 0.01 * (A_TRUE @ x + B_TRUE)
        np.testing.assert_allclose(path[i + 1], x, atol=1e-6)


def test_bad_input_raises_clear_errors():
    X, Xdot = _linear_data(n=50)
    with pytest.raises(NotFittedError):
        GMRField().velocity(X)
    with pytest.raises(ValueError, match="n_components"):
        GMRField(n_components=0).fit(X, Xdot)
    with pytest.raises(ValueError, match="n_components"):
        GMRField(n_components="aic").fit(X, Xdot)
    with pytest.raises(ValueError, match="Xdot"):
        GMRField(n_components=2).fit(X, Xdot[:-1])
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="X: contains NaN"):
        GMRField(n_components=2).fit(bad, Xdot)
    gmr = GMRField(n_components=2).fit(X, Xdot)
    with pytest.raises(ValueError, match="X: expected 2 columns"):
        gmr.velocity(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dt"):
        gmr.rollout([0.0, 0.0], -0.01, 3)
    with pytest.raises(ValueError, match="n_steps"):
        gmr.rollout([0.0, 0.0], 0.01, 2.5)

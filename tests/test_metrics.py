"""Tests of the benchmark metrics against hand-computed cases."""

import numpy as np
import pytest

from drake_flowfield.bench import metrics as M
from drake_flowfield.learning.gmr import GMRField


def _line(n=101, length=100.0):
    """A straight line from (0, 0) to (length, 0) in n samples [mm]."""
    return np.column_stack([np.linspace(0.0, length, n), np.zeros(n)])


def _dtw_reference(a, b):
    """Textbook O(n m) double loop, as Compute_DTWD.m."""
    D = np.full((len(a) + 1, len(b) + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            D[i, j] = np.linalg.norm(a[i - 1] - b[j - 1]) + min(D[i - 1, j], D[i, j - 1], D[i - 1, j - 1])
    return D[-1, -1]


# ------------------------------------------------------------ velocities
def test_velocity_rmse_constant_offset():
    ref = np.random.default_rng(0).normal(size=(50, 2))
    pred = ref + [3.0, 4.0]
    # per point sqrt((9 + 16) / 2), the same at every point
    np.testing.assert_allclose(M.velocity_rmse_per_point(pred, ref), np.sqrt(12.5))
    assert M.velocity_rmse(pred, ref) == pytest.approx(np.sqrt(12.5))


def test_velocity_rmse_is_mean_of_per_point_roots_not_root_of_mean():
    ref = np.zeros((2, 2))
    pred = np.array([[2.0, 0.0], [0.0, 0.0]])
    # point 1: sqrt(4/2) = sqrt 2; point 2: 0; mean sqrt(2)/2 (not sqrt(1)/..)
    assert M.velocity_rmse(pred, ref) == pytest.approx(np.sqrt(2.0) / 2.0)


def test_direction_error_hand_cases():
    ref = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0], [3.0, 0.0], [0.0, 0.0]])
    c, s = np.cos(np.pi / 3), np.sin(np.pi / 3)
    pred = np.array([
        [5.0, 0.0],  # same direction, other speed: 0
        [2 * s, 2 * c],  # 60 degrees off: 1 - cos 60 = 0.5
        [-1.0, -1.0],  # opposite: 2
        [0.0, 0.0],  # field stalled, reference moving: 1
        [1.0, 0.0],  # reference has no direction: left out
    ])
    e = M.direction_errors(pred, ref)
    np.testing.assert_allclose(e[:4], [0.0, 0.5, 2.0, 1.0], atol=1e-12)
    assert np.isnan(e[4])
    assert M.direction_error(pred, ref) == pytest.approx(3.5 / 4)


# ----------------------------------------------------------------- DTW
def test_dtw_of_identical_and_time_warped_copies_is_zero():
    line = _line()
    assert M.dtw_distance(line, line) == 0.0
    # Time-warped: every sample repeated 1 to 4 times (a slower, uneven pace).
    reps = np.random.default_rng(0).integers(1, 5, size=len(line))
    warped = np.repeat(line, reps, axis=0)
    assert len(warped) > len(line)
    assert M.dtw_distance(warped, line) == 0.0
    assert M.dtw_distance(line, warped) == 0.0


def test_dtw_of_shifted_copy_is_n_times_the_shift():
    line = _line(n=101)
    shifted = line + [0.0, 2.5]
    # Every matched pair is at least 2.5 apart and any alignment matches at
    # least 101 pairs; the diagonal achieves that: 101 * 2.5.
    assert M.dtw_distance(shifted, line) == pytest.approx(101 * 2.5, rel=1e-12)


def test_dtw_matches_the_textbook_double_loop():
    rng = np.random.default_rng(3)
    a = np.cumsum(rng.normal(size=(37, 2)), axis=0)
    b = np.cumsum(rng.normal(size=(23, 2)), axis=0)
    assert M.dtw_distance(a, b) == pytest.approx(_dtw_reference(a, b), rel=1e-12)
    assert M.dtw_distance(b, a) == pytest.approx(_dtw_reference(a, b), rel=1e-12)


# ---------------------------------------------------------- swept area
def test_swept_area_of_shifted_line_is_length_times_shift():
    line = _line(n=101, length=100.0)
    assert M.swept_error_area(line + [0.0, 2.5], line) == pytest.approx(250.0, rel=1e-12)
    assert M.swept_error_area(line, line) == 0.0


def test_swept_area_ignores_timing_and_resampling():
    line = _line(n=101, length=100.0)
    warped = np.repeat(line, np.random.default_rng(0).integers(1, 5, size=101), axis=0)
    assert M.swept_error_area(warped, line) == pytest.approx(0.0, abs=1e-9)
    # A shifted copy sampled far more densely, with uneven spacing.
    u = np.sort(np.random.default_rng(1).uniform(0.0, 100.0, size=3000))
    dense = np.column_stack([np.concatenate([[0.0], u, [100.0]]), np.full(3002, -4.0)])
    assert M.swept_error_area(dense, line) == pytest.approx(400.0, rel=1e-9)


def test_swept_area_of_a_triangle_wedge():
    # Reference along the x axis; the reproduction rises linearly to 10 mm.
    # Both are straight, so arc-length resampling pairs points of equal x;
    # the quads are trapezoids that tile the triangle 0.5 * 100 * 10.
    line = _line(n=201)
    wedge = np.column_stack([line[:, 0], np.linspace(0.0, 10.0, 201)])
    assert M.swept_error_area(wedge, line) == pytest.approx(500.0, rel=1e-9)


def test_end_point_error():
    line = _line()
    assert M.end_point_error(line + [3.0, 4.0], line[-1]) == pytest.approx(5.0)


# ----------------------------------------------------------- far field
def test_far_field_grid_box_is_twice_the_extent():
    X = np.array([[0.0, 0.0], [10.0, 4.0]])
    g = M.far_field_grid(X, n_per_axis=5)
    assert g.shape == (25, 2)
    np.testing.assert_allclose(g.min(axis=0), [-5.0, -2.0])
    np.testing.assert_allclose(g.max(axis=0), [15.0, 6.0])


class _Blob:
    """One component at the origin, unit covariance; speed |x| everywhere."""

    def mahalanobis(self, X):
        return np.linalg.norm(X, axis=1, keepdims=True)

    def velocity(self, X):
        return np.asarray(X, dtype=float).copy()


def test_far_field_speed_hand_case():
    X = np.array([[-10.0, -10.0], [10.0, 10.0]])  # box [-20, 20]^2
    out = M.far_field_speed(_Blob(), X, threshold=5.0, n_per_axis=41)
    grid = M.far_field_grid(X, n_per_axis=41)
    r = np.linalg.norm(grid, axis=1)
    assert out["n_grid"] == 41 * 41
    assert out["n_far"] == int(np.sum(r > 5.0))
    assert out["max"] == pytest.approx(np.sqrt(2) * 20.0)
    assert out["median"] == pytest.approx(np.median(r[r > 5.0]))


def test_far_field_speed_of_gmr_is_large():
    rng = np.random.default_rng(0)
    X = rng.normal(scale=[20.0, 5.0], size=(500, 2))
    gmr = GMRField(n_components=2).fit(X, -X)
    out = M.far_field_speed(gmr, X)
    assert out["n_far"] > 0
    assert out["median"] > 10.0  # it keeps pushing (mm/s) far from the data


def test_metrics_reject_bad_input():
    line = _line()
    with pytest.raises(ValueError, match="Xdot_pred"):
        M.velocity_rmse(line[:-1], line)
    with pytest.raises(ValueError, match="path_b"):
        M.dtw_distance(line, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="path: contains NaN"):
        M.swept_error_area(np.full((4, 2), np.nan), line)
    with pytest.raises(ValueError, match="planar"):
        M.swept_error_area(np.zeros((4, 3)), np.ones((4, 3)))
    with pytest.raises(ValueError, match="threshold"):
        M.far_field_speed(_Blob(), line, threshold=-1.0)


# ------------------------------------------------------ target reaching
class _Field:
    """xdot = rate (x_eq - x) + omega J (x - x_eq) [mm/s]: converges to x_eq (omega = 0) or
    circles it (rate = 0)."""

    def __init__(self, x_eq=(0.0, 0.0), rate=1.0, omega=0.0):
        self.x_eq, self.rate, self.omega = np.asarray(x_eq, dtype=float), rate, omega

    def velocity(self, X):
        e = np.asarray(X, dtype=float) - self.x_eq
        return -self.rate * e + self.omega * np.column_stack([-e[:, 1], e[:, 0]])


def _euler(field, x0, dt=0.01, n=3000):
    path = [np.asarray(x0, dtype=float)]
    for _ in range(n):
        path.append(path[-1] + dt * field.velocity(path[-1][None])[0])
    return np.array(path)


def test_data_extent_is_the_largest_range():
    X = np.array([[0.0, -1.0], [10.0, 3.0], [4.0, 2.0]])
    assert M.data_extent(X) == 10.0


def test_a_field_that_converges_to_the_target_reaches_it():
    field = _Field()  # xdot = -x
    paths = [_euler(field, [10.0, 0.0]), _euler(field, [-3.0, 40.0])]
    # After 30 s the error is 40 * 0.99**3000 < 1e-11 mm and the speed likewise.
    assert M.reaches_target(field, paths, [0.0, 0.0], tolerance=0.3, stop_speed=0.05).tolist() \
        == [True, True]


def test_a_field_that_stalls_off_the_target_does_not_reach_it():
    field = _Field(x_eq=(5.0, 0.0))  # at rest at (5, 0), 5 mm from the target
    path = _euler(field, [10.0, 0.0])
    assert np.linalg.norm(field.velocity(path[-1][None])) < 1e-9
    assert not M.reaches_target(field, [path], [0.0, 0.0], tolerance=3.0, stop_speed=0.05)[0]
    # ... but it reaches a target within the tolerance of where it stalls.
    assert M.reaches_target(field, [path], [3.0, 0.0], tolerance=2.0 + 1e-9, stop_speed=0.05)[0]


def test_a_field_that_circles_the_target_does_not_reach_it():
    # Circles the origin at radius 0.2 (within the tolerance 0.3) at 0.2 mm/s > stop speed.
    field = _Field(rate=0.0, omega=1.0)
    path = [np.array([[0.0, 0.0], [0.2, 0.0]])]
    assert not M.reaches_target(field, path, [0.0, 0.0], tolerance=0.3, stop_speed=0.1)[0]
    assert M.reaches_target(field, path, [0.0, 0.0], tolerance=0.3, stop_speed=0.25)[0]


def test_reaches_target_uses_the_last_sample_only():
    field = _Field()
    passing = np.array([[10.0, 0.0], [0.0, 0.0], [10.0, 0.0]])  # through the target and away
    assert not M.reaches_target(field, [passing], [0.0, 0.0], 1.0, 1.0)[0]
    assert M.reaches_target(field, [], [0.0, 0.0], 1.0, 1.0).shape == (0,)


class _Region:
    """A fitted-field stand-in: given weights and distances."""

    def __init__(self, weighting, H, R):
        self.weighting_, self._H, self._R = weighting, np.asarray(H), np.asarray(R)

    def weights(self, X):
        return self._H

    def mahalanobis(self, X):
        return self._R


def test_in_region_rules_per_scheme():
    X = np.zeros((3, 2))
    H = [[0.0, 0.0], [1e-300, 0.0], [0.5, 0.4]]
    R = [[6.0, 7.0], [4.99, 9.0], [5.0, 5.0]]
    # gated: the weights' sum is the gate; open anywhere it is > 0.
    assert M.in_region(_Region("gated", H, R), X).tolist() == [False, True, True]
    # independent: the sum at least exp(-5**2 / 2) = 3.73e-6.
    Hi = [[3.7e-6, 0.0], [2e-6, 2e-6], [0.0, 0.0]]
    assert M.in_region(_Region("independent", Hi, R), X).tolist() == [False, True, False]
    # gmm, GMR (no weighting_): within 5 Mahalanobis units of a component.
    assert M.in_region(_Region("gmm", H, R), X).tolist() == [False, True, False]
    gmr_like = _Region(None, H, R)
    del gmr_like.weighting_
    assert M.in_region(gmr_like, X).tolist() == [False, True, False]


def test_in_region_of_fitted_fields():
    from drake_flowfield import FlowField

    rng = np.random.default_rng(0)
    X = rng.normal(scale=[20.0, 5.0], size=(400, 2))
    far = np.array([[0.0, 0.0], [15.0, 3.0], [500.0, 0.0], [0.0, 60.0]])
    gated = FlowField(n_components=2, weighting="gated").fit(X, -X)
    # The gate is open exactly within its outer radius (5) of a component.
    np.testing.assert_array_equal(M.in_region(gated, far),
                                  np.min(gated.mahalanobis(far), axis=1) < 5.0)
    assert M.in_region(gated, far).tolist() == [True, True, False, False]
    indep = FlowField(n_components=2, weighting="independent").fit(X, -X)
    assert M.in_region(indep, far).tolist() == [True, True, False, False]
    gmr = GMRField(n_components=2).fit(X, -X)
    assert M.in_region(gmr, far).tolist() == [True, True, False, False]


def test_reaching_metrics_reject_bad_input():
    field = _Field()
    with pytest.raises(ValueError, match="tolerance"):
        M.reaches_target(field, [np.zeros((2, 2))], [0.0, 0.0], -1.0, 1.0)
    with pytest.raises(ValueError, match="target"):
        M.reaches_target(field, [np.zeros((2, 2))], [0.0, 0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="radius"):
        M.in_region(_Region("gmm", [[1.0]], [[1.0]]), np.zeros((1, 2)), radius=0.0)

"""The shared argument checks: copies, not the caller's arrays; one message per kind of fault."""

import numpy as np
import pytest

from drake_flowfield import _validate
from drake_flowfield._validate import InputError


def test_checked_arrays_are_new_arrays_never_the_callers():
    x = np.array([1.0, 2.0, 3.0])
    X = np.ones((4, 3))
    for checked, given in ((_validate.vector(x, "x", 3), x), (_validate.points(X, "X"), X),
                           (_validate.points_or_point(X, "X", 3)[0], X),
                           (_validate.points_or_point(x, "x", 3)[0], x),
                           (_validate.rotation_matrix(np.eye(3), "R"), None)):
        if given is not None:
            assert not np.shares_memory(checked, given)
    kept = _validate.vector(x, "x", 3)
    x[0] = 99.0
    assert kept[0] == 1.0


def test_increasing_times_and_intervals():
    np.testing.assert_array_equal(_validate.increasing([0, 1, 3], "t", 3), [0.0, 1.0, 3.0])
    with pytest.raises(InputError, match=r"^t: expected 3 sample times \(one per sample\), got 2"):
        _validate.increasing([0, 1], "t", 3, what="sample times", count_note="one per sample")
    with pytest.raises(InputError, match="strictly increasing .1.0 follows 1.0 at index 2"):
        _validate.increasing([0, 1, 1], "t", 3)
    with pytest.raises(InputError, match="not finite at index 1"):
        _validate.increasing([0, np.nan, 1], "t", 3)
    assert _validate.time_interval(0, 2, "seg") == (0.0, 2.0)
    with pytest.raises(InputError, match="seg: needs t_end > t_start"):
        _validate.time_interval(2, 2, "seg")
    with pytest.raises(InputError, match="seg: t_start and t_end must be finite"):
        _validate.time_interval(0, np.inf, "seg")


def test_positive_finite_names_what_the_number_is():
    assert _validate.positive_finite(0.5, "dt", "the sample period") == 0.5
    for bad in (0.0, -1.0, np.nan, "soon", True):
        with pytest.raises(InputError, match="^dt: the sample period must be a finite number > 0"):
            _validate.positive_finite(bad, "dt", "the sample period")


def test_one_rotation_tolerance():
    R = np.eye(3)
    R[0, 0] += 0.4 * _validate.ROTATION_TOLERANCE     # |R R^T - I| = 0.8 tolerance
    _validate.rotation_matrix(R, "R")
    R[0, 0] += 0.2 * _validate.ROTATION_TOLERANCE     # 1.2 tolerance
    with pytest.raises(InputError, match=r"R: expected a \(3, 3\) rotation matrix \(orthonormal"):
        _validate.rotation_matrix(R, "R")
    with pytest.raises(InputError, match="determinant"):
        _validate.rotation_matrix(np.diag([1.0, 1.0, -1.0]), "R")
    with pytest.raises(InputError, match=r"got shape \(2, 2\)"):
        _validate.rotation_matrix(np.eye(2), "R")


def test_square_matrix_and_box():
    assert _validate.square_matrix([[1.0, 0.0], [0.0, 2.0]], "A").flags.c_contiguous
    with pytest.raises(InputError, match=r"A: expected a square \(3, 3\) matrix"):
        _validate.square_matrix(np.eye(2), "A", 3)
    lo, hi = _validate.box([0, 0], [1, 2], 2)
    np.testing.assert_array_equal(hi, [1.0, 2.0])
    with pytest.raises(InputError, match="lo, hi: need hi > lo"):
        _validate.box([0, 0], [1, 0], 2)

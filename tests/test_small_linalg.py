"""The kernels' small dense linear algebra (drake_flowfield.robot._small_linalg) against numpy."""

import numpy as np
import pytest

from drake_flowfield import _numba
from drake_flowfield.robot import _small_linalg as L

RNG = np.random.default_rng(11)


def _cases():
    for n, k, m in ((3, 3, 3), (6, 7, 6), (7, 7, 6), (1, 4, 2)):
        A, B = RNG.normal(size=(n, k)), RNG.normal(size=(k, m))
        x, y = RNG.normal(size=k), RNG.normal(size=n)
        yield A, B, x, y


def test_products_equal_numpys_to_rounding_and_sum_in_index_order():
    for A, B, x, y in _cases():
        np.testing.assert_allclose(L.matmul(A, B), A @ B, rtol=0, atol=1e-14)
        np.testing.assert_allclose(L.matvec(A, x), A @ x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(L.matvec(A.T, y), y @ A, rtol=0, atol=1e-14)
        assert abs(L.dot(x, x) - x @ x) <= 1e-13
        # index order: each entry is the left-to-right sum of its products
        want = 0.0
        for l in range(A.shape[1]):
            want += A[0, l] * B[l, 0]
        assert L.matmul(A, B)[0, 0] == want
    # Fortran-ordered and strided views (Drake's matrices, the position task's rows of J)
    J = np.asfortranarray(RNG.normal(size=(6, 7)))
    M = RNG.normal(size=(7, 7))
    np.testing.assert_allclose(L.matmul(J[3:], M), J[3:] @ M, rtol=0, atol=1e-14)


@pytest.mark.parametrize("n, m", [(3, 3), (6, 6), (7, 6)])
def test_solves_match_numpy_and_refuse_what_they_cannot_solve(n, m):
    A = RNG.normal(size=(n, n)) + n * np.eye(n)
    B = RNG.normal(size=(n, m))
    A0, B0 = A.copy(), B.copy()
    np.testing.assert_allclose(L.lu_solve(A, B), np.linalg.solve(A, B), rtol=1e-12, atol=1e-13)
    P = A @ A.T
    np.testing.assert_allclose(L.cholesky_solve(P, B), np.linalg.solve(P, B), rtol=1e-10,
                               atol=1e-12)
    singular = A.copy()
    singular[-1] = 0.0
    assert np.all(np.isnan(L.lu_solve(singular, B)))                 # NaN, not an exception
    assert np.all(np.isnan(L.cholesky_solve(-P, B)))                 # not positive definite
    np.testing.assert_array_equal(A, A0)                             # inputs untouched
    np.testing.assert_array_equal(B, B0)


def test_compiled_and_plain_python_agree_bit_for_bit():
    if not _numba.ENABLED:
        pytest.skip("numba is switched off: only the plain-Python versions run")
    for A, B, x, y in _cases():
        for name, args in (("matmul", (A, B)), ("matvec", (A, x)), ("matvec", (A.T, y)),
                           ("dot", (x, x))):
            fn = getattr(L, name)
            np.testing.assert_array_equal(fn(*args), _numba.python_version(fn)(*args))
    A = RNG.normal(size=(6, 6)) + 6 * np.eye(6)
    B = RNG.normal(size=(6, 6))
    for fn, M in ((L.lu_solve, A), (L.cholesky_solve, A @ A.T)):
        np.testing.assert_array_equal(fn(M, B), _numba.python_version(fn)(M, B))

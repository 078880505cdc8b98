"""Small dense linear algebra for the compiled kernels, in plain loops (no BLAS, no LAPACK).

The impedance law (:mod:`drake_flowfield.robot._law_kernel`) multiplies and
solves 3x3 to 7x7 matrices a few dozen times per control step. Called from a
numba kernel, numpy's ``@`` and ``np.linalg.solve`` go through BLAS and
LAPACK: each call checks its arguments, allocates and dispatches, which at
these sizes costs about as much as the arithmetic, and their rounding
depends on the BLAS build and on the CPU it picks its kernels for. These
loops add each entry's products in index order, whatever BLAS is installed.
Compiled with the kernels (:func:`drake_flowfield._numba.jit`); plain Python
without numba. No Drake import.
"""

from __future__ import annotations

import math

import numpy as np

from drake_flowfield._numba import jit as _jit

__all__ = ["cholesky_solve", "dot", "lu_solve", "matmul", "matvec"]


@_jit
def matmul(A, B):
    """A @ B (n, m) for A (n, k), B (k, m), each entry summed in index order."""
    n, k = A.shape
    m = B.shape[1]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for l in range(k):
                acc += A[i, l] * B[l, j]
            out[i, j] = acc
    return out


@_jit
def matvec(A, x):
    """A @ x (n,) for A (n, k), x (k,); ``x @ A`` is ``matvec(A.T, x)`` (the same products,
    summed in the same order)."""
    n, k = A.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for l in range(k):
            acc += A[i, l] * x[l]
        out[i] = acc
    return out


@_jit
def dot(x, y):
    """x . y for x, y (n,)."""
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * y[i]
    return acc


@_jit
def lu_solve(A, B):
    """X (n, m) with A X = B for A (n, n), B (n, m): Gaussian elimination with partial
    pivoting; NaN where A is singular (a zero pivot)."""
    n = A.shape[0]
    m = B.shape[1]
    L = A.copy()
    X = B.copy()
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(L[i, c]) > abs(L[p, c]):
                p = i
        if p != c:
            for j in range(n):
                L[c, j], L[p, j] = L[p, j], L[c, j]
            for j in range(m):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        piv = L[c, c]
        if piv == 0.0:
            return np.full(B.shape, np.nan)
        for i in range(c + 1, n):
            f = L[i, c] / piv
            L[i, c] = f
            for j in range(c + 1, n):
                L[i, j] -= f * L[c, j]
            for j in range(m):
                X[i, j] -= f * X[c, j]
    for j in range(m):
        for i in range(n - 1, -1, -1):
            s = X[i, j]
            for k in range(i + 1, n):
                s -= L[i, k] * X[k, j]
            X[i, j] = s / L[i, i]
    return X


@_jit
def cholesky_solve(A, B):
    """X with A X = B for symmetric positive definite A (n, n), B (n, m); NaN if A is not."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return np.full(B.shape, np.nan)
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    X = B.copy()
    m = B.shape[1]
    for c in range(m):
        for i in range(n):               # L y = b
            s = X[i, c]
            for k in range(i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):   # L^T x = y
            s = X[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


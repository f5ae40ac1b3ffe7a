"""Straight-line linear algebra for CasADi expressions: LDL^T factorisation and solves of symmetric positive definite systems."""
from __future__ import annotations

import casadi as ca


def ldl_factor(a):
    """The LDL^T factors of a symmetric positive definite CasADi ``a`` (n, n), as expressions: (lower, diag).

    ``lower[i][j]`` (i > j) are the unit-lower-triangular entries, ``diag`` the
    pivots. Textbook, no pivoting: ``a`` must be positive definite, as a mass
    matrix (twice the kinetic energy form) or a constraint Schur complement is.
    """
    n = a.shape[0]
    low = [[None] * n for _ in range(n)]
    diag = [None] * n
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d = d - low[j][k] * low[j][k] * diag[k]
        diag[j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s = s - low[i][k] * low[j][k] * diag[k]
            low[i][j] = s / d
    return low, diag


def ldl_substitute(factors, b):
    """Solve ``a x = b`` (b: (n,) CasADi vector) from :func:`ldl_factor` factors by two triangular solves; (n, 1)."""
    low, diag = factors
    n = len(diag)
    z = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - low[i][k] * z[k]
        z[i] = s
    x = [None] * n
    for i in reversed(range(n)):
        s = z[i] / diag[i]
        for k in range(i + 1, n):
            s = s - low[k][i] * x[k]
        x[i] = s
    return ca.vertcat(*x)


def ldl_solve(a, b):
    """Solve ``a x = b`` for a symmetric positive definite CasADi ``a`` (n, n) by LDL^T, as expressions of its entries.

    Returns the (n, 1) solution. What is built is the sequence of arithmetic of
    the factorisation and the two triangular solves (never a symbolic
    inverse), evaluated numerically whenever the expression is.
    """
    n = a.shape[0]
    if n == 0:
        return ca.SX(0, 1) if isinstance(a, ca.SX) else ca.MX(0, 1)
    return ldl_substitute(ldl_factor(a), b)


__all__ = ["ldl_factor", "ldl_substitute", "ldl_solve"]

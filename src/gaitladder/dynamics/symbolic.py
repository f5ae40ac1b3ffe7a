"""Conversion of sympy expressions (sums, products, powers, sin, cos) to CasADi SX, sharing common subtrees."""
from __future__ import annotations

import functools

import casadi as ca


class SympyToCasadi:
    """Convert sympy expressions to CasADi SX; ``subs`` maps every sympy symbol to its SX value."""

    def __init__(self, subs):
        self.subs = subs
        self.memo = {}

    def __call__(self, expr):
        if expr in self.memo:
            return self.memo[expr]
        out = self._convert(expr)
        self.memo[expr] = out
        return out

    def _convert(self, e):
        import sympy as sp
        if e.is_Symbol:
            return self.subs[e]
        if e.is_Number:
            return ca.SX(float(e))
        args = [self(a) for a in e.args]
        if e.is_Add:
            return functools.reduce(lambda x, y: x + y, args)
        if e.is_Mul:
            return functools.reduce(lambda x, y: x * y, args)
        if e.is_Pow:
            return args[0] ** args[1]
        if isinstance(e, sp.sin):
            return ca.sin(args[0])
        if isinstance(e, sp.cos):
            return ca.cos(args[0])
        raise TypeError(f"cannot convert {type(e).__name__} to CasADi")


__all__ = ["SympyToCasadi"]

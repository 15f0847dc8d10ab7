"""sympy → fast numeric callables, with common-subexpression elimination, compiled once.

:func:`compile_matrix` lambdifies a sympy matrix with ``cse=True`` into a numpy function of
groups of arguments, and caches it on the (immutable) expression, so each scheme, transformation
and feedback is compiled exactly once per process.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import sympy as sp


@lru_cache(maxsize=512)
def _compile(expr: sp.ImmutableMatrix, groups: tuple[tuple[sp.Symbol, ...], ...]):
    return sp.lambdify([list(g) for g in groups], expr, modules="numpy", cse=True)


def compile_matrix(expr, *groups: Sequence[sp.Symbol]):
    """A numpy function ``fun(*values)`` evaluating ``expr`` (a sympy matrix), returned as a
    float array of the matrix's shape. ``groups`` are the argument groups, e.g. ``(x, u)``; each
    value is a sequence of floats of the group's length.
    """
    expr = sp.ImmutableMatrix(expr)
    key = tuple(tuple(g) for g in groups)
    raw = _compile(expr, key)
    shape = expr.shape

    def fun(*values):
        return np.asarray(raw(*values), dtype=float).reshape(shape)

    fun.expr = expr
    return fun

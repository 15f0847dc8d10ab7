"""Generic ranks of sympy matrices decided at random points by compiled evaluation.

The entries are compiled once (:class:`~fldisc.pointwise.jets.JetProgram`, order 0) and
evaluated at :data:`POINTS` independent random points: in the prime field of p = 2⁶¹ − 1 when
every entry is a rational function of the symbols with rational coefficients (a rank found
there is a lower bound of the generic rank; it is short of it only if a nonzero minor vanishes
at every point: probability at most (D/p)^POINTS for a minor of degree D, Schwartz–Zippel
:cite:`schwartz1980fast,zippel1979probabilistic`), else in 60-digit floating point with the
tolerance of :class:`~fldisc.pointwise.arith.Reals` (an entry below 10⁻³⁰ is zero; no probability
bound). The largest rank
found is returned.
"""

from __future__ import annotations

import random

import numpy as np
import sympy as sp

from ..errors import UndecidedError
from .arith import ModPrime, OutsideDomain, Reals
from .jets import JetProgram, is_rational_program

#: Independent random points per decision.
POINTS = 2
#: Candidate points tried before the domain is declared empty.
REDRAWS = 40


def arithmetic_for(exprs, symbols):
    """ModPrime for rational data, else Reals (60 digits).

    Parameters
    ----------
    exprs : iterable of sympy expressions
    symbols : iterable of Symbols

    Returns
    -------
    Arithmetic

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> arithmetic_for([x**2], [x]).name, arithmetic_for([sp.exp(x)], [x]).name
    ('mod p', 'float')
    """
    return ModPrime() if is_rational_program(exprs, symbols) else Reals()


def generic_rank(mat, symbols, near: dict | None = None, what: str = "the matrix", seed: int = 0) -> int:
    """The largest rank of ``mat`` at :data:`POINTS` random points of its domain.

    Parameters
    ----------
    mat : sympy Matrix
        Entries in ``symbols``; any other free symbol (an undeclared constant) is sampled too, so
        the rank is the generic one over all of them, as the symbolic path decides it.
    symbols : sequence of Symbols
    near : dict, optional
        {symbol: number}: floating-point samples are then taken within about 10 % of it.
    what : str
        The matrix's name, for errors.
    seed : int

    Returns
    -------
    int

    Raises
    ------
    UndecidedError
        When no sampled point lies in the domain of the entries.
    InvalidInputError
        When an entry holds a function the compiled evaluation cannot carry.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> generic_rank(sp.Matrix([[x, y], [x**2, x*y]]), [x, y]), generic_rank(sp.Matrix([[sp.sin(x), 1]]), [x, y])
    (1, 1)
    """
    mat = sp.Matrix(mat)
    if mat.rows == 0 or mat.cols == 0:
        return 0
    entries = list(mat)
    symbols = list(symbols)
    symbols += sorted(set().union(*(e.free_symbols for e in entries)) - set(symbols), key=sp.default_sort_key)
    A = arithmetic_for(entries, symbols)
    prog = JetProgram(entries, [], symbols, A, order=0, name="entries")
    rng = random.Random(seed)
    near = near or {}
    best, found, last = 0, 0, None
    for _ in range(REDRAWS):
        values = [_sample(A, rng, s, near.get(s)) for s in symbols]
        try:
            vals = prog([], values)[0]
        except OutsideDomain as exc:
            last = exc
            continue
        M = np.array(vals, dtype=object).reshape(mat.rows, mat.cols)
        if isinstance(A, Reals):  # an entry that cancels to rounding noise is zero
            M = np.array([[v if abs(v) > A.tol else A.number(0) for v in row] for row in M], dtype=object)
        best = max(best, len(A.independent_columns(M)))
        found += 1
        if found == POINTS:
            return best
    if found:
        return best
    raise UndecidedError(f"{what}: none of {REDRAWS} random points lies in the domain where its entries "
                         f"are real and finite ({last}); give an operating point `at` inside the domain")


def _sample(A, rng, s, center):
    if isinstance(A, ModPrime):
        return A.random(rng)
    v = A.random(rng, positive=bool(s.is_positive or s.is_nonnegative),
                 center=None if center is None else float(center))
    return -v if (s.is_positive and v <= 0) else v

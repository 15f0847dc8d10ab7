"""Hypothesis strategies: random feedback-linearizable systems with known linearizing outputs.

A system is built from Brunovsky chains dz/dt = Az + Bv by a random lower-triangular polynomial
change of coordinates z = T(x), z_i = a_i x_i + p_i(x_1..x_{i−1}) (a_i nonzero integers), and a
random invertible feedback v = a(x) + b u (b a constant invertible integer matrix):

    dx/dt = DT(x)⁻¹ (A T(x) + B (a(x) + b u)),

polynomial because DT is triangular with a constant diagonal. The first coordinate of each chain,
T_{start_j}(x), is a linearizing output with relative degree the chain's length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from hypothesis import event, strategies as st

import fldisc as fd


@dataclass(frozen=True)
class Conjugate:
    """A random system with its construction: chains, starts of the chains in z, T, a, b."""

    x: tuple
    u: tuple
    chains: tuple
    starts: tuple
    T: sp.Matrix
    a: sp.Matrix
    b: sp.Matrix
    system: fd.ControlAffineSystem

    @property
    def outputs(self) -> tuple:
        """The linearizing outputs: the first coordinate T_{start_j}(x) of each chain."""
        return tuple(self.T[s] for s in self.starts)


def polynomial(draw, symbols, degree=2, terms=3, min_terms=0):
    """A sparse random integer polynomial of degree ≤ ``degree`` in ``symbols``."""
    monomials = sorted(sp.itermonomials(list(symbols), degree), key=sp.default_sort_key,
                       reverse=True)                      # shrink towards the quadratic terms
    ts = draw(st.lists(st.tuples(st.sampled_from([1, -1, 2, -2]), st.sampled_from(monomials)),
                       min_size=min_terms, max_size=terms))
    return sp.Add(*[c * mono for c, mono in ts])


def invertible_matrix(draw, m):
    """A random invertible integer m×m matrix: a row permutation of L·U, L unit lower triangular,
    U upper triangular with a nonzero diagonal (every invertible matrix has this form)."""
    L, U = sp.eye(m), sp.zeros(m, m)
    for i in range(m):
        U[i, i] = draw(st.sampled_from([1, -1, 2, -2, 3]))
        for j in range(i):
            L[i, j] = draw(st.integers(-2, 2))
            U[j, i] = draw(st.integers(-2, 2))
    perm = draw(st.permutations(range(m)))
    M = (L * U).extract(list(perm), list(range(m)))
    assert M.det() != 0
    return M


def brunovsky_matrices(chains):
    """(A, B) of Brunovsky chains of the given lengths, built here independently of fldisc."""
    n, m = sum(chains), len(chains)
    A, B = sp.zeros(n, n), sp.zeros(n, m)
    row = 0
    for j, r in enumerate(chains):
        for k in range(r - 1):
            A[row + k, row + k + 1] = 1
        B[row + r - 1, j] = 1
        row += r
    return A, B


@st.composite
def conjugated_brunovsky(draw, max_n=4, min_n=1, terms=2, inputs=(1, 2)):
    """ẋ = DT(x)⁻¹(A T(x) + B(a(x) + b u)): the Brunovsky system ż = Az + Bv in the coordinates
    x = T⁻¹(z), under the feedback v = a(x) + b u. T is lower triangular with a constant nonzero
    integer diagonal, so DT⁻¹ (and the system) is polynomial."""
    m = draw(st.sampled_from(inputs))
    n = draw(st.sampled_from(range(max_n, max(m, min_n) - 1, -1)))   # uniform, shrinks to max_n
    if m == 1:
        chains = [n]
    else:
        r1 = draw(st.integers(1, n - 1))
        chains = [r1, n - r1]
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    diag = [draw(st.sampled_from([1, -1, 2, -2, 3, -3])) for _ in range(n)]
    T = sp.Matrix([diag[i] * x[i] + polynomial(draw, x[:i], terms=terms, min_terms=int(i > 0))
                   for i in range(n)])
    a = sp.Matrix([polynomial(draw, x, terms=terms, min_terms=1) for _ in range(m)])
    b = invertible_matrix(draw, m)
    A, B = brunovsky_matrices(chains)
    DT_inv = T.jacobian(x).inv().applyfunc(sp.expand)
    assert all(sp.denom(sp.together(e)).is_number for e in DT_inv)   # polynomial, as claimed
    f = (DT_inv * (A * T + B * a)).applyfunc(sp.expand)
    g = (DT_inv * B * b).applyfunc(sp.expand)
    starts = [0] + list(np.cumsum(chains[:-1]))
    system = fd.ControlAffineSystem(x=x, f=f, g=g, u=u, name=f"random chains {chains}")
    degree = max(sp.Poly(e, *x).total_degree() for e in list(f) + list(g))
    event(f"chains {tuple(chains)}, degree of (f, g) {'≥ 3' if degree >= 3 else degree}")
    return Conjugate(x, u, tuple(chains), tuple(int(s) for s in starts), T, a, b, system)

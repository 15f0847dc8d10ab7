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

import sympy as sp
from hypothesis import strategies as st

import fldisc as fd


@dataclass(frozen=True)
class RandomFlatSystem:
    system: fd.ControlAffineSystem
    T: sp.ImmutableMatrix
    outputs: tuple
    degrees: tuple


def _monomials(xs, degree):
    out = [sp.S.One]
    for d in range(1, degree + 1):
        out += [sp.Mul(*c) for c in __import__("itertools").combinations_with_replacement(xs, d)]
    return out


@st.composite
def polynomial(draw, xs, degree=2, coeff=2, terms=2):
    """A random integer polynomial in ``xs`` with at most ``terms`` monomials of degree ≤ ``degree``."""
    if not xs:
        return sp.S.Zero
    mons = _monomials(xs, degree)
    chosen = draw(st.lists(st.sampled_from(mons), max_size=terms, unique=True))
    return sp.Add(*[draw(st.integers(-coeff, coeff)) * mon for mon in chosen])


@st.composite
def flat_systems(draw, max_n=4, max_m=2):
    """A :class:`RandomFlatSystem` with n ≤ max_n states and m ≤ max_m inputs."""
    m = draw(st.integers(1, max_m))
    degrees = tuple(draw(st.integers(1, 2 if m > 1 else max_n)) for _ in range(m))
    if sum(degrees) > max_n:
        degrees = (max_n - m + 1,) + (1,) * (m - 1) if m > 1 else (max_n,)
    n = sum(degrees)
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    T = []
    for i in range(n):
        a = draw(st.sampled_from([-2, -1, 1, 2]))
        T.append(a * x[i] + draw(polynomial(x[:i])))
    T = sp.Matrix(T)
    A, B = fd.brunovsky(degrees)
    drift = sp.Matrix([draw(polynomial(x, terms=2)) for _ in range(m)])
    b = draw(st.sampled_from([sp.eye(m), -2 * sp.eye(m)] + (
        [sp.Matrix([[1, 1], [0, 1]]), sp.Matrix([[0, 1], [1, 0]])] if m == 2 else [])))
    DTinv = T.jacobian(x).inv()
    f = (DTinv * (A * T + B * drift)).applyfunc(sp.expand)
    g = (DTinv * B * b).applyfunc(sp.expand)
    starts = [sum(degrees[:j]) for j in range(m)]
    system = fd.ControlAffineSystem(x=x, f=f, g=g, u=u, name=f"random flat system {list(degrees)}")
    return RandomFlatSystem(system, sp.ImmutableMatrix(T), tuple(T[s] for s in starts), degrees)

"""fldisc.pointwise.tracked: arrays of 𝔽_p with heights give the same residues, heights and zero
decisions as the same computation on TrackedModP numbers, and Grizzle's test gives the same
verdicts and bounds on both."""

import random

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc.grizzle import pointwise as gp
from fldisc.pointwise.arith import ModPrime, OutsideDomain
from fldisc.pointwise.jets import JetProgram
from fldisc.pointwise.tracked import ModPrimeArrays, TrackedArray

H = sp.Symbol("dt", positive=True)


def _matrix(A, rng, rows, cols, zeros=0.3, dependent=False):
    """Random entries (some constant zeros, some ints), optionally a last column that is a
    combination of the others."""
    M = np.empty((rows, cols), dtype=object)
    for k in np.ndindex(rows, cols):
        r = rng.random()
        M[k] = A.number(0) if r < zeros else A.number(rng.randint(1, 5)) if r < 0.4 else A.random(rng)
    if dependent and cols > 1:
        c = A.random(rng)
        for i in range(rows):
            M[i, -1] = M[i, 0] * c + M[i, 1] if cols > 2 else M[i, 0] * c
    return M


def _same(t: TrackedArray, objects) -> bool:
    ref = TrackedArray.of(objects)
    return t.shape == ref.shape and (t.v == ref.v).all() and (t.d == ref.d).all()


@pytest.mark.parametrize("seed", range(6))
def test_operations_agree_with_the_numbers(seed):
    rng = random.Random(seed)
    A, B = ModPrime(), ModPrimeArrays()
    M, N = _matrix(A, rng, 4, 3), _matrix(A, rng, 3, 5)
    S = _matrix(A, rng, 4, 5, dependent=True)
    TM, TN, TS = (TrackedArray.of(X) for X in (M, N, S))
    assert _same(TM @ TN, M @ N) and _same(TM - TM, M - M) and _same(-TM, -M)
    assert _same(TM * M[0, 0], M * M[0, 0])
    stack = np.stack([M, M], axis=0) @ N
    assert _same(np.stack([TM, TM], axis=0) @ TN, stack)
    assert B.independent_columns(TS) == A.independent_columns(S)
    assert B.independent_rows(TS) == A.independent_rows(S)
    assert sorted(B.zero_heights) == sorted(A.zero_heights)


@pytest.mark.parametrize("seed", range(6))
def test_solve_and_membership_agree_with_the_numbers(seed):
    rng = random.Random(100 + seed)
    A, B = ModPrime(), ModPrimeArrays()
    M = _matrix(A, rng, 4, 4, zeros=0.2)
    R = _matrix(A, rng, 4, 2)
    try:
        X = A.solve(M, R)
    except OutsideDomain:
        with pytest.raises(OutsideDomain):
            B.solve(TrackedArray.of(M), TrackedArray.of(R))
        return
    assert _same(B.solve(TrackedArray.of(M), TrackedArray.of(R)), X)
    assert sorted(B.zero_heights) == sorted(A.zero_heights)
    basis = M[:, ModPrime().independent_columns(M)[:2]]
    inside = basis[:, 0] * A.random(rng) + basis[:, 1]
    V = np.stack([inside, R[:, 0], inside], axis=1)
    A, B = ModPrime(), ModPrimeArrays()
    first = next((c for c in range(3) if not A.in_span(basis, V[:, c])), None)
    assert B.first_outside(TrackedArray.of(basis), TrackedArray.of(V)) == first == 1
    assert sorted(B.zero_heights) == sorted(A.zero_heights) and A.zero_heights


def test_jets_in_tracked_code_agree_with_the_numbers():
    x, y, c = sp.symbols("x y c")
    exprs = [c * x**2 * y / (1 + x) - 3 * y, sp.Rational(1, 3) * x * y**3, x, 5 + 0 * x]
    rng = random.Random(3)
    A = ModPrime()
    point = [A.random(rng), A.number(0)]     # a constant zero among the inputs
    slow = JetProgram(exprs, [x, y], [c], A)(point, [A.random(rng)])
    rng = random.Random(3)
    B = ModPrimeArrays()
    point = [B.random(rng), B.number(0)]
    program = JetProgram(exprs, [x, y], [c], B)
    fast = program(point, [B.random(rng)])
    assert program.tracked
    assert all(_same(t, np.array(s, dtype=object)) for t, s in zip(fast, slow))


@pytest.mark.parametrize("case", ["paper", "chain 6", "coupled", "named like ours"])
def test_grizzle_verdicts_and_bounds_agree(monkeypatch, case):
    x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    h, v1, z1 = sp.symbols("h v1 z1", real=True)
    system = {
        "paper": lambda: fd.examples.paper_example().extended,
        "chain 6": lambda: fd.examples.curved_chain(6).system,
        "coupled": lambda: fd.ControlAffineSystem([x1, x2], [b * x2 + x1**2, 0], [[0], [1]], [u], params=[b],
                                                  name="coupled"),
        "named like ours": lambda: fd.ControlAffineSystem([h, z1], [z1 + h**2, 0], [[0], [1]], [v1],
                                                          name="named"),
    }[case]()
    fast = fd.grizzle_test(fd.euler_discretization(system, H))
    monkeypatch.setattr(gp, "ModPrimeArrays", ModPrime)     # the number-by-number path
    slow = fd.grizzle_test(fd.euler_discretization(system, H))
    assert "Schwartz–Zippel" in fast.reason or "exact" in fast.reason
    assert bool(fast) == bool(slow) and fast.reason == slow.reason

"""Grizzle's discrete-time test: the paper's appendix, the lifted scheme, and the linear case."""

import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

import fldisc as fd
from fldisc._sym import rank_at
from fldisc.errors import InvalidInputError, UndecidedError

h = sp.Symbol("h", positive=True)


@pytest.fixture(scope="module")
def euler_verdict(paper):
    return fd.grizzle_test(fd.euler_discretization(paper.extended, h), at=paper.x0)


@pytest.fixture(scope="module")
def lifted_verdict(paper):
    scheme = fd.fl_discretization(paper.extended, paper.linearization, fd.forward_euler_map(), h)
    return fd.grizzle_test(scheme, at=paper.x0)


def test_euler_scheme_fails_at_step_one(euler_verdict):
    v = euler_verdict
    assert not v
    assert v.witness["step"] == 1
    assert "Δ_1 + K is not involutive" in v.reason
    assert [s.i for s in v.steps] == [0, 1]


def test_euler_witness_really_leaves_the_distribution(paper, euler_verdict):
    """At the witness point the bracket raises the rank of Δ₁ + K, computed independently."""
    w = euler_verdict.witness
    step = euler_verdict.steps[1]
    K = fd.kernel_distribution(fd.euler_discretization(paper.extended, h))
    S = (step.Delta + K).matrix
    coords = paper.extended.x + paper.extended.u
    bracket = fd.lie_bracket(w["a"], w["b"], coords)
    assert sp.simplify(bracket - w["bracket"]) == sp.zeros(7, 1)
    assert rank_at(S.row_join(bracket), w["point"]) == rank_at(S, w["point"]) + 1
    assert w["value"] == bracket.subs(w["point"]) and w["value"] != sp.zeros(7, 1)


def test_appendix_objects(paper, euler_verdict):
    """Δ₀ ∩ K = 0, D₁ = span{∂x3, ∂w} (the appendix's Δ₁ up to the factor h), and the kernel."""
    s0 = euler_verdict.steps[0]
    assert (s0.dim_Delta, s0.dim_sum, s0.dim_intersection) == (2, 4, 0)
    assert sp.Matrix.hstack(*s0.D_next) == sp.Matrix([[0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    euler = fd.euler_discretization(paper.extended, h)
    K = fd.kernel_distribution(euler)
    DF = euler.F.jacobian(sp.Matrix(paper.extended.x + paper.extended.u))
    assert (DF * K.matrix).applyfunc(sp.simplify) == sp.zeros(5, 2)
    x1, x2, x3, x4, w = paper.extended.x
    k_mu1 = K.fields[0]  # the field with μ-part (1, 0)
    assert list(k_mu1[5:, 0]) == [1, 0]
    # the appendix prints h² − h³w for this entry: the computation gives h² − h³w²
    assert sp.expand(k_mu1[1] - (h**2 - h**3 * w**2)) == 0
    assert sp.expand(k_mu1[3] - h**2 * w) == 0


def test_lifted_scheme_passes_with_the_relative_degrees(lifted_verdict):
    v = lifted_verdict
    assert v, v.reason
    dims = [s.dim_D_next for s in v.steps]
    assert dims == [2, 4, 5]
    # the number of controllability indices ≥ k is dim D_k − dim D_(k−1)
    increments = [b - a for a, b in zip([0] + dims, dims)]
    indices = [sum(1 for inc in increments if inc > j) for j in range(increments[0])]
    assert indices == [3, 2]


def test_implicit_schemes_are_refused(paper):
    scheme = fd.fl_discretization(paper.extended, paper.linearization, fd.midpoint_map(), h)
    with pytest.raises(InvalidInputError, match="implicit"):
        fd.grizzle_test(scheme)
    with pytest.raises(InvalidInputError, match="DiscreteSystem"):
        fd.grizzle_test(paper.extended)


def test_non_submersive_system_is_not_linearizable():
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    s = fd.ControlAffineSystem([x1, x2], [0, 0], [[1], [0]], [u], name="flat-out")
    dsys = fd.DiscreteSystem(s, h, F=sp.Matrix([x1 + u, 0]), name="collapsing map")
    v = fd.grizzle_test(dsys)
    assert not v and "not a submersion" in v.reason


def test_undecidable_ranks_raise():
    """Entries that are not real at any sampled point leave the ranks undecided."""
    x, u = sp.symbols("x u", real=True)
    s = fd.ControlAffineSystem([x], [0], [[1]], [u], name="toy")
    dsys = fd.DiscreteSystem(s, h, F=sp.Matrix([sp.sqrt(-1 - x**2) * (x + u)]), name="complex map")
    with pytest.raises(UndecidedError):
        fd.grizzle_test(dsys)


@st.composite
def linear_pairs(draw):
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, min(2, n)))
    entries = st.integers(-2, 2)
    A = sp.Matrix(n, n, [draw(entries) for _ in range(n * n)])
    B = sp.Matrix(n, m, [draw(entries) for _ in range(n * m)])
    if B.rank() < m:
        B = sp.eye(n)[:, :m]
    return A, B


@settings(max_examples=25)
@given(linear_pairs())
def test_linear_case_is_the_kalman_test(pair):
    A, B = pair
    n, m = B.shape
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    s = fd.ControlAffineSystem(x, A * sp.Matrix(x), B, u, name="linear")
    dsys = fd.DiscreteSystem(s, h, F=A * sp.Matrix(x) + B * sp.Matrix(u), name="x⁺ = Ax + Bu")
    v = fd.grizzle_test(dsys)
    kalman = [sp.Matrix.hstack(*[A**j * B for j in range(i + 1)]).rank() for i in range(n)]
    if sp.Matrix.hstack(A, B).rank() < n:
        assert not v and "submersion" in v.reason
        return
    assert bool(v) == (kalman[-1] == n)
    for step in v.steps:
        if step.D_next or step.dim_D_next:
            assert step.dim_D_next == kalman[step.i]


def test_a_linear_chain_in_curved_coordinates_needs_a_section_and_passes():
    """x⁺ = T(L(T⁻¹(x), u)) with L a linear chain and T(x) = (x1 + x3², x2, x3): the pushed
    spans vary from point to point (D₁ = span{(2x3, 0, 1)}), so they are carried to X through a
    section of F, and the test must still find the system linearizable."""
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)
    Tinv = sp.Matrix([x1 - x3**2, x2, x3])
    L = sp.Matrix([Tinv[0] + h * Tinv[1], Tinv[1] + h * Tinv[2], Tinv[2] + h * u])
    F = sp.Matrix([L[0] + L[2]**2, L[1], L[2]]).applyfunc(sp.expand)
    s = fd.ControlAffineSystem([x1, x2, x3], [0, 0, 0], [[0], [0], [1]], [u], name="chain")
    v = fd.grizzle_test(fd.DiscreteSystem(s, h, F=F, name="curved chain"), at=[0.1, 0.2, 0.3])
    assert v, v.reason
    assert [st.dim_D_next for st in v.steps] == [1, 2, 3]
    assert "section" in v.steps[0].section
    d1 = v.steps[0].D_next[0]
    assert sp.simplify(d1[0] - 2 * x3 * d1[2]) == 0 and d1[1] == 0  # parallel to (2x3, 0, 1)

"""Grizzle's discrete-time test: the paper's appendix, the lifted scheme, the linear case, bad
input and progress reports. The default (pointwise) path unless a test says otherwise; the
agreement of the two paths on the gallery is in test_grizzle_agreement.py, the machinery of the
pointwise path in test_grizzle_pointwise.py."""

import math

import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

import fldisc as fd
from fldisc._sym import rank_at
from fldisc.errors import (DimensionError, InvalidInputError, NonFiniteError, ParameterError,
                           UndecidedError)

h = sp.Symbol("h", positive=True)


@pytest.fixture(scope="module")
def euler(paper):
    return fd.euler_discretization(paper.extended, h)


@pytest.fixture(scope="module")
def euler_verdict(paper, euler):
    return fd.grizzle_test(euler, at=paper.x0)


@pytest.fixture(scope="module")
def lifted(paper):
    return fd.fl_discretization(paper.linearization, fd.forward_euler_map(), h)


@pytest.fixture(scope="module")
def lifted_verdict(paper, lifted):
    return fd.grizzle_test(lifted, at=paper.x0)


def test_euler_scheme_fails_at_step_one(euler_verdict):
    v = euler_verdict
    assert not v
    assert v.witness.step == 1
    assert v.witness.pair == ("D1,1", "K1")
    assert "Δ_1 + K is not involutive" in v.reason and "pointwise" in v.reason and "2^61" in v.reason
    assert [s.i for s in v.steps] == [0, 1]


def test_euler_witness_really_leaves_the_distribution(paper, euler, euler_verdict):
    """At the (rational) witness point the bracket raises the rank of Δ₁ + K, computed
    independently from the symbolic objects, and the value is the symbolic bracket there."""
    w = euler_verdict.witness
    step = euler_verdict.steps[1]
    K = fd.kernel_distribution(euler)
    S = (step.Delta + K).matrix
    coords = paper.extended.x + paper.extended.u
    bracket = fd.lie_bracket(w.a, w.b, coords)
    assert sp.simplify(bracket - w.bracket) == sp.zeros(7, 1)
    assert all(v.is_Rational for v in w.point.values()) and w.point[h] > 0
    assert rank_at(S.row_join(bracket), w.point) == rank_at(S, w.point) + 1
    assert w.value == bracket.subs(w.point) and w.value != sp.zeros(7, 1)
    # the bordered determinant the book prints
    det = sp.factor(S.row_join(w.bracket).det())
    x1, x2, x3, x4, ww = paper.extended.x
    assert sp.expand(det - 2 * h**7 * (1 - h * ww**2) * (1 + x3 - ww * x4)) == 0


def test_appendix_objects(paper, euler, euler_verdict):
    """Δ₀ ∩ K = 0, D₁ = span{∂x3, ∂w} (the appendix's Δ₁ up to the factor h), and the kernel."""
    s0 = euler_verdict.steps[0]
    assert (s0.dim, s0.dim_sum, s0.dim_intersection) == (2, 4, 0)
    assert sp.Matrix.hstack(*s0.D_next) == sp.Matrix([[0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    s1 = euler_verdict.steps[1]
    assert s1.labels == ("∂/∂mu1", "∂/∂mu2", "D1,1", "D1,2")
    assert (s1.dim, s1.dim_sum, s1.dim_intersection) == (4, 6, 0) and not s1.involutive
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
    assert "confirmed at the operating point" in v.reason and "floating point" in v.reason
    table = [(s.dim, s.dim_sum, s.dim_intersection, s.dim_next) for s in v.steps]
    assert table == [(2, 4, 0, 2), (4, 6, 0, 4), (6, 7, 1, 5)]
    dims = [s.dim_next for s in v.steps]
    # the number of controllability indices ≥ k is dim D_k − dim D_(k−1)
    increments = [b - a for a, b in zip([0] + dims, dims)]
    indices = [sum(1 for inc in increments if inc > j) for j in range(increments[0])]
    assert indices == [3, 2]


def test_lifted_records_are_the_kalman_spans_in_z(paper, lifted_verdict):
    """The symbolic D_k of the records (built on access) are DΦ⁻¹ Im[B, …, A^(k−1)B]."""
    lin = paper.linearization
    A, B = sp.Matrix(lin.A), sp.Matrix(lin.B)
    xi = paper.extended.x
    for k, s in enumerate(lifted_verdict.steps, start=1):
        in_z = [lin.jacobian * d for d in s.D_next]
        kal = [(A**j * B)[:, c] for j in range(k) for c in range(B.cols)]
        D = lambda cols: fd.Distribution(cols, xi, (h,))
        assert D(in_z).rank() == D(kal).rank() == D(in_z + kal).rank() == s.dim_next


def test_implicit_schemes_and_other_objects_are_refused(paper):
    scheme = fd.fl_discretization(paper.linearization, fd.midpoint_map(), h)
    with pytest.raises(InvalidInputError, match="implicit"):
        fd.grizzle_test(scheme)
    with pytest.raises(InvalidInputError, match="DiscreteSystem"):
        fd.grizzle_test(paper.extended)
    with pytest.raises(InvalidInputError, match="DiscreteSystem"):
        fd.grizzle_test("Euler")
    with pytest.raises(InvalidInputError, match="method"):
        fd.grizzle_test(fd.euler_discretization(paper.extended, h), method="fast")


@pytest.mark.parametrize("at, u0, error, words", [
    ([0, 0, 0, 0], None, DimensionError, "at has 4 coordinates"),
    ([0, 0, 0, 0, 0, 0], None, DimensionError, "at has 6"),
    ([0, 0, 0, 0, 0], [0], DimensionError, "u0 has 1"),
    ([0, 0, 0, 0, 0], [0, 0, 0], DimensionError, "u0 has 3"),
    ([0, math.nan, 0, 0, 0], None, NonFiniteError, r"at\[1\] \(x2\)"),
    ([0, 0, math.inf, 0, 0], None, NonFiniteError, r"at\[2\] \(x3\)"),
    ([0, 0, 0, 0, 0], [0, -math.inf], NonFiniteError, r"u0\[1\] \(mu2\)"),
    ([0, 0, "zero", 0, 0], None, InvalidInputError, "at"),
    (None, [0, 0, 0], DimensionError, "u0"),
])
def test_bad_operating_points_are_refused(euler, at, u0, error, words):
    with pytest.raises(error, match=words) as info:
        fd.grizzle_test(euler, at=at, u0=u0)
    assert euler.name in str(info.value)


def test_params_are_a_mapping_of_all_values():
    ex = fd.examples.flexible_joint()
    scheme = ex.scheme("euler", h)
    values = dict(ex.params)
    assert fd.grizzle_test(scheme, params=values)
    by_name = {s.name: v for s, v in values.items()}
    assert fd.grizzle_test(scheme, params=by_name)
    with pytest.raises(ParameterError, match="MgL"):
        fd.grizzle_test(scheme, params={k: v for k, v in by_name.items() if k != "MgL"})
    with pytest.raises(ParameterError, match="'mass' is not a parameter"):
        fd.grizzle_test(scheme, params={**by_name, "mass": 1.0})
    with pytest.raises(ParameterError, match="not finite"):
        fd.grizzle_test(scheme, params={**by_name, "k": math.nan})
    with pytest.raises(ParameterError, match="mapping"):
        fd.grizzle_test(scheme, params=[1, 2, 3, 4])


def test_a_parameter_value_can_change_the_verdict():
    """x1⁺ = x1 + h b x2, x2⁺ = x2 + h u: linearizable for generic b, not for b = 0."""
    x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    s = fd.ControlAffineSystem([x1, x2], [b * x2, 0], [[0], [1]], [u], params=[b], name="coupled")
    scheme = fd.euler_discretization(s, h)
    for method in ("pointwise", "symbolic"):
        assert fd.grizzle_test(scheme, method=method)
        v = fd.grizzle_test(scheme, params={b: 0}, method=method)
        assert not v and "stops growing" in v.reason, v.reason


def test_non_submersive_system_is_not_linearizable():
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    s = fd.ControlAffineSystem([x1, x2], [0, 0], [[1], [0]], [u], name="flat-out")
    dsys = fd.DiscreteSystem(s, h, F=sp.Matrix([x1 + u, 0]), name="collapsing map")
    for method in ("pointwise", "symbolic"):
        v = fd.grizzle_test(dsys, method=method)
        assert not v and "not a submersion" in v.reason and v.witness == fd.Witness("grizzle", "rank DF", dim=1)


def test_undecidable_ranks_raise():
    """Entries that are not real at any sampled point leave the ranks undecided."""
    x, u = sp.symbols("x u", real=True)
    s = fd.ControlAffineSystem([x], [0], [[1]], [u], name="toy")
    dsys = fd.DiscreteSystem(s, h, F=sp.Matrix([sp.sqrt(-1 - x**2) * (x + u)]), name="complex map")
    for method in ("pointwise", "symbolic"):
        with pytest.raises(UndecidedError):
            fd.grizzle_test(dsys, method=method)


@pytest.mark.parametrize("method", ["pointwise", "symbolic"])
def test_progress_is_reported_and_can_interrupt(method):
    scheme = fd.examples.curved_chain(3).scheme("lifted forward", h)
    calls = []
    v = fd.grizzle_test(scheme, method=method, progress=lambda *a: calls.append(a))
    assert v and calls
    assert all(total == 4 and isinstance(msg, str) for _, total, msg in calls)
    done = [d for d, _, _ in calls]
    assert done == sorted(done) and done[-1] == 2

    def stop(done, total, message):
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fd.grizzle_test(scheme, method=method, progress=stop)
    with pytest.raises(InvalidInputError, match="progress"):
        fd.grizzle_test(scheme, method=method, progress="verbose")


def test_progress_bar_on_stderr(paper, euler, capsys):
    fd.grizzle_test(euler, progress=True)
    err = capsys.readouterr().err
    assert "grizzle_test" in err and "1/6" in err


@st.composite
def linear_pairs(draw, max_n=4):
    n = draw(st.integers(1, max_n))
    m = draw(st.integers(1, min(2, n)))
    entries = st.integers(-2, 2)
    A = sp.Matrix(n, n, [draw(entries) for _ in range(n * n)])
    B = sp.Matrix(n, m, [draw(entries) for _ in range(n * m)])
    if B.rank() < m:
        B = sp.eye(n)[:, :m]
    return A, B


def _linear_scheme(A, B):
    n, m = B.shape
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    s = fd.ControlAffineSystem(x, A * sp.Matrix(x), B, u, name="linear")
    return fd.DiscreteSystem(s, h, F=A * sp.Matrix(x) + B * sp.Matrix(u), name="x⁺ = Ax + Bu")


def _check_kalman(A, B, v):
    n = B.shape[0]
    kalman = [sp.Matrix.hstack(*[A**j * B for j in range(i + 1)]).rank() for i in range(n)]
    if sp.Matrix.hstack(A, B).rank() < n:
        assert not v and "submersion" in v.reason
        return
    assert bool(v) == (kalman[-1] == n)
    for step in v.steps:
        if step.dim_next:
            assert step.dim_next == kalman[step.i]


@settings(max_examples=25)
@given(linear_pairs(max_n=6))
def test_linear_case_is_the_kalman_test(pair):
    A, B = pair
    v = fd.grizzle_test(_linear_scheme(A, B))
    _check_kalman(A, B, v)
    for k, step in enumerate(v.steps, start=1):   # the spans too: D_k = Im[B, …, A^(k−1)B]
        if step.dim_next:
            kal = sp.Matrix.hstack(*[A**j * B for j in range(k)])
            assert sp.Matrix.hstack(*step.D_next, kal).rank() == step.dim_next


@settings(max_examples=10)
@given(linear_pairs(max_n=3))
def test_linear_case_symbolic_path(pair):
    A, B = pair
    _check_kalman(A, B, fd.grizzle_test(_linear_scheme(A, B), method="symbolic"))


def test_a_linear_chain_in_curved_coordinates_needs_a_section_and_passes():
    """x⁺ = T(L(T⁻¹(x), u)) with L a linear chain and T(x) = (x1 + x3², x2, x3): the pushed
    spans vary from point to point (D₁ = span{(2x3, 0, 1)}), so they are carried to X through a
    section of F, and the test must still find the system linearizable."""
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)
    Tinv = sp.Matrix([x1 - x3**2, x2, x3])
    L = sp.Matrix([Tinv[0] + h * Tinv[1], Tinv[1] + h * Tinv[2], Tinv[2] + h * u])
    F = sp.Matrix([L[0] + L[2]**2, L[1], L[2]]).applyfunc(sp.expand)
    s = fd.ControlAffineSystem([x1, x2, x3], [0, 0, 0], [[0], [0], [1]], [u], name="chain")
    scheme = fd.DiscreteSystem(s, h, F=F, name="curved chain")
    symbolic = fd.grizzle_test(scheme, at=[0.1, 0.2, 0.3], method="symbolic")
    assert "section" in symbolic.steps[0].section
    for v in (fd.grizzle_test(scheme, at=[0.1, 0.2, 0.3]), symbolic):
        assert v, v.reason
        assert [st.dim_next for st in v.steps] == [1, 2, 3]
        d1 = v.steps[0].D_next[0]
        assert sp.simplify(d1[0] - 2 * x3 * d1[2]) == 0 and d1[1] == 0  # parallel to (2x3, 0, 1)

"""The forward-flatness test: Kalman's ranks on linear systems, systems whose verdict is proved by
hand, single-input systems, the records, and bad input."""

import ast
import pathlib

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings, strategies as st

import fldisc as fd
from fldisc.errors import (DimensionError, ForeignSymbolError, InvalidInputError,
                           StandingAssumptionError, TimeLimitError)
from fldisc.flatness import FlatnessVerdict

h = sp.Symbol("h", positive=True)


def dims(v):
    return [s.dim for s in v.steps]


# --- linear systems: the dimensions are Kalman's ranks ------------------------------------------

def kalman_dims(A, B):
    """rank[B, AB, …, A^(k−1)B] for k = 1, 2, … until it reaches n or stops growing."""
    n = A.shape[0]
    out, blocks = [], []
    M = B
    for _ in range(n + 1):
        blocks.append(M)
        out.append(int(np.linalg.matrix_rank(np.hstack(blocks))))
        if out[-1] == n or (len(out) > 1 and out[-1] == out[-2]):
            return out
        M = A @ M
    return out  # pragma: no cover


def linear_system(A, B, name="linear system"):
    n, m = B.shape
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.symbols(f"u1:{m + 1}", real=True)
    F = sp.Matrix(A.astype(int)) * sp.Matrix(x) + sp.Matrix(B.astype(int)) * sp.Matrix(u)
    return fd.discrete_system(x, u, F, name=name)


@st.composite
def linear_pairs(draw):
    """(A, B), controllable or not: with probability ½ the pair is block triangular with an
    unreachable part, then conjugated by a random permutation."""
    n = draw(st.integers(2, 5))
    m = draw(st.integers(1, min(2, n)))
    entries = st.integers(-2, 2)
    A = np.array(draw(st.lists(entries, min_size=n * n, max_size=n * n)), dtype=float).reshape(n, n)
    B = np.array(draw(st.lists(entries, min_size=n * m, max_size=n * m)), dtype=float).reshape(n, m)
    if draw(st.booleans()):
        r = draw(st.integers(m, n - 1)) if m < n else n
        A[r:, :r] = 0
        B[r:, :] = 0
    perm = np.array(draw(st.permutations(range(n))))
    P = np.eye(n)[perm]
    A, B = P @ A @ P.T, P @ B
    assume(np.linalg.matrix_rank(B) == m and np.linalg.matrix_rank(np.hstack([A, B])) == n)
    return A, B


@settings(max_examples=100)
@given(linear_pairs())
def test_linear_systems_have_kalmans_ranks(pair):
    A, B = pair
    v = fd.forward_flatness_test(linear_system(A, B))
    expected = kalman_dims(A, B)
    assert dims(v) == expected, v.reason
    assert bool(v) == (expected[-1] == A.shape[0])
    assert all(s.projectable for s in v.steps)      # linear: every G_k is projectable
    assert bool(v.static) == bool(v)


def test_linear_dual_path_has_kalmans_ranks():
    A = np.array([[1, 1, 0, 0], [0, 1, 1, 0], [0, 0, 1, 0], [0, 0, 0, 2]], dtype=float)
    B = np.array([[0], [0], [1], [0]], dtype=float)
    v = fd.forward_flatness_test(linear_system(A, B), method="dual")
    assert dims(v) == kalman_dims(A, B) == [1, 2, 3, 3]
    assert not v and v.witness == fd.Witness("flatness", "stops growing", step=4, dim=3)


# --- systems whose verdict is proved by hand ----------------------------------------------------

x1, x2, x3, u1, u2 = sp.symbols("x1 x2 x3 u1 u2", real=True)


def chained():
    """x1⁺ = x1 + u1, x2⁺ = x2 + x3·u1, x3⁺ = x3 + u2: forward-flat, not static."""
    return fd.discrete_system([x1, x2, x3], [u1, u2], [x1 + u1, x2 + x3 * u1, x3 + u2],
                              name="chained form")


def test_chained_form_flat_output_by_hand():
    """y = (x1, x2) is a flat output: u1 = y1⁺ − y1, x3 = (y2⁺ − y2)/(y1⁺ − y1),
    u2 = x3⁺ − x3 — x and u are functions of y, y⁺, y⁺⁺ (checked symbolically on a trajectory
    with free inputs u_k, u_(k+1))."""
    d = chained()
    v1, v2 = sp.symbols("v1 v2", real=True)          # u at the next step
    F = sp.Matrix(d.F)
    x_next = F
    x_next2 = F.xreplace({x1: x_next[0], x2: x_next[1], x3: x_next[2], u1: v1, u2: v2})
    y0, y1_, y2_ = (sp.Matrix([s[0], s[1]]) for s in (sp.Matrix([x1, x2, x3]), x_next, x_next2))
    x3_rec = (y1_[1] - y0[1]) / (y1_[0] - y0[0])
    x3_next_rec = (y2_[1] - y1_[1]) / (y2_[0] - y1_[0])
    assert sp.simplify(x3_rec - x3) == 0
    assert sp.simplify((y1_[0] - y0[0]) - u1) == 0
    assert sp.simplify((x3_next_rec - x3_rec) - u2) == 0
    # and the test agrees, on both paths: forward-flat, G_0 not projectable (not static)
    for method in ("pointwise", "dual"):
        v = fd.forward_flatness_test(d, method=method)
        assert v and not v.static, v.reason
        assert v.steps == (fd.Step("flatness", 1, 1, dim_projectable=1, dim_with_inputs=2, projectable=False),
                           fd.Step("flatness", 2, 3, dim_projectable=3, dim_with_inputs=3, projectable=True))
    assert not fd.grizzle_test(d)


def test_chained_form_intersection_by_hand():
    """im ∂F/∂u = span{(1, x3, 0), (0, 0, 1)}; along a fibre (θ fixed, u free) x3 = θ3 − u2
    varies, so the intersection is span{∂/∂x3}: dim Δ_1 = 1, dim E_1 = 1 (no vector of
    span{∂u} is in K, since rank ∂F/∂u = 2)."""
    Fu = sp.Matrix(chained().F).jacobian([u1, u2])
    a, b = Fu.xreplace({x3: 0}), Fu.xreplace({x3: 1})
    both = sp.Matrix.hstack(a, b)
    assert Fu.rank() == 2 and both.rank() == 3      # 2 + 2 − 3 = 1: the intersection is a line
    assert sp.Matrix.hstack(a, sp.Matrix([0, 0, 1])).rank() == 2 == \
        sp.Matrix.hstack(b, sp.Matrix([0, 0, 1])).rank()


def test_scaling_system_is_not_flat():
    """x⁺ = x·e^u (two states): x1/x2 is invariant, so no output has free trajectories: not
    forward-flat. By hand: Δ_1 = span{x1∂1 + x2∂2} (im ∂F/∂u = span F, the same on a fibre),
    and ∂F/∂x maps it into itself, so the sequence stops at dim 1."""
    u = sp.Symbol("u", real=True)
    d = fd.discrete_system([x1, x2], [u], [x1 * sp.exp(u), x2 * sp.exp(u)], name="scaling")
    for method in ("pointwise", "dual"):
        v = fd.forward_flatness_test(d, method=method)
        assert not v and not v.static
        assert dims(v) == [1, 1] and all(s.projectable for s in v.steps)
        assert v.witness == fd.Witness("flatness", "stops growing", step=2, dim=1)


def test_single_input_forward_flat_iff_static():
    u = sp.Symbol("u", real=True)
    systems = [
        fd.discrete_system([x1, x2], [u], [x2, u + x1 ** 2]),            # static (a chain)
        fd.discrete_system([x1, x2], [u], [x1 + u, x2 + u ** 2]),        # Δ_1 = 0
        fd.discrete_system([x1, x2, x3], [u], [x1 + sp.sin(x2), x2 + x3, x3 + u]),
        fd.euler_discretization(fd.examples.cart_pole().system, h),
        fd.euler_discretization(fd.examples.ball_and_beam().system, h),
    ]
    seen = set()
    for d in systems:
        v = fd.forward_flatness_test(d)
        assert bool(v) == bool(v.static), v.reason
        seen.add(bool(v))
    assert seen == {True, False}


def test_paper_example_euler_schemes():
    """The headline question: Euler on the extended Example 1 and on the plant alone."""
    ex = fd.examples.paper_example()
    ext = fd.forward_flatness_test(fd.euler_discretization(ex.extended, h))
    plant = fd.forward_flatness_test(fd.euler_discretization(ex.system, h))
    assert not ext and dims(ext) == [2, 3, 3] and ext.witness == fd.Witness("flatness", "stops growing", step=3, dim=3)
    assert [s.projectable for s in ext.steps] == [True, False, False]
    assert not plant and dims(plant) == [1, 2, 2]
    lifted = fd.forward_flatness_test(ex.scheme("lifted forward", h))
    assert lifted and lifted.static and dims(lifted) == [2, 4, 5]


# --- the records and the verdict ----------------------------------------------------------------

def test_verdict_fields():
    d = chained()
    v = fd.forward_flatness_test(d)
    assert isinstance(v, FlatnessVerdict) and isinstance(v, fd.Verdict)
    assert v.method == "pointwise" and "no probabilistic bound" in v.guarantee
    assert v.system is d and v.problem.dsys is d
    u = sp.Symbol("u", real=True)
    not_flat = fd.forward_flatness_test(fd.discrete_system([x1, x2], [u], [x1 + u, x2 + u]))
    assert not not_flat and not_flat.flat_output is None
    with pytest.raises(AttributeError):
        v.steps[0].dim = 3
    dual = fd.forward_flatness_test(d, method="dual")
    assert dual.method == "dual" and "symbolically" in dual.guarantee
    assert dual.steps == v.steps


def test_progress_and_timeout():
    seen = []
    fd.forward_flatness_test(chained(), progress=lambda d, t, msg: seen.append((d, msg)))
    assert seen and all("step" in m for _, m in seen)
    with pytest.raises(TimeLimitError):
        fd.forward_flatness_test(chained(), timeout=1e-9)


def test_operating_point():
    ex = fd.examples.unicycle()
    v = fd.forward_flatness_test(fd.euler_discretization(ex.extended, h), at=[0, 0, 0.3, 1.0])
    assert v and v.static


def test_parameters_given_or_generic():
    ex = fd.examples.pvtol()
    euler = fd.euler_discretization(ex.extended, h)
    assert dims(fd.forward_flatness_test(euler)) == \
        dims(fd.forward_flatness_test(euler, params=dict(ex.params)))


# --- bad input ----------------------------------------------------------------------------------

def test_bad_input():
    with pytest.raises(InvalidInputError, match="expected a DiscreteSystem"):
        fd.forward_flatness_test(fd.examples.unicycle().system)
    with pytest.raises(InvalidInputError, match="method"):
        fd.forward_flatness_test(chained(), method="guess")
    mid = fd.induced_scheme(fd.examples.unicycle().extended, fd.midpoint_map(), h)
    with pytest.raises(InvalidInputError, match="implicit"):
        fd.forward_flatness_test(mid)
    with pytest.raises(InvalidInputError, match="method='dual' needs an explicit map"):
        fd.forward_flatness_test(fd.examples.paper_example().scheme("lifted forward", h),
                                 method="dual")
    with pytest.raises(DimensionError):
        fd.forward_flatness_test(chained(), at=[0, 0])


def test_discrete_system_checks_its_assumptions():
    u = sp.Symbol("u", real=True)
    with pytest.raises(StandingAssumptionError, match="∂F/∂u"):
        fd.discrete_system([x1, x2], [u1, u2], [x1 + u1 + u2, x2 + 2 * (u1 + u2)])
    with pytest.raises(StandingAssumptionError, match="not a submersion"):
        fd.discrete_system([x1, x2], [u], [u, u ** 3])
    with pytest.raises(DimensionError, match="m ≤ n"):
        fd.discrete_system([x1], [u1, u2], [x1 + u1 + u2])
    with pytest.raises(DimensionError):
        fd.discrete_system([x1, x2], [u], [x1 + u])
    with pytest.raises(ForeignSymbolError):
        fd.discrete_system([x1, x2], [u], [x1 + u, x2 + x3])
    d = fd.discrete_system([x1, x2], [u], [x2, x1 * u])
    with pytest.raises(StandingAssumptionError, match="at \\(x1 = 0"):
        d.check_assumptions(at=[0, 1])
    d.check_assumptions(at=[1, 1])


def test_discrete_system_is_a_discrete_system():
    a = sp.Symbol("a", positive=True)
    d = fd.discrete_system([x1, x2], [u1], [x1 + a * x2, x2 + u1], params=[a], name="shift")
    assert isinstance(d, fd.DiscreteSystem) and d.is_explicit and d.params == (a,)
    assert d.step([1, 2], [3], params={"a": 0.5}).tolist() == [2.0, 5.0]
    assert fd.grizzle_test(d) and [s.dim_next for s in fd.grizzle_test(d).steps] == [1, 2]
    assert d.h not in d.F.free_symbols


def test_symbols_named_like_ours():
    """States named h, v1, z1 (fldisc's own names for the step, new inputs, linear coordinates)."""
    hh, v1, z1, w = sp.symbols("h v1 z1 w", real=True)
    d = fd.discrete_system([hh, v1, z1], [w], [hh + v1, v1 + z1, z1 + w])
    v = fd.forward_flatness_test(d)
    assert v and v.static and dims(v) == [1, 2, 3]
    assert dims(fd.forward_flatness_test(d, method="dual")) == [1, 2, 3]
    assert d.h.name != "h"


def test_pvtol_without_coupling():
    """At ε = 0 the PVTOL's Euler scheme (extended by its two integrators) is static feedback
    linearizable, as Grizzle's test says, and the plant's own Euler scheme is forward-flat
    without being static."""
    ex = fd.examples.pvtol()
    eps = next(p for p in ex.system.params if p.name == "epsilon")
    found = []
    for system in (ex.extended, ex.system):
        e = fd.euler_discretization(system, h)
        d = fd.discrete_system(e.x, e.u, sp.Matrix(e.F).subs(eps, 0),
                               params=[p for p in e.params if p != eps] + [h])
        v = fd.forward_flatness_test(d)
        assert bool(v.static) == bool(fd.grizzle_test(d)), v.reason
        found.append((bool(v), bool(v.static), dims(v)))
    assert found == [(True, True, [2, 4, 6, 8]), (True, False, [1, 2, 4, 6])]


def test_dimension_drop_at_the_operating_point():
    """x1⁺ = u, x2⁺ = x1·x2: generically static (Δ_1 = span{∂x1}, then W_1 = TX where
    x2 ≠ 0), but on x2 = 0, which the map keeps, W_1 = span{∂x1} on the fibre: Δ_2 drops to 1
    at the operating state (0.5, 0)."""
    u = sp.Symbol("u", real=True)
    d = fd.discrete_system([x1, x2], [u], [u, x1 * x2])
    assert fd.forward_flatness_test(d).static
    v = fd.forward_flatness_test(d, at=[0.5, 0])
    assert not v and v.witness.step == 2 and v.witness.dim == 1
    assert fd.forward_flatness_test(d, at=[0.5, 1.0])


def _named_like_ours():
    """A chain whose states are named like fldisc's own symbols: h, v1, z1."""
    hs, v1, z1, u = sp.symbols("h v1 z1 u", real=True)
    return fd.discrete_system([hs, v1, z1], [u], [hs + v1, v1 + z1, z1 + u], name="ours")


@pytest.mark.parametrize("make", [
    lambda: fd.euler_discretization(fd.examples.kinematic_car().system, h),   # a parameter
    lambda: fd.euler_discretization(fd.examples.unicycle().system, h),        # an angle state
    _named_like_ours,
])
def test_pointwise_reason_says_how_it_was_decided_and_claims_no_bound(make):
    v = fd.forward_flatness_test(make())
    for text in (v.reason, v.static.reason):
        assert "double precision" in text and "no probabilistic bound" in text
        assert "independent runs" in text and "fibre points per intersection" in text
    assert v.guarantee in v.reason


# --- the public surface -------------------------------------------------------------------------

def test_every_public_name_is_exported_and_no_module_imports_a_private_name():
    for name in fd.flatness.__all__:
        assert getattr(fd.flatness, name) is not None
    for path in pathlib.Path(fd.flatness.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, f"{path.name} imports {private} from {node.module}"

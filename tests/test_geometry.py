"""Lie derivatives, Lie brackets, ad and distributions (fldisc.geometry)."""

import pytest
import sympy as sp
from hypothesis import event, given, strategies as st

import fldisc as fd
from fldisc.errors import DimensionError, NotSympyError
from fldisc.geometry import BracketWitness

x1, x2, x3 = X3 = sp.symbols("x1 x2 x3", real=True)
X2 = (x1, x2)
h = sp.Symbol("h", positive=True)


def zero(mat):
    return all(sp.expand(e) == 0 for e in sp.Matrix(mat))


def col(*entries):
    return sp.Matrix(entries)


# --- Lie derivative ------------------------------------------------------------------------------

def test_lie_derivative_by_hand():
    f = col(x2, x1**2)
    assert sp.expand(fd.lie_derivative(x1 * x2, f, X2) - (x2**2 + x1**3)) == 0
    assert sp.expand(fd.lie_derivative(x1 * x2, f, X2, order=2) - 5 * x1**2 * x2) == 0
    assert sp.expand(fd.lie_derivative(x1 * x2, f, X2, order=0) - x1 * x2) == 0
    assert fd.lie_derivative(sp.Integer(7), f, X2) == 0


def test_lie_derivative_of_a_column_is_taken_entrywise():
    f = col(x2, -x1)
    out = fd.lie_derivative(sp.Matrix([x1, x1**2 + x2**2]), f, X2)
    assert isinstance(out, sp.MatrixBase)
    assert zero(out - col(x2, 0))
    # a plain list is a column too (not its first entry)
    out = fd.lie_derivative([x1, x1 * x2], f, X2, order=2)
    assert isinstance(out, sp.MatrixBase) and out.shape == (2, 1)
    assert zero(out - col(-x1, -4 * x1 * x2))    # L_f(x2² − x1²) = −4 x1 x2


def test_lie_derivative_accepts_lists_and_checks_length():
    assert sp.expand(fd.lie_derivative(x1**2, [1, 0], X2) - 2 * x1) == 0
    with pytest.raises(DimensionError):
        fd.lie_derivative(x1, col(1, 0, 0), X2)
    with pytest.raises(NotSympyError):
        fd.lie_derivative(x1, "x2, x1", X2)


# --- Lie bracket: the sign convention [a, b] = Db·a − Da·b -----------------------------------------

def test_bracket_sign_convention():
    # a = ∂1, b = x1 ∂2: Db·a = e2 and Da = 0, so [a, b] = +e2 (the other convention gives −e2).
    a, b = col(1, 0), col(0, x1)
    assert zero(fd.lie_bracket(a, b, X2) - col(0, 1))
    assert zero(fd.lie_bracket(b, a, X2) - col(0, -1))


def test_bracket_by_hand_on_three_states():
    a, b = col(x2, 0, 1), col(0, x1 * x3, x2)
    # Db = [[0,0,0],[x3,0,x1],[0,1,0]], Da = [[0,1,0],[0,0,0],[0,0,0]]
    expected = col(0, x3 * x2 + x1, 0) - col(x1 * x3, 0, 0)
    assert zero(fd.lie_bracket(a, b, X3) - expected)


def test_ad():
    f, g = col(x2, x1**2), col(0, 1)
    assert zero(fd.ad(f, g, X2, 0) - g)
    assert zero(fd.ad(f, g, X2, 1) - col(-1, 0))        # Dg·f − Df·g = −(1, 0)
    assert zero(fd.ad(f, g, X2) - col(-1, 0))           # k = 1 by default
    assert zero(fd.ad(f, g, X2, 2) - col(0, 2 * x1))    # [f, (−1, 0)] = −Df·(−1, 0)
    assert zero(fd.ad(f, g, X2, 2) - fd.lie_bracket(f, fd.lie_bracket(f, g, X2), X2))


def test_ad_of_a_linear_system_is_the_controllability_matrix():
    # f = Ax, g = b: ad_f^k g = (−1)^k A^k b with this sign convention.
    A = sp.Matrix([[0, 1, 0], [0, 0, 1], [-1, -2, -3]])
    b = col(0, 0, 1)
    f = A * sp.Matrix(X3)
    for k in range(4):
        assert zero(fd.ad(f, b, X3, k) - (-1) ** k * A**k * b)


def test_bracket_checks_lengths():
    with pytest.raises(DimensionError):
        fd.lie_bracket(col(1, 0), col(1, 0, 0), X2)
    with pytest.raises(DimensionError):
        fd.lie_bracket(col(1, 0, 0), col(1, 0, 0), X2)


def test_jacobian():
    assert fd.jacobian(col(x1 * x2, x2**2), X2) == sp.Matrix([[x2, x1], [0, 2 * x2]])


# --- properties on random polynomial fields ----------------------------------------------------

def polynomials(symbols, degree=2, coeff=3, terms=3):
    """Sparse random integer polynomials: up to ``terms`` monomials of degree ≤ ``degree``."""
    monomials = sorted(sp.itermonomials(symbols, degree), key=sp.default_sort_key)
    term = st.tuples(st.integers(-coeff, coeff), st.sampled_from(monomials))
    return st.lists(term, max_size=terms).map(lambda ts: sp.Add(*[ci * mi for ci, mi in ts]))


def fields(symbols, degree=2):
    return st.lists(polynomials(symbols, degree), min_size=len(symbols), max_size=len(symbols)).map(
        sp.Matrix)


dims = st.sampled_from([X2, X3])


@given(st.data())
def test_antisymmetry(data):
    x = data.draw(dims)
    a, b = data.draw(fields(x)), data.draw(fields(x))
    assert zero(fd.lie_bracket(a, b, x) + fd.lie_bracket(b, a, x))
    assert zero(fd.lie_bracket(a, a, x))


@given(st.data())
def test_jacobi_identity(data):
    x = data.draw(dims)
    a, b, c = (data.draw(fields(x)) for _ in range(3))
    br = lambda p, q: fd.lie_bracket(p, q, x)  # noqa: E731
    assert zero(br(a, br(b, c)) + br(b, br(c, a)) + br(c, br(a, b)))


@given(st.data())
def test_bracket_is_the_commutator_of_lie_derivatives(data):
    """L_[a,b] φ = L_a L_b φ − L_b L_a φ: fixes the sign (the other convention flips it)."""
    x = data.draw(dims)
    a, b = data.draw(fields(x)), data.draw(fields(x))
    phi = data.draw(polynomials(x, 3))
    L = lambda v, p: fd.lie_derivative(p, v, x)  # noqa: E731
    assert sp.expand(L(fd.lie_bracket(a, b, x), phi) - (L(a, L(b, phi)) - L(b, L(a, phi)))) == 0


@given(st.data())
def test_bracket_is_bilinear_and_leibniz(data):
    x = data.draw(dims)
    a, b, c = (data.draw(fields(x, 1)) for _ in range(3))
    phi = data.draw(polynomials(x, 1))
    k = data.draw(st.integers(-3, 3))
    br = lambda p, q: fd.lie_bracket(p, q, x)  # noqa: E731
    assert zero(br(a, k * b + c) - (k * br(a, b) + br(a, c)))
    # [a, φ b] = φ [a, b] + (L_a φ) b
    assert zero(br(a, phi * b) - (phi * br(a, b) + fd.lie_derivative(phi, a, x) * b))


# --- Distribution ------------------------------------------------------------------------------

def test_rank_dropping_distribution():
    D = fd.Distribution([col(1, 0), col(0, x1)], X2)
    assert len(D) == 2
    assert D.matrix == sp.Matrix([[1, 0], [0, x1]])
    assert D.rank() == 2
    assert D.rank_at([0, 5]) == 1
    assert D.rank_at({x1: 0, x2: -3}) == 1
    assert D.rank_at([0.5, 0.0]) == 2
    assert D.rank_at([2, 0]) == 2
    assert D.contains(col(0, 1))          # generically: e2 = (1/x1)·(x1 e2)
    assert D.is_involutive()


def test_rank_at_with_irrational_values():
    D = fd.Distribution([col(1, x2), col(1, x1 * x2)], X2)   # det = x2 (x1 − 1)
    assert D.rank() == 2
    assert D.rank_at({x1: sp.Integer(1), x2: sp.sqrt(2)}) == 1
    assert D.rank_at({x1: sp.sqrt(2), x2: sp.sqrt(3)}) == 2


def test_rank_contains_basis():
    a, b = col(1, 0, x2), col(0, 1, 0)
    D = fd.Distribution([a, 2 * a, b, a + x1 * b], X3)
    assert D.rank() == 2
    assert D.contains(x1**2 * a - x3 * b)
    assert D.contains(col(0, 0, 0))
    assert not D.contains(col(0, 0, 1))
    assert not D.contains(col(1, 0, 0))
    B = D.basis()
    assert isinstance(B, fd.Distribution)
    assert len(B) == 2 and B.rank() == 2
    assert B.fields[0] == a and B.fields[1] == b      # the first independent fields, in order
    assert fd.Distribution([sp.zeros(3, 1)], X3).basis().fields == ()


def test_empty_and_full_distributions():
    E = fd.Distribution([], X2)
    assert E.rank() == 0 and len(E) == 0
    assert E.contains(col(0, 0)) and not E.contains(col(1, x1))
    assert E.is_involutive()
    full = fd.Distribution([col(1, 0), col(x2, 1)], X2)
    assert full.rank() == 2 and full.contains(col(x1**5, -x2)) and full.is_involutive()


def test_distribution_addition():
    D = fd.Distribution([col(1, 0, 0)], X3) + fd.Distribution([col(0, 1, h)], X3, params=[h])
    assert len(D) == 2 and D.params == (h,) and D.rank() == 2
    with pytest.raises(DimensionError):
        fd.Distribution([col(1, 0)], X2) + fd.Distribution([col(1, 0, 0)], X3)


def test_distribution_field_length_is_checked():
    with pytest.raises(DimensionError):
        fd.Distribution([col(1, 0), col(1, 0, 0)], X2)


def test_distribution_with_a_parameter():
    # the fields are independent for h ≠ 0, dependent for h = 0
    D = fd.Distribution([col(1, 0), col(1, h)], X2, params=[h])
    assert D.rank() == 2
    assert D.rank_at({x1: 0, x2: 0, h: 0}) == 1


def test_involutive_distributions():
    # span{∂1, ∂2 + x1 ∂3}^⊥-free examples: integrable ones
    assert fd.Distribution([col(1, 0, 0), col(0, 1, 0)], X3).is_involutive()
    assert fd.Distribution([col(1, 0, x2), col(0, 1, x1)], X3).is_involutive()  # d(x3 − x1 x2) = 0
    # a single field is always involutive
    assert fd.Distribution([col(x2, x3**2, x1)], X3).is_involutive()


def _outside(D, v, point):
    """v ∉ span D at ``point``: rank of [D | v] exceeds rank D there (exact rational check)."""
    M = D.matrix.subs(point)
    return M.row_join(sp.Matrix(v).subs(point)).rank() > M.rank()


def test_non_involutive_with_witness():
    a, b = col(1, 0, 0), col(0, 1, x1)          # contact distribution: [a, b] = ∂3
    D = fd.Distribution([a, b], X3)
    verdict = D.is_involutive()
    assert not verdict and verdict.holds is False
    wit = verdict.witness
    assert isinstance(wit, BracketWitness)
    assert (wit.i, wit.j) == (0, 1)
    assert wit.a == a and wit.b == b
    assert zero(wit.bracket - col(0, 0, 1))
    assert zero(wit.bracket - fd.lie_bracket(wit.a, wit.b, X3))
    for pt in ({x1: 0, x2: 0, x3: 0}, {x1: 3, x2: -2, x3: 7}):
        assert _outside(D, wit.bracket, pt)
    assert "not" in verdict.reason


def test_witness_indices_refer_to_the_basis():
    # a redundant first field: the basis is (a, b), and the witness names basis fields 0 and 1
    a, b = col(1, 0, 0), col(0, 1, x1)
    verdict = fd.Distribution([a, 3 * a, b], X3).is_involutive()
    assert not verdict
    assert (verdict.witness.i, verdict.witness.j) == (0, 1)
    assert verdict.witness.b == b


def test_witness_of_the_paper_distribution(paper):
    s = paper.system
    D = fd.Distribution([s.g_column(0), s.g_column(1)], s.x)
    v = D.is_involutive()
    assert not v
    assert zero(v.witness.bracket - col(0, 0, 0, 1))
    assert _outside(D, v.witness.bracket, dict(zip(s.x, [1, 2, 3, 4])))


@given(st.data())
def test_involutivity_against_a_determinant(data):
    """Random 2-field distributions on ℝ³, decided independently: for independent a, b the
    distribution is involutive iff det[a, b, [a, b]] ≡ 0; a failure's witness is that bracket."""
    a, b = data.draw(fields(X3, 1)), data.draw(fields(X3, 1))
    D = fd.Distribution([a, b], X3)
    verdict = D.is_involutive()
    M = sp.Matrix.hstack(a, b)
    independent = any(sp.expand(M[i, 0] * M[j, 1] - M[j, 0] * M[i, 1]) != 0   # a 2×2 minor ≢ 0
                      for i in range(3) for j in range(i + 1, 3))
    det = sp.expand(sp.Matrix.hstack(a, b, fd.lie_bracket(a, b, X3)).det())
    event("rank < 2" if not independent else ("involutive" if det == 0 else "not involutive"))
    if not independent:
        assert verdict          # rank ≤ 1: a single field (or none) is involutive
        return
    assert bool(verdict) == (det == 0)
    if not verdict:
        wit = verdict.witness
        assert isinstance(wit, BracketWitness)
        assert (wit.a, wit.b) == (sp.ImmutableMatrix(a), sp.ImmutableMatrix(b))
        assert zero(wit.bracket - fd.lie_bracket(a, b, X3))


def _distributions():
    """The G_i of gallery systems (one with a parameter, one with angles, one named like fldisc's
    own symbols) and random polynomial fields."""
    x1, x2, b = sp.symbols("x1 x2 b", real=True)
    h, v1, z1 = sp.symbols("h v1 z1", real=True)
    systems = [fd.examples.paper_example().system, fd.examples.unicycle().system,
               fd.examples.cart_pole().system, fd.examples.curved_chain(4).system,
               fd.ControlAffineSystem([x1, x2], [b * x2 + x1**2, 0], [[0], [1]], [sp.Symbol("u")], params=[b]),
               fd.ControlAffineSystem([h, z1, v1], [z1 + h**2, v1, 0], [[0], [0], [1]], [sp.Symbol("w")])]
    out = []
    for s in systems:
        fields = [s.g[:, k] for k in range(s.g.cols)]
        for _ in range(len(s.x) - 1):
            out.append((list(fields), s.x, s.params))
            fields = fields + [fd.lie_bracket(s.f, v, s.x, simplify=False) for v in fields[-s.g.cols:]]
    return out


@pytest.mark.parametrize("fields, x, params", _distributions())
def test_pointwise_ranks_agree_with_the_symbolic_path(fields, x, params):
    fast = fd.Distribution(fields, x, params)
    slow = fd.Distribution(fields, x, params, method="symbolic")
    assert fast.rank() == slow.rank() and fast.basis_indices() == slow.basis_indices()
    assert bool(fast.is_involutive()) == bool(slow.is_involutive())
    probe = fd.lie_bracket(fields[0], fields[-1], x, simplify=False)
    assert fast.contains(probe) == slow.contains(probe)
    assert fast.contains(fields[0] * 3) and slow.contains(fields[0] * 3)


def test_unknown_rank_method_is_rejected():
    with pytest.raises(fd.errors.InvalidInputError, match="method"):
        fd.Distribution([[1, 0]], sp.symbols("x1 x2"), method="fast")

"""The machinery of the pointwise Grizzle test: jets, arithmetics, the 1-jets of D_i along a
chain (against the symbolic fields), witnesses at real points, the operating point."""

from fractions import Fraction

import mpmath
import pytest
import sympy as sp

import fldisc as fd
from fldisc._sym import rank_at
from fldisc.errors import InvalidInputError
from fldisc.pointwise.arith import PRIME, ModP, ModPrime, OutsideDomain, Rationals, Reals
from fldisc.pointwise.jets import JetProgram, is_rational_program
from fldisc.grizzle.pointwise import Chain, Programs, choose_arithmetic
from fldisc.grizzle.problem import prepare
from fldisc.grizzle.symbolic import SymbolicTrack

h = sp.Symbol("h", positive=True)
x, y, z, a = sp.symbols("x y z a", real=True)
POINT = {x: sp.Rational(1, 3), y: sp.Rational(-2, 5), z: sp.Rational(3, 4), a: sp.Rational(5, 7)}


def _eval(arith, prog):
    q = lambda s: arith.number(Fraction(int(POINT[s].p), int(POINT[s].q)))
    return prog([q(x), q(y), q(z)], [q(a)])


def test_jets_of_transcendental_expressions_match_sympy():
    exprs = [x**2 * y + sp.sin(x * y) / (1 + z**2), sp.exp(a * x) * sp.sqrt(1 + y**2) + sp.tan(z),
             x**3 / (y - 2) + a * z, sp.cos(x + y) * sp.Rational(3, 7) + sp.log(2 + z**2), 5 + a,
             sp.atan(x * z) * sp.pi, x**a]
    A = Reals(50)
    vals, J, H = _eval(A, JetProgram(exprs, [x, y, z], [a], A))
    worst = 0
    for i, e in enumerate(exprs):
        worst = max(worst, abs(sp.N(e.subs(POINT), 50) - sp.Float(str(vals[i]), 50)))
        for j, s in enumerate((x, y, z)):
            worst = max(worst, abs(sp.N(e.diff(s).subs(POINT), 50) - sp.Float(str(J[i][j]), 50)))
            for k, t in enumerate((x, y, z)):
                worst = max(worst, abs(sp.N(e.diff(s, t).subs(POINT), 50) - sp.Float(str(H[i][j][k]), 50)))
    assert worst < 1e-40


@pytest.mark.parametrize("arith", [ModPrime(), Rationals()], ids=["mod p", "rational"])
def test_jets_of_rational_expressions_are_exact(arith):
    exprs = [x**2 * y + x / (1 + z**2), x**3 / (y - 2) + a * z**2, sp.Rational(3, 7) * x * y * z / a, a]
    assert is_rational_program(exprs, (x, y, z, a)) and not is_rational_program([sp.sin(x)], (x,))
    vals, J, H = _eval(arith, JetProgram(exprs, [x, y, z], [a], arith))
    exact = lambda e: arith.number(Fraction(int(sp.Rational(e).p), int(sp.Rational(e).q)))
    for i, e in enumerate(exprs):
        assert vals[i] == exact(e.subs(POINT))
        for j, s in enumerate((x, y, z)):
            assert J[i][j] == exact(e.diff(s).subs(POINT))
            for k, t in enumerate((x, y, z)):
                assert H[i][j][k] == exact(e.diff(s, t).subs(POINT))


def test_jets_outside_the_domain_and_unsupported_functions():
    A = Reals(30)
    prog = JetProgram([sp.sqrt(x), 1 / y], [x, y], [], A)
    with pytest.raises(OutsideDomain):
        prog([A.number(-1), A.number(1)], [])
    with pytest.raises(OutsideDomain):
        prog([A.number(1), A.number(0)], [])
    with pytest.raises(InvalidInputError, match="symbolic"):
        JetProgram([sp.Max(x, y)], [x, y], [], A)
    M = ModPrime()
    with pytest.raises(OutsideDomain):
        JetProgram([1 / x], [x], [], M)([M.number(0)], [])


def test_prime_field_and_linear_algebra():
    u, v = ModP(3), ModP(PRIME - 1)
    assert u + v == 2 and u * v == PRIME - 3 and (u / v) * v == u and u**-1 * 3 == 1
    with pytest.raises(OutsideDomain):
        ModP(0) ** -1
    for arith in (ModPrime(), Rationals(), Reals()):
        M = arith.array([[1, 2, 3], [2, 4, 7], [0, 0, 1]])
        assert arith.independent_columns(M) == [0, 2]
        X = arith.solve(arith.array([[2, 1], [1, 1]]), arith.array([[3], [2]]))
        assert all(arith.is_zero(e - 1) for e in X.ravel()) if arith.exact else max(abs(e - 1) for e in X.ravel()) < 1e-50
        assert arith.in_span(M[:, [0]], M[:, 1]) and not arith.in_span(M[:, [0]], M[:, 2])


def test_float_ranks_ignore_rounding_noise_but_see_small_directions():
    A = Reals()
    tiny = A.ctx.mpf(10) ** -50
    M = A.array([[1, 1 + tiny], [1, 1]])      # a rounding-size difference: dependent
    assert A.independent_columns(M) == [0]
    M = A.array([[1, 1 + A.ctx.mpf(10) ** -12], [1, 1]])   # h⁷-size: a real direction
    assert A.independent_columns(M) == [0, 1]
    M = A.array([[1, 0], [tiny, 1]])           # a row of noise does not make a pivot
    assert A.independent_columns(M.T) == [0, 1] and A.independent_columns(A.array([[1], [tiny]]).T) == [0]


@pytest.mark.parametrize("name, kind", [("paper Example 1", "lifted forward"), ("paper Example 1", "euler"),
                                        ("unicycle", "lifted forward"), ("curved chain", "lifted forward"),
                                        ("kinematic car", "euler")])
def test_chain_jets_of_D_are_the_symbolic_fields(name, kind):
    """Along a chain, the values and first derivatives of the D_(i+1) basis the pointwise path
    carries equal the symbolic path's fields (and their Jacobians) at the chain's points."""
    ex = fd.examples.GALLERY[name]() if name != "curved chain" else fd.examples.curved_chain(3)
    pb = prepare(ex.scheme(kind, h))
    A = Reals()
    chain, track = Chain(pb, Programs(pb, A), 5), SymbolicTrack(pb)
    num = lambda v: sp.Float(mpmath.nstr(v, 50), 50)
    for i in range(pb.n):
        res = chain.step(i)
        if res.dim_next in (0, pb.n) or res.failing is not None:
            break
        sub = {**{s: num(v) for s, v in zip(pb.x, chain.p[:pb.n])}, **{s: num(v) for s, v in zip(pb.generic, chain.g)}}
        for k, f in enumerate(track.fields(i + 1)):
            val = sp.Matrix(f).evalf(45, subs=sub)
            jac = sp.Matrix(f).jacobian(sp.Matrix(pb.x)).evalf(45, subs=sub)
            assert max(abs(val[r] - num(chain.V[r, k])) for r in range(pb.n)) < 1e-35
            assert max(abs(jac[r, j] - num(chain.dV[r, k, j])) for r in range(pb.n) for j in range(pb.n)) < 1e-35


def test_the_arithmetic_is_exact_for_rational_explicit_schemes():
    paper = fd.examples.paper_example()
    assert isinstance(choose_arithmetic(prepare(paper.scheme("euler", h))), ModPrime)
    assert isinstance(choose_arithmetic(prepare(paper.scheme("lifted forward", h))), Reals)  # needs Φ⁻¹
    assert isinstance(choose_arithmetic(prepare(fd.examples.pvtol().scheme("euler", h))), Reals)


def test_float_witness_is_a_real_point_where_the_bracket_leaves():
    ex = fd.examples.pvtol()
    scheme = ex.scheme("euler", h)
    v = fd.grizzle_test(scheme)
    assert not v and v.witness.step == 0 and "floating point" in v.witness.arithmetic
    w, step = v.witness, v.steps[0]
    S = (step.Delta + fd.kernel_distribution(scheme)).matrix
    p = w.point
    assert all(isinstance(c, sp.Float) for c in p.values()) and set(p) == set(scheme.x + scheme.u + (h,) + scheme.params)
    assert rank_at(S.row_join(w.bracket), p) == rank_at(S, p) + 1 == step.dim_sum + 1
    assert max(abs(e) for e in (sp.Matrix(w.bracket).evalf(40, subs=p) - w.value)) < 1e-25
    assert w.symbolic_names == ("a", "b", "bracket") and "Matrix" not in repr(w)


def test_operating_point_off_equilibrium_uses_preimages():
    """At the paper's ξ(0) (not an equilibrium) the ranks are confirmed through a backward chain
    of preimages by Newton's method; a point on the singular set of the lifted scheme is not."""
    ex = fd.examples.paper_example()
    lifted = ex.scheme("lifted forward", h)
    assert fd.grizzle_test(lifted, at=ex.x0)
    euler = ex.scheme("euler", h)
    assert "D1,1" in fd.grizzle_test(euler, at=ex.x0, u0=[0.5, -0.2]).reason


def test_operating_point_preimages_may_move_the_input():
    """Maglev, lifted forward scheme: with u held at 0 and a generic h the current decays too
    fast for ψ(x_0) to have a preimage, so the backward chain moves the input too (least-norm
    Newton); the ranks are then confirmed at the operating point, and agree with the symbolic
    reference's verdict."""
    x1 = sp.Symbol("x1", positive=True)
    x2, x3, u = sp.symbols("x2 x3 u", real=True)
    g, c, R, L, r = sp.symbols("g c R L r", positive=True)
    maglev = fd.ControlAffineSystem([x1, x2, x3], [x2, g - c * x3**2 / x1**2, -R * x3 / L],
                                    [[0], [0], [1 / L]], [u], params=[g, c, R, L, r])
    lifted = fd.fl_discretization(fd.linearize_by_outputs(maglev, [x1 - r]),
                                  fd.forward_euler_map(), h)
    values = {g: 9.81, c: 1.0, R: 1.0, L: 0.1, r: 0.5}
    for params in (None, values):
        v = fd.grizzle_test(lifted, at=[0.6, 0, 1.8], params=params)
        assert v and "confirmed at the operating point" in v.reason, v.reason
        assert [s.dim_next for s in v.steps] == [1, 2, 3]
    assert fd.grizzle_test(lifted, method="symbolic")


def test_a_rank_drop_at_the_operating_point_fails_the_test():
    """x1⁺ = x1 + h x2², x2⁺ = x2 + h u: linearizable where x2 ≠ 0 (generically), but D_2 has
    rank 1 on x2 = 0."""
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    s = fd.ControlAffineSystem([x1, x2], [x2**2, 0], [[0], [1]], [u], name="square")
    scheme = fd.euler_discretization(s, h)
    assert fd.grizzle_test(scheme) and fd.grizzle_test(scheme, at=[1, 1])
    for method in ("pointwise", "symbolic"):
        v = fd.grizzle_test(scheme, at=[0, 0], method=method)
        assert not v and "operating point" in v.reason and v.witness.step == 1, v.reason


def test_records_build_symbolic_objects_on_access_only(monkeypatch):
    calls = []
    for name in ("delta", "fields"):
        def counted(self, i, _original=getattr(SymbolicTrack, name), _name=name):
            calls.append((_name, i))
            return _original(self, i)
        monkeypatch.setattr(SymbolicTrack, name, counted)
    ex = fd.examples.curved_chain(3)
    v = fd.grizzle_test(ex.scheme("euler", h))
    step = v.steps[1]
    assert calls == []
    assert len(step.D_next) == step.dim_next == 2 and len(step.D) == 1
    assert step.Delta.rank() == step.dim
    assert ("fields", 2) in calls and ("delta", 1) in calls
    assert "involutive=holds" in repr(step)
    with pytest.raises(AttributeError):
        step.dim_sum = 0


def test_combining_chains_keeps_the_generic_outcome():
    from fldisc.errors import UndecidedError
    from fldisc.grizzle.pointwise import PointStep, _combine

    good = PointStep(rank_DF=3, dims=(2, 4, 1), basis=(0, 1, 2, 3), dim_next=3)
    special = PointStep(rank_DF=3, dims=(2, 3, 1), basis=(0, 1, 3), dim_next=2)
    res, keep = _combine([special, good])
    assert res is good and keep == [1]
    later = PointStep(rank_DF=3, dims=(2, 4, 1), basis=(0, 1, 3, 4), dim_next=3)
    assert _combine([later, good]) == (good, [1])                 # the lexicographically first basis
    fail_late = PointStep(rank_DF=3, dims=(2, 4, 1), basis=(0, 1, 2, 3), failing=(1, 3, None))
    fail_early = PointStep(rank_DF=3, dims=(2, 4, 1), basis=(0, 1, 2, 3), failing=(0, 2, None))
    assert _combine([good, fail_late])[0] is fail_late             # a bracket that leaves, leaves
    assert _combine([fail_late, fail_early])[0] is fail_early      # the first pair over the chains
    odd = PointStep(rank_DF=3, dims=(3, 3, 1), basis=(0, 1, 2), dim_next=3)
    with pytest.raises(UndecidedError, match="disagree"):
        _combine([odd, good])

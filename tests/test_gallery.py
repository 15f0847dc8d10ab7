"""The gallery chapter's promises, as tests: the static FL test stops at full rank, every gallery
system's reference is in the bibliography, and bad input on every gallery system (a point on its
singular set or outside its domain, a step past its stability bound) gets a named error."""

import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import fldisc as fd
from fldisc import errors as E
from fldisc.linearization import static

BIB = Path(__file__).resolve().parent.parent / "book" / "references.bib"


# --- the static test stops once G_i is the whole tangent space ----------------------------------

def test_static_fl_test_stops_at_full_rank(monkeypatch):
    """The two-link arm, symbolically: G_1 has rank 4 = n, so ad_f² g is never computed (it is
    slow: rational trigonometric entries), and the steps 2, 3 record G_j = TX."""
    ex = fd.examples.two_link_arm()
    calls = []
    real_ad = static.ad
    monkeypatch.setattr(static, "ad", lambda *a, **k: calls.append(1) or real_ad(*a, **k))
    v = fd.static_fl_test(ex.system, method="symbolic")
    assert v and [s.dim for s in v.steps] == [2, 4, 4, 4] and len(calls) == 2   # ad_f g_1, ad_f g_2
    assert all(bool(s.involutive) for s in v.steps[:3])
    assert v.steps[2].fields == v.steps[1].fields


def test_static_fl_test_unchanged_below_full_rank():
    """Example 1 extended, where G_i reaches full rank n = 5 at i = 2: the ranks below it are
    still computed (2, 4, then 5, 5, 5); the plant itself fails at G_0."""
    ex = fd.examples.paper_example()
    v = fd.static_fl_test(ex.extended)
    assert v and [s.dim for s in v.steps] == [2, 4, 5, 5, 5]
    assert fd.static_fl_test(ex.extended, at=ex.x0)
    w = fd.static_fl_test(ex.system)
    assert not w and w.witness.step == 0


# --- references -------------------------------------------------------------------------------

def test_every_gallery_reference_is_in_the_bibliography():
    keys = set(re.findall(r"^@\w+\{([^,]+),", BIB.read_text(encoding="utf-8"), flags=re.M))
    for name, make in fd.examples.GALLERY.items():
        assert make().reference in keys, (name, make().reference)


# --- the zero test does not simplify what is visibly nonzero -------------------------------------

def test_simplify_zero_skips_expressions_that_evaluate_nonzero(monkeypatch):
    from fldisc import _sym

    x, y = sp.symbols("x y", real=True)
    called = []
    real = sp.simplify
    monkeypatch.setattr(_sym.sp, "simplify", lambda e, *a, **k: called.append(e) or real(e, *a, **k))
    assert _sym.simplify_zero(sp.sin(x) ** 2 + sp.cos(y)) != 0 and not called        # nonzero: no simplify
    assert _sym.simplify_zero(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1) == 0 and called   # zero: simplified
    ok, res = _sym.residual_is_zero(sp.Matrix([sp.sqrt(x**2) - sp.Abs(x), x * y]))
    assert not ok and res[0] == 0 and res[1] == x * y



# --- bad input on every gallery system ---------------------------------------------------------

FL_NAMES = [n for n, make in fd.examples.GALLERY.items() if make().is_linearizable]


def _on_singular_set(ex):
    """A copy of x0 moved onto the zero set of the first factor of the singular set (solved for
    the first state the factor contains), or None when the singular set is empty."""
    lin = ex.linearization
    if not lin.singular_set:
        return None
    factor = lin.singular_set[0].subs(dict(ex.params))
    x = ex.extended.x
    s = next(v for v in x if v in factor.free_symbols)
    others = {v: sp.nsimplify(val) for v, val in zip(x, ex.x0) if v != s}
    root = sp.solve(factor.subs(others), s)[0]
    return np.array([float(root) if v == s else float(val) for v, val in zip(x, ex.x0)])


@pytest.mark.parametrize("name", FL_NAMES)
def test_an_initial_condition_on_the_singular_set_is_named(name):
    ex = fd.examples.GALLERY[name]()
    point = _on_singular_set(ex)
    params = dict(ex.params) or None
    if point is None:      # nothing is singular: every state is regular (the tanks: inside the domain)
        rng = np.random.default_rng(0)
        for _ in range(5):
            x = ex.x0 + 0.1 * rng.standard_normal(ex.extended.n)
            ex.linearization.check_regular(np.abs(x) if name == "two tanks" else x, params=params)
        return
    for kind in ("lifted forward", "lifted midpoint", "euler"):
        with pytest.raises(E.SingularPointError, match="singular set") as info:
            fd.simulate(ex.scheme(kind), point, ex.controller, T=10 * ex.h, params=params)
        assert "initial condition" in str(info.value)
    with pytest.raises(E.SingularPointError, match="singular set"):
        ex.scheme("lifted forward").verify(at=point, params=params)


def test_the_tanks_boundary_is_outside_the_domain():
    ex = fd.examples.two_tanks()
    with pytest.raises(E.DomainError, match=r"outside the declared domain of two tanks: x1 > 0 fails"):
        fd.simulate(ex.scheme("lifted forward"), [0.0, 0.3], ex.controller, T=0.5, params=ex.params)


@pytest.mark.parametrize("name", FL_NAMES)
def test_a_step_past_the_stability_bound_is_named(name):
    """At 1.5 h* the discrete loop in z is unstable: fd.simulate stops with a DivergenceError (or
    its subclass LeftDomainError) that names the time and the step, instead of returning garbage."""
    ex = fd.examples.GALLERY[name]()
    lifted = ex.scheme("lifted forward")
    hstar = fd.simulation.largest_stable_step(lifted, ex.controller.K)
    assert np.isfinite(hstar) and hstar > ex.h
    h_bad = 1.5 * hstar
    with pytest.raises(E.DivergenceError) as info:
        fd.simulate(lifted, ex.x0, ex.controller, h=h_bad, T=200 * h_bad, params=dict(ex.params) or None)
    message = str(info.value)
    assert "t = " in message and "step k = " in message and info.value.k >= 0
    assert info.value.partial.ok is False and len(info.value.partial.t) >= 1


@pytest.mark.parametrize("name", ["cart-pole", "ball and beam"])
def test_systems_that_are_not_linearizable_have_no_lifted_scheme(name):
    ex = fd.examples.GALLERY[name]()
    with pytest.raises(E.InvalidInputError, match="not feedback linearizable"):
        ex.scheme("lifted forward")
    assert not fd.static_fl_test(ex.system)


# --- the README's "Use fldisc on your own system" runs ---------------------------------------------

def test_the_readme_snippet_runs(capsys):
    pytest.importorskip("control", reason="python-control is not installed: pip install -e '.[test]'")
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Use fldisc on your own system"):readme.index("## Layout")]
    snippet = section.split("```python\n", 1)[1].split("```", 1)[0]
    namespace = {}
    exec(compile(snippet, "README.md", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("Verdict(holds") and out[1].startswith("Verdict(holds") and out[2].startswith("Verdict(holds")
    assert float(out[3]) < 0.05 and namespace["traj"].ok and namespace["loop"].dt == 0.05
    assert "08_your_own_system" in section and "07_gallery" in section

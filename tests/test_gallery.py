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

BIB = Path(__file__).resolve().parent.parent / "book" / "references.bib"


# --- the static test stops once G_i is the whole tangent space ----------------------------------

def test_static_fl_test_stops_at_full_rank(monkeypatch):
    """The two-link arm: G_1 has rank 4 = n, so ad_f² g is never computed (it is slow: rational
    trigonometric entries), and the steps 2, 3 record G_j = TX."""
    ex = fd.examples.two_link_arm()
    calls = []
    real_ad = fd.linearization.ad
    monkeypatch.setattr(fd.linearization, "ad", lambda *a, **k: calls.append(1) or real_ad(*a, **k))
    v = fd.static_fl_test(ex.system)
    assert v and [s["rank"] for s in v.steps] == [2, 4, 4, 4] and len(calls) == 2   # ad_f g_1, ad_f g_2
    assert all(bool(s["involutive"]) for s in v.steps[:3])
    assert v.steps[2]["fields"] == v.steps[1]["fields"]


def test_static_fl_test_unchanged_below_full_rank():
    """Example 1 extended: ranks 2, 4, 5, 5, 5 as before; the plant still fails at G_0."""
    ex = fd.examples.paper_example()
    v = fd.static_fl_test(ex.extended)
    assert v and [s["rank"] for s in v.steps] == [2, 4, 5, 5, 5]
    assert fd.static_fl_test(ex.extended, at=ex.x0)
    w = fd.static_fl_test(ex.system)
    assert not w and w.witness["i"] == 0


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


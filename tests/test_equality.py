"""Equality, chosen once: structural for the objects defined by data one writes down (systems,
compensators, laws, the records of a verdict), the name excluded; identity for the objects that
hold derived work (linearizations, discretization maps, schemes)."""

import numpy as np
import sympy as sp

import fldisc as fd

x1, x2, u, w, mu = sp.symbols("x1 x2 u w mu", real=True)
b = sp.Symbol("b", positive=True)
h = sp.Symbol("h", positive=True)


def _pendulum(name, gain=b):
    return fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [gain]], [u], params=[b], name=name)


def test_systems_are_equal_by_their_equations_whatever_their_name():
    P, Q = _pendulum("P"), _pendulum("Q")
    assert P == Q and hash(P) == hash(Q) and P is not Q and P.name != Q.name
    assert P != _pendulum("P", gain=2 * b)
    assert len({P, Q}) == 1
    R = fd.NonlinearSystem([x1], [x1 * u**2], [u], name="R")
    S = fd.NonlinearSystem([x1], [x1 * u**2], [u], name="S")
    assert R == S and hash(R) == hash(S)
    assert R != fd.NonlinearSystem([x1], [x1 * u**3], [u], name="R")


def test_an_extension_equals_the_system_with_its_equations():
    ex = fd.examples.paper_example()
    ext = ex.extended
    same = fd.ControlAffineSystem(ext.x, ext.f, ext.g, ext.u, params=ext.params, name="by hand")
    assert ext == same and hash(ext) == hash(same)


def test_compensators_are_equal_by_their_equations():
    def comp(name):
        return fd.DynamicCompensator([w], [mu], [[1]], [w], [[0]], [mu], name=name)
    assert comp("a") == comp("b") and hash(comp("a")) == hash(comp("b"))


def test_laws_are_equal_by_gain_parameters_and_the_same_linearization():
    ex = fd.examples.paper_example()
    lin, K = ex.linearization, ex.controller.K
    assert lin.controller(K) == lin.controller(K) and hash(lin.controller(K)) == hash(lin.controller(K))
    assert lin.controller(K) != lin.controller(2 * K)
    assert fd.LinearLaw(K, lin) == fd.LinearLaw(np.array(K), lin)
    other = fd.examples.paper_example().linearization
    assert (other is lin) == (fd.LinearLaw(K, other) == fd.LinearLaw(K, lin))


def test_linearizations_maps_and_schemes_are_equal_only_to_themselves():
    P = _pendulum("P")
    first = fd.linearize_by_outputs(P, [x1])
    again = fd.Linearization(P, first.outputs, first.relative_degrees, first.phi, first.decoupling_matrix,
                             first.alpha, first.beta)
    assert again != first and again == again and hash(again) != hash(first)
    R1, R2 = fd.AffineMap(0, 1, "forward"), fd.AffineMap(0, 1, "forward")
    assert R1 != R2 and R1 == R1 and fd.forward_euler_map() != fd.forward_euler_map()
    s1, s2 = (fd.fl_discretization(first, R1, h) for _ in range(2))
    assert s1 != s2 and s1 == s1
    e1, e2 = fd.euler_discretization(P, h), fd.euler_discretization(P, h)
    assert e1 != e2 and e1 == e1


def test_records_are_equal_by_their_compared_fields():
    v1 = fd.static_fl_test(fd.examples.paper_example().system)
    v2 = fd.static_fl_test(fd.examples.paper_example().system)
    assert v1.steps == v2.steps and v1.witness == v2.witness and v1 == v2
    assert fd.Step("flatness", 1, 2) != fd.Step("flatness", 1, 3)


def test_examples_are_equal_only_to_themselves():
    P = _pendulum("P")
    a, c = (fd.examples.make_example(P, [x1], [0.1, 0.0], params={b: 1.0}, poles=[-2, -2]) for _ in range(2))
    assert a != c and a == a and a.system == c.system

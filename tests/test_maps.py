"""Discretization maps: the axioms, symmetry and the lift through Φ."""

import pytest
import sympy as sp
from hypothesis import given, settings

import fldisc as fd
from fldisc.errors import InvalidInputError, NotADiscretizationMapError
from strategies import conjugated_brunovsky

MAPS = {
    "forward": fd.forward_euler_map,
    "backward": fd.backward_euler_map,
    "midpoint": fd.midpoint_map,
    "theta=0.3": lambda: fd.theta_map(0.3),
}


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("n", [1, 3])
def test_standard_maps_are_discretization_maps(name, n):
    assert fd.discretization_map_test(MAPS[name](), n)


@pytest.mark.parametrize("theta,a,b", [(0, 0, 1), (1, -1, 0), (0.5, -sp.Rational(1, 2), sp.Rational(1, 2)),
                                        (0.3, -sp.Rational(3, 10), sp.Rational(7, 10))])
def test_theta_map_values(theta, a, b):
    x, v = sp.Matrix(sp.symbols("p q")), sp.Matrix(sp.symbols("r s"))
    R1, R2 = fd.theta_map(theta)(x, v)
    assert sp.simplify(R1 - (x + a * v)) == sp.zeros(2, 1)
    assert sp.simplify(R2 - (x + b * v)) == sp.zeros(2, 1)


def test_named_maps_are_theta_maps():
    assert fd.forward_euler_map().theta == 0
    assert fd.backward_euler_map().theta == 1
    assert fd.midpoint_map().theta == sp.Rational(1, 2)


def test_a_map_that_fails_the_second_axiom():
    p, q = sp.symbols("p q")
    R = fd.DiscretizationMap([p], [p + 2 * q], [p], [q], name="(x, x + 2v)")
    verdict = fd.discretization_map_test(R, 1)
    assert not verdict
    assert verdict.witness.kind == "axiom (ii)"
    assert verdict.witness.value == sp.Matrix([[2]])


def test_a_map_that_fails_the_first_axiom():
    p, q = sp.symbols("p q")
    R = fd.DiscretizationMap([p + 1], [p + 1 + q], [p], [q], name="shifted")
    verdict = fd.discretization_map_test(R, 1)
    assert not verdict and verdict.witness.kind == "axiom (i)"


def test_a_nonlinear_map_of_ones_own():
    """R(x, v) = (x, x + v + v²) is a discretization map (the v² term has no first-order part)."""
    p, q = sp.symbols("p q")
    R = fd.DiscretizationMap([p], [p + q + q**2], [p], [q], name="quadratic")
    assert fd.discretization_map_test(R, 1)
    assert not fd.discretization_map_test(R, 2)  # defined on ℝ¹ only


def test_symmetry():
    assert fd.is_symmetric(fd.midpoint_map())
    for name in ("forward", "backward", "theta=0.3"):
        assert not fd.is_symmetric(MAPS[name]())


@pytest.mark.parametrize("theta", [-0.1, 1.5, float("nan"), "half", None])
def test_theta_outside_the_unit_interval(theta):
    with pytest.raises(InvalidInputError, match="θ"):
        fd.theta_map(theta)


@pytest.mark.parametrize("name", MAPS)
def test_lift_on_the_paper_example(paper, name):
    lifted = fd.lift_map(MAPS[name](), paper.linearization)
    assert fd.discretization_map_test(lifted, 5)
    assert bool(fd.is_symmetric(lifted)) == (name == "midpoint")


def test_lift_of_a_bad_map_is_bad(paper):
    """The lift preserves a failing axiom: (z, z + 2v) lifted still fails (ii)."""
    z = sp.symbols("a1:6")
    q = sp.symbols("b1:6")
    Z, Q = sp.Matrix(z), sp.Matrix(q)
    bad = fd.DiscretizationMap(Z, Z + 2 * Q, z, q, name="(z, z + 2v)")
    verdict = fd.discretization_map_test(fd.lift_map(bad, paper.linearization), 5)
    assert not verdict and verdict.witness.kind == "axiom (ii)"


def test_lifted_map_has_no_closed_values(paper):
    with pytest.raises(InvalidInputError, match="Φ⁻¹"):
        fd.lift_map(fd.forward_euler_map(), paper.linearization)([0] * 5, [0] * 5)


def test_induced_scheme_refuses_a_bad_map(paper):
    p, q = sp.symbols("p q")
    bad = fd.DiscretizationMap([p], [p + 2 * q], [p], [q], name="(x, x + 2v)")
    with pytest.raises(NotADiscretizationMapError):
        fd.induced_scheme(paper.extended, bad, 0.1)


@settings(max_examples=8)
@given(conjugated_brunovsky(max_n=3))
def test_lifted_maps_are_discretization_maps_on_random_systems(r):
    lin = fd.linearize_by_outputs(r.system, r.outputs)
    for make in MAPS.values():
        assert fd.discretization_map_test(fd.lift_map(make(), lin), r.system.n)

"""Observed orders of the induced and lifted schemes: local error of one step against a tight
solve_ivp solution with the input held; slope of log error vs log h = order + 1."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings

import fldisc as fd
from fldisc.errors import InvalidInputError
from fldisc.simulation import local_error, observed_order
from strategies import conjugated_brunovsky

h = sp.Symbol("h", positive=True)
ORDERS = {"forward": (fd.forward_euler_map, 1), "backward": (fd.backward_euler_map, 1),
          "midpoint": (fd.midpoint_map, 2), "theta=0.3": (lambda: fd.theta_map(0.3), 1)}
HS = 0.08 * 2.0 ** -np.arange(5)


@pytest.mark.parametrize("name", ORDERS)
@pytest.mark.parametrize("kind", ["induced", "lifted"])
def test_orders_on_the_paper_example(paper, name, kind):
    make, order = ORDERS[name]
    if kind == "induced":
        scheme = fd.induced_scheme(paper.extended, make(), h)
    else:
        scheme = fd.fl_discretization(paper.linearization, make(), h)
    errors = local_error(scheme, paper.x0, [0.3, -0.5], HS)
    assert abs(observed_order(errors, HS) - 1 - order) < 0.15


def test_observed_order_fits_a_slope():
    hs = np.array([0.1, 0.05, 0.025])
    assert observed_order(3 * hs**2, hs) == pytest.approx(2.0)
    with pytest.raises(InvalidInputError):
        observed_order([0.0, 1.0, 2.0], hs)
    with pytest.raises(InvalidInputError):
        observed_order([1.0], [0.1])


@settings(max_examples=5)
@given(conjugated_brunovsky(max_n=3))
def test_orders_on_random_systems(r):
    lin = fd.linearize_by_outputs(r.system, r.outputs)
    x0 = np.full(r.system.n, 0.2)
    mu = np.linspace(0.3, -0.4, r.system.m)
    hs = 0.01 * 2.0 ** -np.arange(4)
    for name, (make, order) in ORDERS.items():
        scheme = fd.fl_discretization(lin, make(), h)
        errors = local_error(scheme, x0, mu, hs)
        # A scheme that happens to be exact on this system (error at round-off) has no order to fit.
        assume(np.min(errors) > 1e-11)
        assert observed_order(errors, hs) - 1 >= order - 0.15, name

"""The DOP853 tableau of fldisc.simulation.dop853: scipy's coefficients, and the order
conditions up to order 4."""

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as scipy_dop

from fldisc.simulation import dop853


def test_the_tableau_is_scipys():
    s = scipy_dop.N_STAGES
    assert dop853.STAGES == s
    assert np.array_equal(dop853.A, np.asarray(scipy_dop.A[:s, :s], dtype=float))
    assert np.array_equal(dop853.B, np.asarray(scipy_dop.B, dtype=float))
    assert np.array_equal(dop853.C, np.asarray(scipy_dop.C[:s], dtype=float))


def test_the_order_conditions_hold():
    A, b, c = dop853.A, dop853.B, dop853.C
    assert np.allclose(A.sum(axis=1), c, atol=1e-14)
    assert np.allclose(np.triu(A), 0.0)
    conditions = [(b.sum(), 1.0), (b @ c, 1 / 2), (b @ c ** 2, 1 / 3), (b @ A @ c, 1 / 6),
                  (b @ c ** 3, 1 / 4), (b @ (c * (A @ c)), 1 / 8), (b @ A @ c ** 2, 1 / 12), (b @ A @ A @ c, 1 / 24)]
    for value, exact in conditions:
        assert abs(value - exact) < 1e-13


def test_the_tableau_is_read_only():
    assert not (dop853.A.flags.writeable or dop853.B.flags.writeable or dop853.C.flags.writeable)

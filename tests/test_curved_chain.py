"""fd.examples.curved_chain(n) for long chains: its default poles keep the closed loop's own
transient small, so that the first simulation at the default step runs to the end."""

import numpy as np
import pytest
from scipy.linalg import expm

import fldisc as fd


def _continuous(ex, poles, dt: float = 0.01):
    """(max |z(t)| over [0, T], z(T)) of the exact closed loop: ζ' = (A + BK)ζ in the linear coordinates
    ζ = (z1, z2 + z1², …), mapped back by z_i = ζ_i − z_(i−1)²."""
    lin = ex.linearization
    n = len(lin.z)
    K = np.asarray(lin.pole_placement(list(poles)), dtype=float).reshape(1, n)
    A = np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    step = expm((A + B @ K) * dt)
    zeta = lin.phi_numeric(ex.x0)
    peak = 0.0
    for _ in range(int(round(ex.T / dt)) + 1):
        z = zeta.copy()
        for i in range(1, n):
            z[i] = zeta[i] - z[i - 1] ** 2
        peak = max(peak, float(np.max(np.abs(z))))
        zeta = step @ zeta
    return peak, z


@pytest.mark.parametrize("n", [4, 14, 20])
def test_default_poles_keep_the_closed_loop_small(n):
    ex = fd.examples.curved_chain(n)
    assert min(ex.poles) >= -1.75 and max(ex.poles) == -1.0 and len(set(ex.poles)) == n
    assert _continuous(ex, ex.poles)[0] < 20


def test_the_former_spread_of_poles_leaves_any_bound_at_n_14():
    ex = fd.examples.curved_chain(14)
    assert _continuous(ex, [-1.0 - 0.25 * i for i in range(14)])[0] > 1e6


def test_first_simulation_of_a_long_chain_runs_at_the_default_step():
    ex = fd.examples.curved_chain(14)
    tr = fd.simulate(ex.scheme("lifted midpoint"), ex.x0, ex.controller, h=ex.h, T=ex.T)
    assert tr.ok
    peak, z_end = _continuous(ex, ex.poles)
    assert np.max(np.abs(tr.x)) < 1.1 * peak      # the discrete loop follows the exact one
    np.testing.assert_allclose(tr.x[-1], z_end, atol=5e-3)   # 9e-4 at h = 0.01

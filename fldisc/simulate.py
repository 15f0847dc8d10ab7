"""Trajectories, reference solutions and errors (paper: Simulation Results).

This module starts with what the order checks need: the local error of one step against a
tight ``scipy.integrate.solve_ivp`` solution with the input held, and the fitted observed order.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from .errors import ConvergenceError, InvalidInputError
from .numeric import compile_matrix
from .systems import ControlAffineSystem

#: Tolerances of every reference solution (DOP853).
REF_RTOL, REF_ATOL = 1e-13, 1e-15


@lru_cache(maxsize=64)
def _rhs(system: ControlAffineSystem):
    return compile_matrix(system.rhs, system.x, system.u, system.params)


def exact_step(system: ControlAffineSystem, x0, u, h: float, params=()) -> np.ndarray:
    """x(h) for dx/dt = f(x) + g(x)u with u held constant and x(0) = x0 (DOP853, tight tolerances)."""
    rhs = _rhs(system)
    u = np.asarray(u, float)
    sol = solve_ivp(lambda t, x: rhs(x, u, params)[:, 0], (0.0, h), np.asarray(x0, float),
                    method="DOP853", rtol=REF_RTOL, atol=REF_ATOL)
    if not sol.success:
        raise ConvergenceError(f"{system.name}: reference solution from {list(x0)} failed: {sol.message}")
    return sol.y[:, -1]


def local_error(dsys, x0, u, hs, params=()) -> np.ndarray:
    """‖x_1 − x(h)‖∞ for each h in ``hs``: one step of ``dsys`` against the exact flow with u held."""
    x0, u = np.asarray(x0, float), np.asarray(u, float)
    return np.array([np.max(np.abs(dsys.step(x0, u, h=h, params=params)
                                   - exact_step(dsys.system, x0, u, h, params))) for h in hs])


def observed_order(errors, hs) -> float:
    """The slope of log(error) against log(h), fitted by least squares.

    For local errors of a method of order p the slope is p + 1; for global errors it is p.
    """
    errors, hs = np.asarray(errors, float), np.asarray(hs, float)
    if errors.shape != hs.shape or errors.size < 2:
        raise InvalidInputError("observed_order: need at least two errors, one per step size")
    if np.any(errors <= 0) or not np.all(np.isfinite(errors)):
        raise InvalidInputError(f"observed_order: errors must be positive and finite, got {errors}")
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])

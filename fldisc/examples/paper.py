"""The paper's Example 1 (``ex_1``) with its compensator and simulation data."""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from ..systems import ControlAffineSystem, DynamicCompensator, extend
from ._base import FACTORY_CACHE, Example, make_example


@lru_cache(maxsize=FACTORY_CACHE)
def paper_example() -> Example:
    """Example 1 of the paper with its compensator u1 = μ1, u2 = w, dw/dt = μ2.

    Plant: dx/dt = (x2 + 2x2x3, x3, 0, 0) + (0, 0, 1, 0)u1 + (2x2x4, x4, 0, 1 + x3)u2.
    Outputs y = (x1 − x2², x4), relative degrees (3, 2). Simulation data of the paper's Section
    "Simulation Results": ξ(0) = ((0.5, 0.2, 0.1, 0.2), 0), h = 10⁻², T = 10 s, and the law
    v = (−10(z1 + z2 + z3), −10(z4 + z5)) with z = Φ(ξ).

    Returns
    -------
    Example
        Built once and remembered (until :func:`fldisc.clear_caches`).

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> ex.linearization.relative_degrees, ex.x0.tolist()
    ((3, 2), [0.5, 0.2, 0.1, 0.2, 0.0])
    >>> ex.linearization.phi.T
    Matrix([[x1 - x2**2, x2, w*x4 + x3, x4, w*x3 + w]])
    """
    x1, x2, x3, x4, w = sp.symbols("x1 x2 x3 x4 w", real=True)
    u1, u2, mu1, mu2 = sp.symbols("u1 u2 mu1 mu2", real=True)
    plant = ControlAffineSystem(
        x=[x1, x2, x3, x4],
        f=[x2 + 2 * x2 * x3, x3, 0, 0],
        g=[[0, 2 * x2 * x4], [0, x4], [1, 0], [0, 1 + x3]],
        u=[u1, u2], name="Example 1")
    comp = DynamicCompensator(w=[w], gamma=[0], delta=[[0, 1]], alpha=[0, w],
                              beta=[[1, 0], [0, 0]], mu=[mu1, mu2], name="one integrator on u2")
    K = [[-10, -10, -10, 0, 0], [0, 0, 0, -10, -10]]
    return make_example(extend(plant, comp), (x1 - x2**2, x4), [0.5, 0.2, 0.1, 0.2, 0.0], gain=K,
                        h=1e-2, T=10.0, name="paper Example 1", reference="jindal2024dynamic",
                        description="the paper's academic example: n = 4, m = 2, one integrator on u2")

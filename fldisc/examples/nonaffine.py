"""A system that is not affine in its input: a rotor lifting a mass, whose thrust grows with the
square of the rotor speed (the standard propeller law; see Mahony, Kumar & Corke 2012)."""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from ..systems_general import NonlinearSystem, input_extension
from ._base import FACTORY_CACHE, Example, make_example


@lru_cache(maxsize=FACTORY_CACHE)
def hovering_rotor(mass: float = 1.0, thrust: float = 1.0, drag: float = 0.5, gravity: float = 9.81) -> Example:
    """Vertical flight of a rotorcraft, in normalized units: altitude q, vertical speed q̇, rotor
    speed Ω > 0 as the input, m q̈ = cΩ² − m g − b q̇ (thrust coefficient c, linear drag b; the
    defaults are the arguments). The input enters through Ω², so the plant is a
    :class:`~fldisc.systems_general.NonlinearSystem`. Its input extension Ω̇ = ν (the rotor's
    angular acceleration, which a motor torque sets) is control affine, and the altitude is a
    linearizing output of relative degree 3 with decoupling 2cΩ/m: the singular set is Ω = 0, a
    stopped rotor. Φ = (q, q̇, cΩ²/m − g − bq̇/m); the branch of Φ⁻¹ through the initial state
    has Ω > 0. The initial state hovers (q̈ = 0) half a unit above the set point q = 0.

    Examples
    --------
    >>> from fldisc.examples.nonaffine import hovering_rotor
    >>> ex = hovering_rotor()
    >>> ex.system.is_affine, ex.linearization.relative_degrees, ex.linearization.singular_set
    (False, (3,), (Omega,))
    """
    q, qd, Om = sp.symbols("q qdot Omega", real=True)
    m, c, b, g = sp.symbols("m c b g", positive=True)
    plant = NonlinearSystem(x=[q, qd], F=[qd, (c * Om**2 - b * qd) / m - g], u=[Om], params=[m, c, b, g],
                            name="hovering rotor")
    nu = sp.Symbol("nu", real=True)
    ext = input_extension(plant, [nu], name="hovering rotor with Ω̇ = ν")
    params = {m: float(mass), c: float(thrust), b: float(drag), g: float(gravity)}
    hover = (float(mass) * float(gravity) / float(thrust)) ** 0.5
    return make_example(ext, (q,), [0.5, 0.0, hover], params=params, name="hovering rotor", h=0.01, T=5.0,
                        poles=[-2.0, -2.5, -3.0], reference="mahony2012multirotor",
                        description="rotorcraft in vertical flight, thrust quadratic in the rotor speed; "
                                    "input extension on the rotor speed")


__all__ = ["Example", "hovering_rotor"]

"""Discretization maps TM ⊃ O → M × M and their lift through a diffeomorphism (paper: the
retraction and discretization map definitions, Proposition ``r_lift``).

A discretization map R = (R¹, R²) satisfies (i) R(x, 0) = (x, x) and (ii) ∂R²/∂v − ∂R¹/∂v = id
at v = 0 (Barbero Liñán & Martín de Diego 2022). On ℝⁿ, with v the fibre coordinate (the velocity;
the book writes it ẋ, keeping v for the new input of a linearizing feedback):

========== ============================ =====================================
map        R(x, v)                      induced scheme of dx/dt = X(x)
========== ============================ =====================================
forward    (x, x + v)                   x⁺ = x + hX(x)
backward   (x − v, x)                   x⁺ = x + hX(x⁺)
midpoint   (x − v/2, x + v/2)           x⁺ = x + hX((x + x⁺)/2)
θ-family   (x − θv, x + (1 − θ)v)       x⁺ = x + hX((1 − θ)x + θx⁺)
========== ============================ =====================================

Every map here is described by its *images* P = (P¹, P²) in a chart ψ: ψ(R^i(x, v)) = P^i(x, v).
For a map given directly, ψ is the identity; for the lift (Φ⁻¹ × Φ⁻¹)∘R_Φ∘TΦ, ψ = Φ and
P^i(x, v) = R_Φ^i(Φ(x), DΦ(x)v). Because ψ is a local diffeomorphism, the axioms and symmetry can
be decided on the images without ever writing Φ⁻¹.
"""

from .axioms import discretization_map_test, is_symmetric, require_discretization_map
from .base import (
                   AffineMap,
                   DiscretizationMap,
                   backward_euler_map,
                   forward_euler_map,
                   midpoint_map,
                   theta_map,
)
from .lift import LiftedMap, lift_map

__all__ = ["AffineMap", "DiscretizationMap", "LiftedMap", "backward_euler_map", "forward_euler_map",
           "discretization_map_test", "is_symmetric", "lift_map", "midpoint_map", "require_discretization_map",
           "theta_map"]

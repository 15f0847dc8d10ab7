"""What the lifted schemes beyond the θ-family share: the velocity a control μ induces in the
linear coordinates, written through the decoupling matrix.

For a linearization (Φ, α̃, β̃) of dξ/dt = F(ξ) + G(ξ)μ with Brunovsky pair (A, B),

    V(ξ, μ) := DΦ(ξ)(F(ξ) + G(ξ)μ) = AΦ(ξ) + B v̄(ξ, μ),    v̄(ξ, μ) = Γ(ξ)μ + b(ξ),

where Γ = BᵀDΦ G is the decoupling matrix and b = BᵀDΦ F the top derivatives (L_F^{r_j} y_j):
the rows of V that are not the end of a chain are the next coordinate of the chain, the others
are the top derivatives of the outputs. v̄(ξ, μ) is "the new input v that μ is at ξ": the
linearizing feedback μ = α̃(ξ) + β̃(ξ)v inverted, v = v̄(ξ, μ).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from ..errors import InvalidInputError
from ..numeric import compile_matrix
from ..systems import ControlAffineSystem


class CompiledLinearForm:
    """For a scheme whose ``linear_form`` is a pair of matrices symbolic in the step h alone (the
    lifted exact and two-step schemes): the pair compiled once, evaluated at a numeric step."""

    @cached_property
    def _linear_fun(self):
        A, B = self.linear_form
        return compile_matrix(A, (self.h,)), compile_matrix(B, (self.h,))

    def _linear_matrices(self, h) -> tuple[np.ndarray, np.ndarray]:
        hv = (self.step_size(h),)
        fa, fb = self._linear_fun
        return fa(hv), fb(hv)


def require_lifting(system, lin, owner: str):
    """(system, lin) checked: a ControlAffineSystem and a Linearization of it."""
    from ..linearization import Linearization

    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"{owner}: expected a ControlAffineSystem, got {type(system).__name__}")
    if not isinstance(lin, Linearization):
        raise InvalidInputError(f"{owner}: expected a Linearization as the second argument, got "
                                f"{type(lin).__name__}")
    if lin.system != system:
        raise InvalidInputError(f"{owner}: the linearization is of {lin.system.name}, not of {system.name}")
    return system, lin


def velocity(lin) -> sp.Matrix:
    """V(ξ, μ) = DΦ(ξ)(F(ξ) + G(ξ)μ) in the symbols of the system."""
    return sp.Matrix(lin.jacobian) * sp.Matrix(lin.system.rhs)


def top_drift(lin) -> sp.Matrix:
    """b(ξ) = BᵀDΦ(ξ)F(ξ), the top derivatives (L_F^{r_j} y_j)_j of the linearizing outputs."""
    B = sp.Matrix(lin.B)
    return (B.T * sp.Matrix(lin.jacobian) * sp.Matrix(lin.system.f)).applyfunc(sp.cancel)


def identity_check(lin):
    """(holds, residual) of V(ξ, μ) − (AΦ + B(Γμ + b)) ≡ 0, symbolically, for a free μ."""
    from .._sym import residual_is_zero

    mu = sp.Matrix(lin.system.u)
    rhs = sp.Matrix(lin.A) * sp.Matrix(lin.phi) + sp.Matrix(lin.B) * (sp.Matrix(lin.decoupling_matrix) * mu
                                                                      + top_drift(lin))
    return residual_is_zero(velocity(lin) - rhs)


class ChainInput:
    """Γ(ξ) and b(ξ) compiled (numeric side of v̄(ξ, μ) = Γ(ξ)μ + b(ξ))."""

    def __init__(self, lin):
        s = lin.system
        self.gamma = compile_matrix(lin.decoupling_matrix, s.x, s.params)
        self.drift = compile_matrix(top_drift(lin), s.x, s.params)

    def psi(self, xi, mu, pv) -> np.ndarray:
        """v̄(ξ, μ) = Γ(ξ)μ + b(ξ)."""
        return self.gamma(xi, pv) @ np.asarray(mu, float) + self.drift(xi, pv)[:, 0]


def subs_vector(expr, old, new) -> sp.Matrix:
    """``expr`` with the symbols ``old`` replaced by ``new`` (simultaneously)."""
    return sp.Matrix(expr).subs(dict(zip(old, new)), simultaneous=True)

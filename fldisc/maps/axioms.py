"""The two axioms of a discretization map, and symmetry, decided on the images in the chart."""

from __future__ import annotations

import sympy as sp

from .._sym import as_count, fresh_column, residual_is_zero
from ..errors import DimensionError, NotADiscretizationMapError
from ..verdict import Verdict, Witness
from .base import DiscretizationMap, require_map
from .lift import LiftedMap


def _fibre_jacobian(P: sp.Matrix, v: sp.Matrix, zero: dict) -> sp.Matrix:
    return P.jacobian(v).subs(zero)


def discretization_map_test(R: DiscretizationMap, n: int) -> Verdict:
    """Both axioms of a discretization map on ℝⁿ, decided symbolically on the images in the
    chart ψ: (i) P^i(x, 0) = ψ(x) for i = 1, 2; (ii) Dψ(x)⁻¹(∂_ẋ P² − ∂_ẋ P¹)(x, 0) = I.

    The witness of a failure is a :class:`~fldisc.verdict.Witness` of kind "axiom (i)" or
    "axiom (ii)", its ``value`` the residual that is not zero.

    Parameters
    ----------
    R : DiscretizationMap
    n : int
        The dimension, ≥ 1. A map with a fixed other dimension fails (witness of kind
        "dimension", ``dim`` = n).

    Returns
    -------
    Verdict
        ``steps`` holds (name, simplified residual) pairs for the axioms checked.

    Raises
    ------
    InvalidInputError
        When R is not a DiscretizationMap or n is not an integer ≥ 1.

    See Also
    --------
    fldisc.is_symmetric : Whether a discretization map is symmetric.
    fldisc.lift_map : The lift of a discretization map through Φ.
    fldisc.AffineMap : The family of maps R(x, v) = (x + a v, x + b v).
    fldisc.Verdict : The answer, with its Step records and Witness.

    Examples
    --------
    >>> import fldisc as fd
    >>> bool(fd.discretization_map_test(fd.midpoint_map(), 3))
    True
    >>> v = fd.discretization_map_test(fd.AffineMap(0, 2, "x + 2v"), 1)
    >>> bool(v), v.witness.kind, v.witness.value
    (False, 'axiom (ii)', Matrix([[2]]))
    """
    require_map(R, "discretization_map_test")
    n = as_count(n, "the dimension n", "discretization_map_test")
    try:
        R.check_dim(n)
    except DimensionError as exc:
        return Verdict(False, str(exc), witness=Witness("discretization map", "dimension", dim=n))
    x, v = fresh_column("x", n), fresh_column("dx", n)
    if isinstance(R, LiftedMap):
        x = sp.Matrix(R.linearization.system.x)
        v = fresh_column("dx", n, R.linearization.system.symbol_names)
    zero = {vi: 0 for vi in v}
    P1, P2 = R.images(x, v)
    psi = R.chart(x)
    steps = []
    for i, P in ((1, P1), (2, P2)):
        ok, res = residual_is_zero(P.subs(zero) - psi)
        steps.append((f"axiom (i), R^{i}(x, 0) − x under ψ", res))
        if not ok:
            return Verdict(False, f"{R.name}: axiom (i) fails, R^{i}(x, 0) ≠ x", witness=Witness("discretization map", "axiom (i)", value=res),
                           steps=tuple(steps))
    D = _fibre_jacobian(P2, v, zero) - _fibre_jacobian(P1, v, zero)
    Dpsi = psi.jacobian(x)
    ok, res = residual_is_zero(D - Dpsi)
    steps.append(("axiom (ii), (∂_ẋ P² − ∂_ẋ P¹) − Dψ at ẋ = 0", res))
    if not ok:
        return Verdict(False, f"{R.name}: axiom (ii) fails, T R² − T R¹ ≠ id at the zero section",
                       witness=Witness("discretization map", "axiom (ii)", value=(Dpsi.inv() * D).applyfunc(sp.simplify)),
                       steps=tuple(steps))
    return Verdict(True, f"{R.name}: both axioms hold on ℝ^{n} (symbolic)", steps=tuple(steps))


def require_discretization_map(R: DiscretizationMap, n: int) -> None:
    """Raise NotADiscretizationMapError naming the map and the failing axiom.

    Parameters
    ----------
    R : DiscretizationMap
    n : int
        The dimension.

    Returns
    -------
    None
        When both axioms hold (see :func:`discretization_map_test`).

    Raises
    ------
    NotADiscretizationMapError
        When an axiom fails on ℝⁿ (or R is defined on another dimension).
    InvalidInputError
        When R is not a DiscretizationMap or n is not an integer ≥ 1.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.maps import require_discretization_map
    >>> require_discretization_map(fd.midpoint_map(), 2)
    >>> require_discretization_map(fd.AffineMap(0, 2, "x + 2v"), 1)
    Traceback (most recent call last):
    ...
    fldisc.errors.NotADiscretizationMapError: x + 2v: axiom (ii) fails, T R² − T R¹ ≠ id at the zero section
    """
    verdict = discretization_map_test(R, n)
    if not verdict:
        raise NotADiscretizationMapError(verdict.reason)


def is_symmetric(R: DiscretizationMap, n: int | None = None) -> Verdict:
    """Whether R(x, −v) = (R²(x, v), R¹(x, v)), decided on the images (symbolic).

    Parameters
    ----------
    R : DiscretizationMap
    n : int, optional
        The dimension (default: the map's own, else 2; an :class:`AffineMap` is symmetric on
        every ℝⁿ iff it is on ℝ²).

    Returns
    -------
    Verdict
        On failure the witness is the residual (R(x, −v) − (R², R¹)) stacked in one column.

    Raises
    ------
    InvalidInputError
        When R is not a DiscretizationMap or n is not an integer ≥ 1.
    DimensionError
        When R is defined on another dimension than n.

    See Also
    --------
    fldisc.discretization_map_test : The axioms of a discretization map.
    fldisc.lift_map : The lift of a discretization map through Φ.

    Examples
    --------
    >>> import fldisc as fd
    >>> bool(fd.is_symmetric(fd.midpoint_map())), bool(fd.is_symmetric(fd.forward_euler_map()))
    (True, False)
    """
    require_map(R, "is_symmetric")
    n = as_count(R.dim or 2 if n is None else n, "the dimension n", "is_symmetric")
    x, v = fresh_column("x", n), fresh_column("dx", n)
    if isinstance(R, LiftedMap):
        x = sp.Matrix(R.linearization.system.x)
        v = fresh_column("dx", n, R.linearization.system.symbol_names)
    P1, P2 = R.images(x, v)
    M1, M2 = R.images(x, -v)
    ok, res = residual_is_zero(sp.Matrix.vstack(M1 - P2, M2 - P1))
    if ok:
        return Verdict(True, f"{R.name}: R(x, −v) = (R²(x, v), R¹(x, v)) (symbolic)")
    return Verdict(False, f"{R.name} is not symmetric", witness=res)

"""Discretization maps given by expressions, and the θ-family (forward, backward, midpoint)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import sympy as sp

from .._frozen import Frozen
from ..errors import DimensionError, InvalidInputError


def require_map(R, owner: str) -> "DiscretizationMap":
    """``R`` itself when it is a :class:`DiscretizationMap`.

    Parameters
    ----------
    R : object
        What a caller was given as a discretization map.
    owner : str
        The caller's name, for the message.

    Returns
    -------
    DiscretizationMap
        ``R``.

    Raises
    ------
    InvalidInputError
        When ``R`` is not a DiscretizationMap.

    Examples
    --------
    >>> from fldisc.maps.base import forward_euler_map, require_map
    >>> R = forward_euler_map()
    >>> require_map(R, "mine") is R
    True
    >>> require_map("forward", "mine")
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: mine: expected a DiscretizationMap (e.g. fd.forward_euler_map()), got str 'forward'
    """
    if not isinstance(R, DiscretizationMap):
        raise InvalidInputError(f"{owner}: expected a DiscretizationMap (e.g. fd.forward_euler_map()), "
                                f"got {type(R).__name__} {R!r:.60}")
    return R


class DiscretizationMap(Frozen):
    """A map R(x, v) = (R¹(x, v), R²(x, v)) given by sympy expressions.

    Subclasses describe the families above (:class:`AffineMap`) and lifts (:class:`LiftedMap`).
    The generic class holds explicit expressions ``R1``, ``R2`` in base-point symbols ``x`` and
    fibre symbols ``v`` (fixed dimension n), e.g. for a map of one's own. Its chart ψ is the
    identity.

    Parameters
    ----------
    R1, R2 : sympy Matrix or list
        Columns of n expressions in ``x`` and ``v``.
    x, v : sequence of sympy Symbol
        The base-point and fibre symbols, n each.
    name : str, optional
        Used in messages (default ``"R"``).

    Attributes
    ----------
    R1, R2 : sympy ImmutableMatrix
    dim : int or None
        The dimension n the map is defined on (None: any, for :class:`AffineMap`).
    name : str

    Raises
    ------
    DimensionError
        When x and v have different lengths or R¹, R² are not columns of length n.

    See Also
    --------
    fldisc.AffineMap : The forward, backward, midpoint and θ maps.
    fldisc.lift_map : The lift of a map through Φ.
    fldisc.discretization_map_test : The axioms of a discretization map.

    Notes
    -----
    Equality is identity: a discretization map (and every subclass: AffineMap, LiftedMap) is a
    construction that schemes record and reuse, and two built separately are different objects
    even from equal inputs.

    Examples
    --------
    A map of one's own, a discretization map that is not symmetric:

    >>> import sympy as sp, fldisc as fd
    >>> a, b = sp.symbols("a b")
    >>> R = fd.DiscretizationMap([a - b / 2], [a + b / 2 + b**2], [a], [b], name="curved midpoint")
    >>> bool(fd.discretization_map_test(R, 1)), bool(fd.is_symmetric(R))
    (True, False)
    """

    name = "discretization map"
    dim: int | None = None

    def __init__(self, R1, R2, x: Sequence[sp.Symbol], v: Sequence[sp.Symbol], name: str = "R"):
        self.name = name
        self._x, self._v = tuple(x), tuple(v)
        n = len(self._x)
        if len(self._v) != n:
            raise DimensionError(f"{name}: base point has {n} symbols, fibre {len(self._v)}")
        self.R1, self.R2 = sp.ImmutableMatrix(R1), sp.ImmutableMatrix(R2)
        if self.R1.shape != (n, 1) or self.R2.shape != (n, 1):
            raise DimensionError(f"{name}: R¹ and R² must be columns of length {n}")
        self.dim = n
        self._freeze()

    def check_dim(self, n: int) -> None:
        """Nothing when the map can act on ℝ^n, else DimensionError.

        Parameters
        ----------
        n : int
            The dimension asked for.

        Raises
        ------
        DimensionError
            When the map is defined on another ℝ^dim.

        Examples
        --------
        >>> import fldisc as fd
        >>> fd.midpoint_map().check_dim(3)
        """
        if self.dim is not None and self.dim != n:
            raise DimensionError(f"{self.name} is defined on ℝ^{self.dim}, not on ℝ^{n}")

    def chart(self, x: sp.Matrix) -> sp.Matrix:
        """ψ(x): the chart in which :meth:`images` are written (identity here).

        Parameters
        ----------
        x : sympy Matrix or list
            A column of symbols or expressions.

        Returns
        -------
        sympy Matrix
            ψ(x); here x itself.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> fd.forward_euler_map().chart([sp.Symbol("y")])
        Matrix([[y]])
        """
        return sp.Matrix(x)

    def images(self, x: sp.Matrix, v: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
        """(ψ(R¹(x, v)), ψ(R²(x, v))) for symbol (or expression) columns x and v.

        Parameters
        ----------
        x, v : sympy Matrix
            Base point and fibre vector, columns of length n.

        Returns
        -------
        P1, P2 : sympy Matrix
            The images in the chart ψ (for this class: R¹ and R² with x and v substituted).

        Raises
        ------
        DimensionError
            When the map is defined on another dimension.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> a, b, y, w = sp.symbols("a b y w")
        >>> R = fd.DiscretizationMap([a], [a + b], [a], [b])
        >>> R.images(sp.Matrix([y]), sp.Matrix([2 * w]))
        (Matrix([[y]]), Matrix([[2*w + y]]))
        """
        self.check_dim(len(x))
        sub = dict(zip(self._x + self._v, list(x) + list(v)))
        return sp.Matrix(self.R1).subs(sub, simultaneous=True), sp.Matrix(self.R2).subs(sub, simultaneous=True)

    def __call__(self, x, v) -> tuple[sp.Matrix, sp.Matrix]:
        """R(x, v), symbolically (maps given in the identity chart).

        Parameters
        ----------
        x, v : sympy Matrix or list
            Base point and fibre vector.

        Returns
        -------
        R1, R2 : sympy Matrix

        Raises
        ------
        DimensionError
            When the lengths do not fit the map.
        InvalidInputError
            For a :class:`LiftedMap`, whose values need Φ⁻¹.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x, v = sp.symbols("x v")
        >>> fd.midpoint_map()([x], [v])
        (Matrix([[-v/2 + x]]), Matrix([[v/2 + x]]))
        """
        return self.images(sp.Matrix(x), sp.Matrix(v))

    def __repr__(self) -> str:
        return f"DiscretizationMap({self.name})"


class AffineMap(DiscretizationMap):
    """R(x, v) = (x + a·v, x + b·v) with scalars a, b; a discretization map iff b − a = 1.

    The θ-family is a = −θ, b = 1 − θ. Its induced scheme of dx/dt = X collocates X at
    (1 − θ)x_k + θx_{k+1}, and that of the linear system dz/dt = Az + Bv is linear:
    z⁺ = A_h z + B_h v with A_h = (I − θhA)⁻¹(I + (1 − θ)hA), B_h = (I − θhA)⁻¹hB.

    Defined on every ℝⁿ (``dim`` is None). The constructor does not check the axiom b − a = 1:
    :func:`discretization_map_test` does, and every scheme builder calls it.

    Parameters
    ----------
    a, b : number
        The coefficients (made exact with ``sympy.nsimplify``).
    name : str

    Attributes
    ----------
    a, b : sympy Rational or number
    theta : sympy number
        θ = −a.
    name : str

    See Also
    --------
    fldisc.forward_euler_map : The forward Euler discretization map.
    fldisc.backward_euler_map : The backward Euler discretization map.
    fldisc.midpoint_map : The midpoint discretization map.
    fldisc.theta_map : The θ-method discretization map.
    fldisc.discretization_map_test : The axioms of a discretization map.

    Examples
    --------
    >>> import fldisc as fd
    >>> R = fd.AffineMap(-0.5, 0.5, "my midpoint")
    >>> R.a, R.b, R.theta
    (-1/2, 1/2, 1/2)
    >>> bool(fd.discretization_map_test(fd.AffineMap(0, 2, "x + 2v"), 1))
    False
    """

    def __init__(self, a, b, name: str):
        self.a, self.b = sp.nsimplify(a), sp.nsimplify(b)
        self.name = name
        self.dim = None
        self._freeze()

    @property
    def theta(self) -> sp.Expr:
        """θ = −a: where the induced scheme evaluates the vector field."""
        return -self.a

    def images(self, x, v):
        """(x + a·v, x + b·v): the images in the identity chart.

        Parameters
        ----------
        x, v : sympy Matrix or list
            Base point and fibre vector of the same length (any n).

        Returns
        -------
        P1, P2 : sympy Matrix

        Raises
        ------
        DimensionError
            When x and v have different lengths.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x, v = sp.symbols("x v")
        >>> fd.theta_map(0.25).images([x], [v])
        (Matrix([[-v/4 + x]]), Matrix([[3*v/4 + x]]))
        """
        x, v = sp.Matrix(x), sp.Matrix(v)
        if x.shape != v.shape:
            raise DimensionError(f"{self.name}: x and v of different lengths")
        return x + self.a * v, x + self.b * v

    def __repr__(self) -> str:
        return f"AffineMap({self.name}: (x + ({self.a})v, x + ({self.b})v))"


def forward_euler_map() -> AffineMap:
    """R(x, v) = (x, x + v): induces the explicit Euler scheme.

    Returns
    -------
    AffineMap
        a = 0, b = 1 (θ = 0).

    See Also
    --------
    fldisc.backward_euler_map : The backward Euler discretization map.
    fldisc.midpoint_map : The midpoint discretization map.
    fldisc.theta_map : The θ-method discretization map.
    fldisc.lift_map : The lift of a discretization map through Φ.
    fldisc.discretization_map_test : The axioms of a discretization map.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x, v = sp.symbols("x v")
    >>> fd.forward_euler_map()([x], [v])
    (Matrix([[x]]), Matrix([[v + x]]))
    """
    return AffineMap(0, 1, "forward Euler map")


def backward_euler_map() -> AffineMap:
    """R(x, v) = (x − v, x): induces the implicit Euler scheme.

    Returns
    -------
    AffineMap
        a = −1, b = 0 (θ = 1).

    See Also
    --------
    fldisc.forward_euler_map : The forward Euler discretization map.
    fldisc.midpoint_map : The midpoint discretization map.
    fldisc.theta_map : The θ-method discretization map.
    fldisc.lift_map : The lift of a discretization map through Φ.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x, v = sp.symbols("x v")
    >>> fd.backward_euler_map()([x], [v])
    (Matrix([[-v + x]]), Matrix([[x]]))
    """
    return AffineMap(-1, 0, "backward Euler map")


def midpoint_map() -> AffineMap:
    """R(x, v) = (x − v/2, x + v/2): induces the implicit midpoint rule (symmetric).

    Returns
    -------
    AffineMap
        a = −1/2, b = 1/2 (θ = 1/2).

    See Also
    --------
    fldisc.forward_euler_map : The forward Euler discretization map.
    fldisc.backward_euler_map : The backward Euler discretization map.
    fldisc.theta_map : The θ-method discretization map.
    fldisc.lift_map : The lift of a discretization map through Φ.

    Examples
    --------
    >>> import fldisc as fd
    >>> R = fd.midpoint_map()
    >>> R.theta, bool(fd.is_symmetric(R))
    (1/2, True)
    """
    return AffineMap(sp.Rational(-1, 2), sp.Rational(1, 2), "midpoint map")


def theta_map(theta) -> AffineMap:
    """R(x, v) = (x − θv, x + (1 − θ)v), θ ∈ [0, 1].

    Parameters
    ----------
    theta : int, float or sympy Rational
        θ ∈ [0, 1] (made exact with ``sympy.nsimplify``): 0 is the forward map, 1 the backward,
        1/2 the midpoint.

    Returns
    -------
    AffineMap
        a = −θ, b = 1 − θ.

    Raises
    ------
    InvalidInputError
        When θ is not a number or lies outside [0, 1].

    See Also
    --------
    fldisc.forward_euler_map : The forward Euler discretization map.
    fldisc.backward_euler_map : The backward Euler discretization map.
    fldisc.midpoint_map : The midpoint discretization map.
    fldisc.lift_map : The lift of a discretization map through Φ.

    Examples
    --------
    >>> import fldisc as fd
    >>> fd.theta_map(0.25).theta
    1/4
    >>> fd.theta_map(2)
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: theta_map: θ = 2 is outside [0, 1]
    """
    if isinstance(theta, bool) or not isinstance(theta, (int, float, sp.Rational, sp.Float)):
        raise InvalidInputError(f"theta_map: θ must be a number in [0, 1], got {theta!r}")
    if not math.isfinite(float(theta)) or not (0 <= float(theta) <= 1):
        raise InvalidInputError(f"theta_map: θ = {theta} is outside [0, 1]")
    t = sp.nsimplify(theta)
    return AffineMap(-t, 1 - t, f"θ-map (θ = {t})")

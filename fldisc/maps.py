"""Discretization maps TM ⊃ O → M × M and their lift through a diffeomorphism (paper: the
retraction and discretization map definitions, Proposition ``r_lift``).

A discretization map R = (R¹, R²) satisfies (i) R(x, 0) = (x, x) and (ii) ∂R²/∂v − ∂R¹/∂v = id
at v = 0 (Barbero Liñán & Martín de Diego 2022). On ℝⁿ, with v the fibre coordinate:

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

from __future__ import annotations

import math
from collections.abc import Sequence

import sympy as sp

from ._frozen import Frozen
from ._sym import as_count, fresh_symbols, residual_is_zero
from .errors import DimensionError, InvalidInputError, NotADiscretizationMapError
from .verdict import Verdict


def _vec(prefix: str, n: int, taken=frozenset()) -> sp.Matrix:
    return sp.Matrix(fresh_symbols(prefix, n, set(taken), real=True))


def _require_map(R, owner: str) -> "DiscretizationMap":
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

    Examples
    --------
    A map of one's own, a discretization map that is not symmetric:

    >>> import sympy as sp, fldisc as fd
    >>> a, b = sp.symbols("a b")
    >>> R = fd.DiscretizationMap([a - b / 2], [a + b / 2 + b**2], [a], [b], name="curved midpoint")
    >>> bool(fd.is_discretization_map(R, 1)), bool(fd.is_symmetric(R))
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

    def _check_dim(self, n: int) -> None:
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
        self._check_dim(len(x))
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
    :func:`is_discretization_map` does, and every scheme builder calls it.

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

    Examples
    --------
    >>> import fldisc as fd
    >>> R = fd.AffineMap(-0.5, 0.5, "my midpoint")
    >>> R.a, R.b, R.theta
    (-1/2, 1/2, 1/2)
    >>> bool(fd.is_discretization_map(fd.AffineMap(0, 2, "x + 2v"), 1))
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


class LiftedMap(DiscretizationMap):
    """(Φ⁻¹ × Φ⁻¹) ∘ R_Φ ∘ TΦ for a map R_Φ on the linear side and Φ = ``lin.phi`` (paper:
    ``dis_nonlin``). Written through its images in the chart Φ:
    Φ(R^i(ξ, v)) = R_Φ^i(Φ(ξ), DΦ(ξ)v).

    Built by :func:`lift_map`. Its values themselves need Φ⁻¹, so calling it raises; use
    :meth:`images` or a scheme's numeric step.

    Parameters
    ----------
    inner : DiscretizationMap
        R_Φ, the map on the linear coordinates.
    lin : Linearization
        Gives Φ and DΦ.

    Attributes
    ----------
    inner : DiscretizationMap
    linearization : Linearization
    dim : int
        n, the number of states of ``lin.system``.
    name : str

    Raises
    ------
    InvalidInputError
        When ``inner`` is not a DiscretizationMap or ``lin`` not a Linearization.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> RM = fd.lift_map(fd.forward_euler_map(), ex.linearization)
    >>> RM.dim, bool(fd.is_discretization_map(RM, 5))
    (5, True)
    """

    def __init__(self, inner: DiscretizationMap, lin):
        from .linearization import Linearization

        _require_map(inner, "lift_map")
        if not isinstance(lin, Linearization):
            raise InvalidInputError(f"lift_map: expected a Linearization as the second argument, got "
                                    f"{type(lin).__name__}")
        self.inner = inner
        self.linearization = lin
        self.name = f"lift of the {inner.name} through Φ"
        self.dim = lin.system.n
        self._xi = sp.Matrix(lin.system.x)
        self._freeze()

    def _on(self, x: sp.Matrix, expr: sp.Matrix) -> sp.Matrix:
        return sp.Matrix(expr).subs(dict(zip(self._xi, x)), simultaneous=True)

    def chart(self, x):
        """ψ(x) = Φ(x): the images of a lift are written in the chart Φ.

        Parameters
        ----------
        x : sympy Matrix or list
            A column of n symbols or expressions substituted for the states.

        Returns
        -------
        sympy Matrix
            Φ(x).

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> RM = fd.lift_map(fd.forward_euler_map(), ex.linearization)
        >>> RM.chart(ex.extended.x).T
        Matrix([[x1 - x2**2, x2, w*x4 + x3, x4, w*x3 + w]])
        """
        return self._on(sp.Matrix(x), self.linearization.phi)

    def images(self, x, v):
        """(R_Φ¹(Φ(x), DΦ(x)v), R_Φ²(Φ(x), DΦ(x)v)): the values of the lift under Φ.

        Parameters
        ----------
        x, v : sympy Matrix or list
            Base point and fibre vector, columns of length n.

        Returns
        -------
        P1, P2 : sympy Matrix

        Raises
        ------
        DimensionError
            When x does not have n entries.

        Examples
        --------
        On the first two coordinates of Example 1, Φ = (x1 − x2², x2), DΦv = (v1 − 2x2v2, v2):

        >>> import sympy as sp, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> RM = fd.lift_map(fd.forward_euler_map(), ex.linearization)
        >>> v = sp.Matrix(sp.symbols("v1:6"))
        >>> P1, P2 = RM.images(ex.extended.x, v)
        >>> P2[:2, 0].T
        Matrix([[v1 - 2*v2*x2 + x1 - x2**2, v2 + x2]])
        """
        x, v = sp.Matrix(x), sp.Matrix(v)
        self._check_dim(len(x))
        z = self.chart(x)
        return self.inner.images(z, self._on(x, self.linearization.jacobian) * v)

    def __call__(self, x, v):
        """Always raises: the values of the lift need Φ⁻¹ (use :meth:`images`).

        Parameters
        ----------
        x, v : object
            Ignored.

        Raises
        ------
        InvalidInputError
            Always.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fd.lift_map(fd.forward_euler_map(), ex.linearization)(ex.x0, ex.x0)
        Traceback (most recent call last):
        ...
        fldisc.errors.InvalidInputError: lift of the forward Euler map through Φ: its values need Φ⁻¹; ...
        """
        raise InvalidInputError(f"{self.name}: its values need Φ⁻¹; use .images() (the values "
                                f"under Φ) or a scheme's numeric step")

    def __repr__(self) -> str:
        return f"LiftedMap({self.inner.name})"


def lift_map(R: DiscretizationMap, lin) -> LiftedMap:
    """The lift (Φ⁻¹ × Φ⁻¹) ∘ R ∘ TΦ of a map R on the linear coordinates (paper: ``r_lift``).

    By Proposition ``r_lift`` the lift of a discretization map through a diffeomorphism is a
    discretization map; :func:`is_discretization_map` confirms it symbolically.

    Parameters
    ----------
    R : DiscretizationMap
        The map on the linear side.
    lin : Linearization
        Gives Φ.

    Returns
    -------
    LiftedMap

    Raises
    ------
    InvalidInputError
        When R is not a DiscretizationMap or ``lin`` not a Linearization.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> RM = fd.lift_map(fd.midpoint_map(), ex.linearization)
    >>> RM, bool(fd.is_discretization_map(RM, 5))
    (LiftedMap(midpoint map), True)
    """
    return LiftedMap(R, lin)


def _fibre_jacobian(P: sp.Matrix, v: sp.Matrix, zero: dict) -> sp.Matrix:
    return P.jacobian(v).subs(zero)


def is_discretization_map(R: DiscretizationMap, n: int) -> Verdict:
    """Both axioms of a discretization map on ℝⁿ, decided symbolically on the images in the
    chart ψ: (i) P^i(x, 0) = ψ(x) for i = 1, 2; (ii) Dψ(x)⁻¹(∂_v P² − ∂_v P¹)(x, 0) = I.

    The witness of a failure is ``("axiom (i)", residual)`` or ``("axiom (ii)", residual)``.

    Parameters
    ----------
    R : DiscretizationMap
    n : int
        The dimension, ≥ 1. A map with a fixed other dimension fails (witness
        ``("dimension", n)``).

    Returns
    -------
    Verdict
        ``steps`` holds the simplified residuals of the axioms checked.

    Raises
    ------
    InvalidInputError
        When R is not a DiscretizationMap or n is not an integer ≥ 1.

    Examples
    --------
    >>> import fldisc as fd
    >>> bool(fd.is_discretization_map(fd.midpoint_map(), 3))
    True
    >>> v = fd.is_discretization_map(fd.AffineMap(0, 2, "x + 2v"), 1)
    >>> bool(v), v.witness
    (False, ('axiom (ii)', Matrix([[2]])))
    """
    _require_map(R, "is_discretization_map")
    n = as_count(n, "the dimension n", "is_discretization_map")
    try:
        R._check_dim(n)
    except DimensionError as exc:
        return Verdict(False, str(exc), witness=("dimension", n))
    x, v = _vec("x", n), _vec("dx", n)
    if isinstance(R, LiftedMap):
        x = sp.Matrix(R.linearization.system.x)
        v = _vec("dx", n, R.linearization.system.symbol_names)
    zero = {vi: 0 for vi in v}
    P1, P2 = R.images(x, v)
    psi = R.chart(x)
    steps = []
    for i, P in ((1, P1), (2, P2)):
        ok, res = residual_is_zero(P.subs(zero) - psi)
        steps.append((f"axiom (i), R^{i}(x, 0) − x under ψ", res))
        if not ok:
            return Verdict(False, f"{R.name}: axiom (i) fails, R^{i}(x, 0) ≠ x", witness=("axiom (i)", res),
                           steps=tuple(steps))
    D = _fibre_jacobian(P2, v, zero) - _fibre_jacobian(P1, v, zero)
    Dpsi = psi.jacobian(x)
    ok, res = residual_is_zero(D - Dpsi)
    steps.append(("axiom (ii), (∂_v P² − ∂_v P¹) − Dψ at v = 0", res))
    if not ok:
        return Verdict(False, f"{R.name}: axiom (ii) fails, T R² − T R¹ ≠ id at the zero section",
                       witness=("axiom (ii)", (Dpsi.inv() * D).applyfunc(sp.simplify)), steps=tuple(steps))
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
        When both axioms hold (see :func:`is_discretization_map`).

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
    verdict = is_discretization_map(R, n)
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

    Examples
    --------
    >>> import fldisc as fd
    >>> bool(fd.is_symmetric(fd.midpoint_map())), bool(fd.is_symmetric(fd.forward_euler_map()))
    (True, False)
    """
    _require_map(R, "is_symmetric")
    n = as_count(R.dim or 2 if n is None else n, "the dimension n", "is_symmetric")
    x, v = _vec("x", n), _vec("dx", n)
    if isinstance(R, LiftedMap):
        x = sp.Matrix(R.linearization.system.x)
        v = _vec("dx", n, R.linearization.system.symbol_names)
    P1, P2 = R.images(x, v)
    M1, M2 = R.images(x, -v)
    ok, res = residual_is_zero(sp.Matrix.vstack(M1 - P2, M2 - P1))
    if ok:
        return Verdict(True, f"{R.name}: R(x, −v) = (R²(x, v), R¹(x, v)) (symbolic)")
    return Verdict(False, f"{R.name} is not symmetric", witness=res)

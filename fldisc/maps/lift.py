"""The lift (Φ⁻¹ × Φ⁻¹) ∘ R ∘ TΦ of a map on the linear coordinates (paper: ``r_lift``)."""

from __future__ import annotations

import sympy as sp

from ..errors import InvalidInputError
from ..linearization import Linearization
from .base import DiscretizationMap, require_map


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

    See Also
    --------
    fldisc.lift_map : Builds it.
    fldisc.fl_discretization : The scheme it induces with the feedback.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> RM = fd.lift_map(fd.forward_euler_map(), ex.linearization)
    >>> RM.dim, bool(fd.discretization_map_test(RM, 5))
    (5, True)
    """

    def __init__(self, inner: DiscretizationMap, lin):
        require_map(inner, "lift_map")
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
        self.check_dim(len(x))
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
    discretization map; :func:`discretization_map_test` confirms it symbolically.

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

    See Also
    --------
    fldisc.discretization_map_test : The axioms of a discretization map.
    fldisc.fl_discretization : The feedback-linearizable scheme of the main theorem.
    fldisc.linearize_by_outputs : The linearization Φ, α, β from linearizing outputs.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> RM = fd.lift_map(fd.midpoint_map(), ex.linearization)
    >>> RM, bool(fd.discretization_map_test(RM, 5))
    (LiftedMap(midpoint map), True)
    """
    return LiftedMap(R, lin)

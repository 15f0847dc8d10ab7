"""Discrete-time control systems and the schemes discretization maps induce (paper:
``first_desc``, ``main_result``, ``uni_dis_eul``, ``ex1_disc_nonlin``, ``ex1_dlin``).

A map R induces the scheme R⁻¹(x_k, x_{k+1}) = h X_{u_k}(τ(R⁻¹(x_k, x_{k+1}))): writing
y = τ(R⁻¹(x_k, x_{k+1})) for the base point, the unknowns (x_{k+1}, y) solve

    P¹(y, hX(y, u_k)) = ψ(x_k),    P²(y, hX(y, u_k)) = ψ(x_{k+1}),

with P the images of R in its chart ψ (see :mod:`fldisc.maps`). When P¹(y, ·) ≡ ψ(y) the base
point is y = x_k and the scheme is explicit (in the chart); when P²(y, ·) ≡ ψ(y) it is y = x_{k+1}.

The scheme of the main theorem is the scheme induced by the lift (Φ⁻¹ × Φ⁻¹)∘R_Φ∘TΦ of an affine
map R_Φ (θ-family): :class:`~fldisc.schemes.FLScheme`, built by :func:`fl_discretization`.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from scipy.signal import cont2discrete

from .._sym import residual_is_zero
from ..errors import InvalidInputError, UndecidedError
from ..linearization.formulas import check_at_points, exact_value
from ..maps import AffineMap, DiscretizationMap, require_discretization_map
from ..maps.base import require_map
from ..systems import ControlAffineSystem
from ._linear_side import subs_vector
from .discrete import DiscreteSystem, check_step, suffixed


def euler_discretization(system: ControlAffineSystem, h) -> DiscreteSystem:
    """x_{k+1} = x_k + h(f(x_k) + g(x_k)u_k) (paper: ``uni_dis_eul``).

    ``h`` is a positive sympy Symbol (kept: ``dt`` stays ``dt``) or a positive number.

    Parameters
    ----------
    system : ControlAffineSystem
    h : sympy Symbol or float
        A symbol declared positive, or a positive number (then a fresh symbol named h, or ``h_``
        when a state is called h, with ``h_value`` = the number).

    Returns
    -------
    DiscreteSystem
        Explicit, with F = x + h(f + gu), entries expanded.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.
    StepSizeError
        When h is not a positive symbol or a positive finite number.
    SymbolClashError
        When the step symbol is also one of the system's symbols.

    See Also
    --------
    fldisc.induced_scheme : The scheme a discretization map induces.
    fldisc.fl_discretization : The feedback-linearizable scheme of the main theorem.
    fldisc.grizzle_test : Feedback linearizability of a discrete-time system (Grizzle).

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> alt, vel, thrust = sp.symbols("h v u", real=True)   # a state named h
    >>> lander = fd.ControlAffineSystem([alt, vel], [vel, -1], [[0], [1]], [thrust])
    >>> euler = fd.euler_discretization(lander, 0.01)
    >>> euler.h, euler.step([100, 0], [1]).tolist()
    (h_, [100.0, 0.0])
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"euler_discretization: expected a ControlAffineSystem, got {type(system).__name__}")
    hs, hv = check_step(h, "euler_discretization", system.symbol_names)
    F = sp.Matrix(system.x) + hs * system.rhs
    return DiscreteSystem(system, hs, F=F.applyfunc(sp.expand), h_value=hv,
                          name=f"Euler scheme of {system.name}")


def identically_zero(mat) -> bool:
    """Whether every entry of ``mat`` is identically zero: False at once when it is not zero at
    a random point (exact for rational entries, by a wide margin at 30 digits otherwise), and
    proved by simplification only when it is zero there.

    Parameters
    ----------
    mat : sympy Matrix

    Returns
    -------
    bool

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.schemes.base import identically_zero
    >>> x = sp.Symbol("x")
    >>> identically_zero(sp.Matrix([sp.sin(x)**2 + sp.cos(x)**2 - 1])), identically_zero(sp.Matrix([x]))
    (True, False)
    """
    mat = sp.Matrix(mat)
    if all(e == 0 for e in mat):
        return True
    syms = sorted(mat.free_symbols, key=str)
    try:
        check = check_at_points(lambda p: ([exact_value(e, p) for e in mat], [0] * len(mat))
                                if all(exact_value(e, p) is not None for e in mat) else None,
                                syms, 1, seed=5, what="a scheme's structure")
    except UndecidedError:
        check = None
    if check is not None and not check.holds and (check.exact or check.worst > 1e-10):
        return False
    return residual_is_zero(mat)[0]


def induced_parts(system, R: DiscretizationMap, hs: sp.Symbol) -> dict:
    """The residual, unknowns and explicit form of the scheme R induces on ``system`` with step
    symbol ``hs`` (``target`` is ψ(x_{k+1}) as an expression when the base point is x_k).

    With P the images of R in its chart ψ and y the base point: when P¹(y, ·) ≡ ψ(y) the base
    point is x_k and ψ(x_{k+1}) = P²(x_k, hX(x_k, u_k)) (explicit in the chart, and explicit
    outright when ψ is the identity); when P²(y, ·) ≡ ψ(y) it is x_{k+1}; otherwise y is a
    further unknown.

    Parameters
    ----------
    system : ControlAffineSystem
    R : DiscretizationMap
        Not checked against the axioms here (see :func:`induced_scheme`).
    hs : sympy Symbol
        The step symbol.

    Returns
    -------
    dict
        ``residual``, ``x_next`` and ``aux`` (the keyword arguments of :class:`DiscreteSystem`);
        when the base point is x_k also ``F`` (None unless ψ is the identity) and ``target``.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.schemes import induced_parts
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> h = sp.Symbol("h", positive=True)
    >>> sorted(induced_parts(pend, fd.forward_euler_map(), h))
    ['F', 'aux', 'residual', 'target', 'x_next']
    >>> induced_parts(pend, fd.backward_euler_map(), h)["residual"].T
    Matrix([[-h*x2_next - x1 + x1_next, -h*(u - sin(x1_next)) - x2 + x2_next]])
    """
    taken = system.symbol_names | {hs.name}
    x = sp.Matrix(system.x)
    xn = suffixed(system.x, "_next", taken)
    y = suffixed(system.x, "_base", taken)
    X = subs_vector(system.rhs, system.x, y)
    P1, P2 = R.images(sp.Matrix(y), hs * X)
    psi_y = R.chart(sp.Matrix(y))
    psi_x, psi_xn = R.chart(x), subs_vector(R.chart(x), system.x, xn)
    base_is_start = identically_zero(P1 - psi_y)
    base_is_end = not base_is_start and identically_zero(P2 - psi_y)
    identity_chart = identically_zero(psi_x - x)
    if base_is_start:
        target = subs_vector(P2, y, system.x)  # ψ(x_{k+1}) = P²(x_k, hX(x_k, u_k))
        F = target if identity_chart else None
        return dict(F=F, residual=psi_xn - target, x_next=xn, aux=(), target=target)
    if base_is_end:
        return dict(residual=subs_vector(P1, y, xn) - psi_x, x_next=xn, aux=())
    return dict(residual=sp.Matrix.vstack(P1 - psi_x, P2 - psi_xn), x_next=xn, aux=y)


def induced_scheme(system: ControlAffineSystem, R: DiscretizationMap, h) -> DiscreteSystem:
    """The scheme R induces on dx/dt = f + gu (paper: ``first_desc``); R must be a
    discretization map (checked; NotADiscretizationMapError names the failing axiom).

    Parameters
    ----------
    system : ControlAffineSystem
    R : DiscretizationMap
    h : sympy Symbol or float
        A positive symbol (kept) or a positive number.

    Returns
    -------
    DiscreteSystem
        Explicit for the forward map; implicit otherwise, with the base point as further
        unknowns when it is neither x_k nor x_{k+1} (Newton starts from the Euler step and the
        midpoint of x_k and it).

    Raises
    ------
    NotADiscretizationMapError
        When R violates an axiom on ℝⁿ.
    InvalidInputError
        When ``system`` or R is of the wrong type.
    StepSizeError, SymbolClashError
        When h is not a valid step, or its symbol is one of the system's.

    See Also
    --------
    fldisc.euler_discretization : The explicit Euler scheme of a system.
    fldisc.fl_discretization : The feedback-linearizable scheme of the main theorem.
    fldisc.discretization_map_test : The axioms of a discretization map.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> back = fd.induced_scheme(pend, fd.backward_euler_map(), 0.1)
    >>> back.is_explicit, back.step([0.1, 0.0], [0.0]).round(6).tolist()
    (False, [0.099012, -0.009885])
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"induced_scheme: expected a ControlAffineSystem, got {type(system).__name__}")
    require_map(R, "induced_scheme")
    require_discretization_map(R, system.n)
    hs, hv = check_step(h, "induced_scheme", system.symbol_names)
    name = f"scheme of {system.name} induced by the {R.name}"
    parts = induced_parts(system, R, hs)
    parts.pop("target", None)
    guess = None
    if parts["aux"]:
        euler = sp.Matrix(system.x) + hs * system.rhs
        guess = sp.Matrix.vstack(euler, (sp.Matrix(system.x) + euler) / 2)
    return DiscreteSystem(system, hs, guess=guess, h_value=hv, name=name, **parts)


def linear_form(R, A, B, h=None) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A_h, B_h) of the scheme the θ-map R induces on dz/dt = Az + Bv:
    A_h = (I − θhA)⁻¹(I + (1 − θ)hA), B_h = (I − θhA)⁻¹hB, in the step symbol ``h`` (default:
    ``sympy.Symbol("h", positive=True)``).

    Parameters
    ----------
    R : AffineMap
        A θ-family map.
    A, B : sympy Matrix or array-like
        n×n and n×m.
    h : sympy Symbol or number, optional
        The step.

    Returns
    -------
    A_h, B_h : sympy ImmutableMatrix
        Entries expanded.

    Raises
    ------
    InvalidInputError
        When R is not an AffineMap.

    Examples
    --------
    >>> import fldisc as fd
    >>> A, B = fd.brunovsky([2])
    >>> Ah, Bh = fd.linear_form(fd.forward_euler_map(), A, B)
    >>> Ah.tolist(), Bh.tolist()
    ([[1, h], [0, 1]], [[0], [h]])
    >>> fd.linear_form(fd.midpoint_map(), A, B)[1].tolist()
    [[h**2/2], [h]]
    """
    if not isinstance(R, AffineMap):
        raise InvalidInputError(f"linear_form: needs a θ-family map (AffineMap), got {R!r}")
    A, B = sp.Matrix(A), sp.Matrix(B)
    if h is None:
        h = sp.Symbol("h", positive=True)
    theta = R.theta
    M = (sp.eye(A.rows) - theta * h * A).inv()
    return (sp.ImmutableMatrix((M * (sp.eye(A.rows) + (1 - theta) * h * A)).applyfunc(sp.expand)),
            sp.ImmutableMatrix((M * h * B).applyfunc(sp.expand)))


def linear_form_numeric(theta: float, A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, B_h) numerically, by ``scipy.signal.cont2discrete`` with the generalized bilinear
    transform of parameter α = θ — the same formula as :func:`linear_form`.

    Parameters
    ----------
    theta : float
        θ ∈ [0, 1].
    A, B : array-like
        n×n and n×m.
    h : float
        The step.

    Returns
    -------
    A_h, B_h : numpy.ndarray
        (n, n) and (n, m).

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.schemes import linear_form_numeric
    >>> A, B = fd.brunovsky([2])
    >>> Ah, Bh = linear_form_numeric(0.5, np.array(A, float), np.array(B, float), 0.1)
    >>> Ah.round(6).tolist(), Bh.round(6).tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]])
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    Ad, Bd, *_ = cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))), float(h), method="gbt",
                               alpha=float(theta))
    return Ad, Bd

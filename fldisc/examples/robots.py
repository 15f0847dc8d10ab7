"""Robots: Spong's flexible joint and a planar two-link arm (static feedback linearizable), and
two classics that are not: the cart-pole and the ball and beam."""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from ..systems import ControlAffineSystem
from ._base import FACTORY_CACHE, Example, make_example


@lru_cache(maxsize=FACTORY_CACHE)
def flexible_joint(I: float = 1.0, J: float = 1.0, k: float = 20.0, MgL: float = 5.0) -> Example:
    """Spong's single-link robot with a flexible joint: link angle q₁, motor angle q₂,
    I q̈₁ + MgL sin q₁ + k(q₁ − q₂) = 0, J q̈₂ − k(q₁ − q₂) = u. Four physical parameters (link
    inertia I, motor inertia J, joint stiffness k, gravity torque MgL); the link angle has
    relative degree 4 and the decoupling "matrix" is k/(IJ), so the system is static feedback
    linearizable everywhere (the singular set is empty; k = 0 would make it singular at every
    state, but k is declared positive, so it is refused as a value and not listed among the
    ``singular_parameters``).

    Parameters
    ----------
    I, J, k, MgL : float, optional
        Link inertia, motor inertia, joint stiffness, gravity torque; all > 0 (defaults 1, 1,
        20, 5).

    Returns
    -------
    Example
        State (q₁, ω₁, q₂, ω₂), no compensator;
        remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When a value is not a positive finite number (k = 0 included).

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.flexible_joint().linearization
    >>> lin.relative_degrees, lin.decoupling_matrix, lin.singular_set
    ((4,), Matrix([[k/(I*J)]]), ())
    """
    q1, w1, q2, w2, u = sp.symbols("q1 omega1 q2 omega2 u", real=True)
    Ii, Jm, kk, mgl = sp.symbols("I J k MgL", positive=True)
    plant = ControlAffineSystem(
        x=[q1, w1, q2, w2], f=[w1, -(mgl * sp.sin(q1) + kk * (q1 - q2)) / Ii, w2, kk * (q1 - q2) / Jm],
        g=[[0], [0], [0], [1 / Jm]], u=[u], params=[Ii, Jm, kk, mgl], name="flexible joint")
    params = {Ii: float(I), Jm: float(J), kk: float(k), mgl: float(MgL)}
    return make_example(plant, (q1,), [0.5, 0.0, 0.5, 0.0], params=params, name="flexible joint", h=0.01,
                        T=5.0, poles=[-2.0, -2.5, -3.0, -3.5], reference="spong1987modeling",
                        description="single-link robot with a flexible joint (Spong), four physical parameters",
                        angles=(q1, q2))


def _inverse(M: sp.Matrix) -> sp.Matrix:
    """M⁻¹ = adj M / det M for a mass matrix (invertible: sympy's inv() would first try to prove it)."""
    return (M.adjugate(method="berkowitz") / sp.factor(M.det(method="berkowitz"))).applyfunc(sp.cancel)


def _arm_dynamics(q1, q2, d1, d2, m1, m2, l1, l2, g):
    """M(q), the Coriolis and gravity terms of a planar two-link arm with point masses at the
    link ends, in a vertical plane (q₁ from the horizontal, q₂ relative)."""
    c2, s2 = sp.cos(q2), sp.sin(q2)
    M = sp.Matrix([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                   [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
    hc = m2 * l1 * l2 * s2
    C = sp.Matrix([-hc * (2 * d1 * d2 + d2**2), hc * d1**2])
    G = sp.Matrix([(m1 + m2) * g * l1 * sp.cos(q1) + m2 * g * l2 * sp.cos(q1 + q2), m2 * g * l2 * sp.cos(q1 + q2)])
    return M, C + G


@lru_cache(maxsize=FACTORY_CACHE)
def two_link_arm(m1: float = 1.0, m2: float = 1.0, l1: float = 1.0, l2: float = 1.0,
                 gravity: float = 9.81) -> Example:
    """A planar two-link arm in a vertical plane, fully actuated (torques τ₁, τ₂): state
    (q₁, q₂, q̇₁, q̇₂), M(q)q̈ + C(q, q̇) + G(q) = τ. The joint angles are linearizing outputs of
    relative degrees (2, 2) — the computed-torque law; Φ is the identity up to the order of the
    coordinates and the decoupling matrix is M(q)⁻¹, never singular.

    Parameters
    ----------
    m1, m2, l1, l2 : float, optional
        Point masses and link lengths, > 0 (default 1 each).
    gravity : float, optional
        g > 0 (default 9.81).

    Returns
    -------
    Example
        State (q₁, q₂, q̇₁, q̇₂); remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When a value is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.two_link_arm().linearization
    >>> lin.phi.T, lin.singular_set
    (Matrix([[q1, qdot1, q2, qdot2]]), ())
    """
    q1, q2, d1, d2, t1, t2 = sp.symbols("q1 q2 qdot1 qdot2 tau1 tau2", real=True)
    m1s, m2s, l1s, l2s, g = sp.symbols("m1 m2 l1 l2 g", positive=True)
    M, h = _arm_dynamics(q1, q2, d1, d2, m1s, m2s, l1s, l2s, g)
    Minv = _inverse(M)
    f = sp.Matrix.vstack(sp.Matrix([d1, d2]), (-Minv * h).applyfunc(sp.cancel))
    gm = sp.Matrix.vstack(sp.zeros(2, 2), Minv)
    plant = ControlAffineSystem(x=[q1, q2, d1, d2], f=f, g=gm, u=[t1, t2], params=[m1s, m2s, l1s, l2s, g],
                                name="two-link arm")
    params = {m1s: float(m1), m2s: float(m2), l1s: float(l1), l2s: float(l2), g: float(gravity)}
    return make_example(plant, (q1, q2), [0.5, -0.5, 0.0, 0.0], params=params, name="two-link arm", h=0.01,
                        T=5.0, poles=[-2.0, -3.0] * 2, reference="spong2006robot",
                        description="planar two-link arm in a vertical plane, fully actuated (computed torque)",
                        angles=(q1, q2))


def _not_linearizable(name, plant, params, x0, reference, description, notes, angles) -> Example:
    return Example(name, plant, None, plant, (), None, params, x0, 0.01, 5.0, None, reference, description,
                   notes=notes, angles=tuple(angles))


@lru_cache(maxsize=FACTORY_CACHE)
def cart_pole(M: float = 1.0, m: float = 0.1, l: float = 0.5, gravity: float = 9.81) -> Example:
    """The cart-pole (an inverted pendulum on a cart): cart position p, pole angle θ from the
    upright, force F on the cart. With the cart mass M, the point mass m at distance l:
    (M + m)p̈ + ml(θ̈ cos θ − θ̇² sin θ) = F, l θ̈ + p̈ cos θ − g sin θ = 0. Not static feedback
    linearizable: G₁ = span{g, ad_f g} is not involutive (``static_fl_test`` gives the
    bracket). No output has relative degree 4: p and θ have relative degree 2.

    Parameters
    ----------
    M, m, l, gravity : float, optional
        Cart mass, pole mass, pole length, g (defaults 1, 0.1, 0.5, 9.81).

    Returns
    -------
    Example
        With ``linearization`` and ``controller`` None, and ``notes``;
        remembered for the last ``FACTORY_CACHE`` argument values.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.cart_pole()
    >>> v = fd.static_fl_test(ex.system, params=ex.params)
    >>> bool(v), v.witness.step, ex.is_linearizable
    (False, 1, False)
    """
    p, th, pd, thd, F = sp.symbols("p theta pdot thetadot F", real=True)
    Mc, mp, lp, g = sp.symbols("M m l g", positive=True)
    A = sp.Matrix([[Mc + mp, mp * lp * sp.cos(th)], [sp.cos(th), lp]])
    rhs_f = sp.Matrix([mp * lp * thd**2 * sp.sin(th), g * sp.sin(th)])
    Ainv = _inverse(A)
    f = sp.Matrix.vstack(sp.Matrix([pd, thd]), (Ainv * rhs_f).applyfunc(sp.cancel))
    gm = sp.Matrix.vstack(sp.zeros(2, 1), (Ainv * sp.Matrix([1, 0])).applyfunc(sp.cancel))
    plant = ControlAffineSystem(x=[p, th, pd, thd], f=f, g=gm, u=[F], params=[Mc, mp, lp, g], name="cart-pole")
    params = {Mc: float(M), mp: float(m), lp: float(l), g: float(gravity)}
    return _not_linearizable(
        "cart-pole", plant, params, [0.0, 0.1, 0.0, 0.0], "spong1998underactuated",
        "inverted pendulum on a cart: underactuated, not static feedback linearizable",
        "G_1 = span{g, ad_f g} is not involutive, so no output of relative degree 4 exists: the cart "
        "position and the pole angle both have relative degree 2. Linearize partially (collocated "
        "feedback on p or θ), or use an approximate or energy-based design.", (th,))


@lru_cache(maxsize=FACTORY_CACHE)
def ball_and_beam(B: float = 0.7143, gravity: float = 9.81) -> Example:
    """The ball and beam of Hauser, Sastry & Kokotović (1992): ball position r on a beam at angle
    θ, the beam's angular acceleration u as input: r̈ = B(rθ̇² − g sin θ), θ̈ = u. Not static
    feedback linearizable: G₁ = span{g, ad_f g} is not involutive where r ≠ 0 ([g, ad_f g] =
    (0, −2Br, 0, 0)), which is where ``static_fl_test`` stops (G₂ is not involutive either); the
    ball position has relative degree 3 where rθ̇ ≠ 0 (L_g L_f² r = 2Brθ̇) and none at the
    equilibrium.

    Parameters
    ----------
    B : float, optional
        The constant m/(m + J_b/R²) of the rolling ball (default 0.7143).
    gravity : float, optional
        g (default 9.81).

    Returns
    -------
    Example
        With ``linearization`` and ``controller`` None, and ``notes``;
        remembered for the last ``FACTORY_CACHE`` argument values.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.ball_and_beam()
    >>> v = fd.static_fl_test(ex.system, params=ex.params)
    >>> bool(v), v.witness.step
    (False, 1)
    >>> fd.relative_degree(ex.system, ex.system.x[0])[0]   # generically, where r·θ̇ ≠ 0
    3
    """
    r, rd, th, thd, u = sp.symbols("r rdot theta thetadot u", real=True)
    Bs, g = sp.symbols("B g", positive=True)
    plant = ControlAffineSystem(x=[r, rd, th, thd], f=[rd, Bs * (r * thd**2 - g * sp.sin(th)), thd, 0],
                                g=[[0], [0], [0], [1]], u=[u], params=[Bs, g], name="ball and beam")
    return _not_linearizable(
        "ball and beam", plant, {Bs: float(B), g: float(gravity)}, [0.5, 0.0, 0.0, 0.0],
        "hauser1992ballbeam", "ball rolling on a beam driven by its angular acceleration: not static "
        "feedback linearizable",
        "G_1 = span{g, ad_f g} is not involutive; the ball position r has relative degree 3 where r·θ̇ ≠ 0 and no "
        "relative degree at the equilibrium, so it cannot serve as a linearizing output. Hauser, "
        "Sastry and Kokotović linearize an approximate model instead.", (th,))

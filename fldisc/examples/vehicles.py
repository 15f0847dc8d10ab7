"""Vehicles: the planar VTOL aircraft (PVTOL), the unicycle and the kinematic car. None of them
is static feedback linearizable; each is after a compensator on its thrust or speed, with the
flat outputs (the position of a point) as linearizing outputs."""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from ..systems import ControlAffineSystem, DynamicCompensator, extend
from ._base import FACTORY_CACHE, Example, make_example


@lru_cache(maxsize=FACTORY_CACHE)
def pvtol(epsilon: float = 0.1, gravity: float = 1.0) -> Example:
    """The planar vertical take-off and landing aircraft (Hauser, Sastry & Meyer 1992), in
    normalized units.

    State (x, z, θ, ẋ, ż, θ̇) — position, roll angle and their rates; inputs thrust u₁ and
    rolling moment u₂: ẍ = −u₁ sin θ + ε u₂ cos θ, z̈ = u₁ cos θ + ε u₂ sin θ − g, θ̈ = u₂. The
    coupling ε and the gravity g are parameters (default values ``epsilon``, ``gravity``). A
    two-state compensator on the thrust, u₁ = ζ₁ + εθ̇², ζ̇₁ = ζ₂, ζ̇₂ = μ₁, u₂ = μ₂, makes the
    flat outputs y = (x − ε sin θ, z + ε cos θ) linearizing, with relative degrees (4, 4); the
    singular set is ζ₁ = 0 (no thrust left once the centripetal part εθ̇² is taken out).

    Parameters
    ----------
    epsilon : float, optional
        The coupling ε > 0 (default 0.1).
    gravity : float, optional
        g > 0 (default 1); ζ₁(0) = g, hover thrust.

    Returns
    -------
    Example
        Extended state (x, z, θ, ẋ, ż, θ̇, ζ₁, ζ₂);
        remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When ε or g is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.pvtol()
    >>> ex.linearization.relative_degrees, ex.linearization.singular_set, ex.extended.n
    ((4, 4), (zeta1,), 8)
    """
    x, z, th, xd, zd, thd = sp.symbols("x z theta xdot zdot thetadot", real=True)
    u1, u2 = sp.symbols("u1 u2", real=True)
    eps, g = sp.symbols("epsilon g", positive=True)
    plant = ControlAffineSystem(
        x=[x, z, th, xd, zd, thd], f=[xd, zd, thd, 0, -g, 0],
        g=[[0, 0], [0, 0], [0, 0], [-sp.sin(th), eps * sp.cos(th)], [sp.cos(th), eps * sp.sin(th)], [0, 1]],
        u=[u1, u2], params=[eps, g], name="PVTOL")
    z1, z2, mu1, mu2 = sp.symbols("zeta1 zeta2 mu1 mu2", real=True)
    comp = DynamicCompensator(w=[z1, z2], gamma=[z2, 0], delta=[[0, 0], [1, 0]],
                              alpha=[z1 + eps * thd**2, 0], beta=[[0, 0], [0, 1]], mu=[mu1, mu2],
                              name="two integrators on the thrust")
    ext = extend(plant, comp)
    params = {eps: float(epsilon), g: float(gravity)}
    x0 = [0.5, -0.3, 0.1, 0.0, 0.0, 0.0, float(gravity), 0.0]
    return make_example(ext, (x - eps * sp.sin(th), z + eps * sp.cos(th)), x0, params=params, name="PVTOL",
                        h=0.01, T=10.0, poles=[-1.0, -1.5, -2.0, -2.5] * 2, reference="hauser1992nonlinear",
                        description="planar VTOL aircraft: 6 states, thrust and torque, two integrators on "
                                    "the thrust, flat outputs of relative degree (4, 4)",
                        angles=(th,))


@lru_cache(maxsize=FACTORY_CACHE)
def unicycle() -> Example:
    """The unicycle (a wheeled robot): ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω, with an integrator on the
    speed (v̇ = a), inputs (a, ω) and linearizing outputs (x, y); Φ = (x, v cos θ, y, v sin θ),
    singular at v = 0. θ is an angle on the whole line: the simulations follow it continuously.

    Returns
    -------
    Example
        Extended state (x, y, θ, v); built once and remembered (until :func:`fldisc.clear_caches`).

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.unicycle().linearization
    >>> lin.phi.T, lin.singular_set
    (Matrix([[x, v*cos(theta), y, v*sin(theta)]]), (v,))
    """
    x, y, th, v = sp.symbols("x y theta v", real=True)
    speed, omega, a = sp.symbols("u_v omega a", real=True)
    plant = ControlAffineSystem(x=[x, y, th], f=[0, 0, 0], g=[[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]],
                                u=[speed, omega], name="unicycle")
    omega_new = sp.Symbol("omega_c", real=True)
    comp = DynamicCompensator(w=[v], gamma=[0], delta=[[1, 0]], alpha=[v, 0], beta=[[0, 0], [0, 1]],
                              mu=[a, omega_new], name="an integrator on the speed")
    ext = extend(plant, comp)
    return make_example(ext, (x, y), [-1.0, 1.0, 0.0, 1.0], name="unicycle", h=0.05, T=5.0,
                        poles=[-1.0, -1.5] * 2, reference="deluca2000",
                        description="wheeled robot (unicycle) with an integrator on the speed, outputs (x, y)",
                        angles=(th,))


@lru_cache(maxsize=FACTORY_CACHE)
def kinematic_car(L: float = 1.0) -> Example:
    """The kinematic car (front-wheel steering, wheelbase L as a parameter): ẋ = v cos θ,
    ẏ = v sin θ, θ̇ = (v/L) tan φ, φ̇ = ω, with two integrators on the speed (v̇ = a, ȧ = j),
    inputs (j, ω) and linearizing outputs (x, y) of the rear axle, relative degrees (3, 3);
    singular at v = 0 (and undefined at φ = ±π/2).

    Parameters
    ----------
    L : float, optional
        The wheelbase, > 0 (default 1).

    Returns
    -------
    Example
        Extended state (x, y, θ, φ, v, a); remembered for the last ``FACTORY_CACHE`` values of L.

    Raises
    ------
    ParameterError
        When L is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.kinematic_car(L=2.0)
    >>> ex.linearization.relative_degrees, ex.linearization.singular_set, dict(ex.params)
    ((3, 3), (v,), {L: 2.0})
    """
    x, y, th, ph = sp.symbols("x y theta phi", real=True)
    speed, omega = sp.symbols("u_v omega", real=True)
    Lw = sp.Symbol("L", positive=True)
    plant = ControlAffineSystem(x=[x, y, th, ph], f=[0, 0, 0, 0],
                                g=[[sp.cos(th), 0], [sp.sin(th), 0], [sp.tan(ph) / Lw, 0], [0, 1]],
                                u=[speed, omega], params=[Lw], name="kinematic car")
    v, acc, jerk, omega_new = sp.symbols("v a j omega_c", real=True)
    comp = DynamicCompensator(w=[v, acc], gamma=[acc, 0], delta=[[0, 0], [1, 0]], alpha=[v, 0],
                              beta=[[0, 0], [0, 1]], mu=[jerk, omega_new], name="two integrators on the speed")
    ext = extend(plant, comp)
    return make_example(ext, (x, y), [-1.0, 1.0, 0.0, 0.0, 1.0, 0.0], params={Lw: float(L)},
                        name="kinematic car", h=0.05, T=5.0, poles=[-1.0, -1.5, -2.0] * 2,
                        reference="murray1995differential",
                        description="kinematic car with wheelbase L and two integrators on the speed",
                        angles=(th, ph))

"""A process system (two coupled tanks) and systems built to exercise fldisc on any input: a
lander whose altitude is called h, two masses with states p1, v1, …, chains in curved
coordinates whose states are called z1, z2, …, and a chain with exp and sqrt."""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

from .._sym import as_count
from ..systems import ControlAffineSystem
from ._base import FACTORY_CACHE, Example, make_example


@lru_cache(maxsize=FACTORY_CACHE)
def two_tanks(c1: float = 0.5, c2: float = 0.4, level: float = 1.0) -> Example:
    """Two tanks in cascade with square-root (Torricelli) outflows: ẋ₁ = −c₁√x₁ + u,
    ẋ₂ = c₁√x₁ − c₂√x₂, levels x₁, x₂ > 0 (declared positive). The output x₂ − ℓ (the second
    level from its set point ℓ, a parameter) has relative degree 2, with decoupling c₁/(2√x₁):
    static feedback linearizable on the whole domain; x₁ = 0 is its boundary, not a singular set.

    Parameters
    ----------
    c1, c2 : float, optional
        Outflow coefficients, > 0 (defaults 0.5, 0.4).
    level : float, optional
        The set point ℓ > 0 (default 1).

    Returns
    -------
    Example
        Remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When a value is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.two_tanks().linearization
    >>> lin.phi.T, lin.singular_set
    (Matrix([[-ell + x2, c1*sqrt(x1) - c2*sqrt(x2)]]), ())
    """
    x1, x2 = sp.symbols("x1 x2", positive=True)
    u = sp.Symbol("u", real=True)
    k1, k2, ell = sp.symbols("c1 c2 ell", positive=True)
    plant = ControlAffineSystem(x=[x1, x2], f=[-k1 * sp.sqrt(x1), k1 * sp.sqrt(x1) - k2 * sp.sqrt(x2)],
                                g=[[1], [0]], u=[u], params=[k1, k2, ell], name="two tanks")
    return make_example(plant, (x2 - ell,), [0.5, 0.3], params={k1: c1, k2: c2, ell: level},
                        name="two tanks", h=0.05, T=10.0, poles=[-0.8, -1.0], reference="johansson2000quadruple",
                        description="two tanks in cascade with square-root outflows, set point as a parameter")


@lru_cache(maxsize=FACTORY_CACHE)
def lander(g: float = 1.6, H: float = 10.0) -> Example:
    """A vertical lander whose state is called like fldisc's own step: altitude h and speed v,
    ḣ = v, v̇ = e^{−h/H}u − g (an engine whose thrust falls with the air density). Output h,
    relative degree 2, decoupling e^{−h/H} > 0: the singular set is empty.

    Parameters
    ----------
    g : float, optional
        Gravity, > 0 (default 1.6).
    H : float, optional
        The scale height of the density, > 0 (default 10).

    Returns
    -------
    Example
        Its scheme's step symbol is ``h_`` (h is taken);
        remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When a value is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.lander()
    >>> ex.system.x, ex.scheme().h, ex.linearization.singular_set
    ((h, v), h_, ())
    """
    h, v, u = sp.symbols("h v u", real=True)
    gs, Hs = sp.symbols("g H", positive=True)
    plant = ControlAffineSystem(x=[h, v], f=[v, -gs], g=[[0], [sp.exp(-h / Hs)]], u=[u], params=[gs, Hs],
                                name="lander")
    return make_example(plant, (h,), [2.0, -0.5], params={gs: g, Hs: H}, name="lander", h=0.01, T=5.0,
                        poles=[-1.0, -2.0], reference="isidori1995",
                        description="vertical lander; its altitude is a state named h")


@lru_cache(maxsize=FACTORY_CACHE)
def two_masses(k: float = 1.0, k3: float = 0.5, m1: float = 1.0, m2: float = 1.0) -> Example:
    """Two masses joined by a hardening spring (force k d + k₃ d³, d = p₂ − p₁), the force u on
    the first: states p1, v1, p2, v2 (v1 is also the name fldisc would give a new input). The
    far position p₂ has relative degree 4 with decoupling (k + 3k₃d²)/(m₁m₂) > 0.

    Parameters
    ----------
    k, k3 : float, optional
        Linear and cubic spring constants, > 0 (defaults 1, 0.5).
    m1, m2 : float, optional
        The masses, > 0 (default 1 each).

    Returns
    -------
    Example
        Remembered for the last ``FACTORY_CACHE`` argument values.

    Raises
    ------
    ParameterError
        When a value is not a positive finite number.

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.two_masses().linearization
    >>> lin.relative_degrees, lin.v, lin.singular_set
    ((4,), (v_1,), ())
    """
    p1, v1, p2, v2, u = sp.symbols("p1 v1 p2 v2 u", real=True)
    ks, k3s, m1s, m2s = sp.symbols("k k3 m1 m2", positive=True)
    spring = ks * (p2 - p1) + k3s * (p2 - p1) ** 3
    plant = ControlAffineSystem(x=[p1, v1, p2, v2], f=[v1, spring / m1s, v2, -spring / m2s],
                                g=[[0], [1 / m1s], [0], [0]], u=[u], params=[ks, k3s, m1s, m2s], name="two masses")
    return make_example(plant, (p2,), [0.3, 0.0, -0.2, 0.0], params={ks: k, k3s: k3, m1s: m1, m2s: m2},
                        name="two masses", h=0.01, T=5.0, poles=[-1.0, -1.5, -2.0, -2.5],
                        reference="isidori1995",
                        description="two masses and a hardening spring; states named p1, v1, p2, v2")


@lru_cache(maxsize=FACTORY_CACHE)
def curved_chain(n: int = 4) -> Example:
    """An integrator chain ζ̇ᵢ = ζᵢ₊₁, ζ̇ₙ = u seen in curved coordinates named z1 … zn (the names
    fldisc gives linear coordinates): ζ = Φ(z) = (z₁, z₂ + z₁², …, zₙ + zₙ₋₁²), i.e.
    ż = DΦ⁻¹(AΦ(z) + Bu). Output z₁, relative degree n; DΦ is unit lower triangular, so the
    singular set is empty and Φ⁻¹ is polynomial. The closed-loop poles are spaced by
    min(1/4, 3/(4(n − 1))) from −1, so that they stay in [−1, −1.75] and the closed loop's
    transient in z stays small for long chains.

    Parameters
    ----------
    n : int, optional
        The length, ≥ 2 (default 4).

    Returns
    -------
    Example
        Its linear coordinates are named z_1, … (z1, … are taken);
        remembered for the last ``FACTORY_CACHE`` values of n.

    Raises
    ------
    InvalidInputError
        When n is not an integer ≥ 2.

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.curved_chain(3).linearization
    >>> lin.phi.T, lin.z
    (Matrix([[z1, z1**2 + z2, z2**2 + z3]]), (z_1, z_2, z_3))
    """
    n = as_count(n, "n", "curved_chain", minimum=2)
    z = sp.symbols(f"z1:{n + 1}", real=True)
    u = sp.Symbol("u", real=True)
    phi = sp.Matrix([z[0]] + [z[i] + z[i - 1] ** 2 for i in range(1, n)])
    target = sp.Matrix([phi[i + 1] for i in range(n - 1)] + [0])
    D = phi.jacobian(sp.Matrix(z))
    f = []
    for i in range(n):  # forward substitution: D is unit lower bidiagonal
        fi = target[i] - sum((D[i, j] * f[j] for j in range(i)), sp.S.Zero)
        f.append(sp.expand(fi))
    g = [[0]] * (n - 1) + [[1]]
    plant = ControlAffineSystem(x=list(z), f=f, g=g, u=[u], name=f"curved chain (n = {n})")
    # the poles lie in [-1, -1.75]: the output's k-th derivative scales like |pole|^k and the
    # curved coordinates square the chain's states, so a wider spread (-1 - 0.25 i) makes the
    # closed loop's own transient exceed 10^6 from n = 14 on
    spacing = min(0.25, 0.75 / (n - 1))
    return make_example(plant, (z[0],), [0.2] + [0.0] * (n - 1), name=f"curved chain (n = {n})",
                        h=0.01, T=5.0, poles=[-1.0 - spacing * i for i in range(n)], reference="isidori1995",
                        description=f"an integrator chain of length {n} in curved coordinates named z1..z{n}")


@lru_cache(maxsize=FACTORY_CACHE)
def exp_sqrt_chain() -> Example:
    """ẋ₁ = e^{x₁}x₂, ẋ₂ = √(1 + x₂²)x₃, ẋ₃ = u: a chain whose Φ = (x₁, e^{x₁}x₂, …) has a
    determinant e^{2x₁}√(1 + x₂²) that never vanishes (the singular set is empty).

    Returns
    -------
    Example
        Built once and remembered (until :func:`fldisc.clear_caches`).

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> lin = fd.examples.exp_sqrt_chain().linearization
    >>> sp.simplify(lin.jacobian.det()), lin.singular_set
    (sqrt(x2**2 + 1)*exp(2*x1), ())
    """
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)
    plant = ControlAffineSystem(x=[x1, x2, x3], f=[sp.exp(x1) * x2, sp.sqrt(1 + x2**2) * x3, 0],
                                g=[[0], [0], [1]], u=[u], name="exp-sqrt chain")
    return make_example(plant, (x1,), [0.3, 0.0, 0.0], name="exp-sqrt chain", h=0.01, T=5.0,
                        poles=[-1.0, -1.5, -2.0], reference="isidori1995",
                        description="a chain with exp and sqrt in its vector field")

"""The linearizing discrete-time compensator of a flat output.

Given a flat output y(x) of x⁺ = F(x, u), the compensator delays input j by d_j steps: its state
w holds the inputs already chosen, w_j = (u_j, u_j⁺, …, u_j^[d_j − 1]), and the new input ū_j is
the input d_j steps ahead. On the prolonged system (x, w)⁺ = (F(x, u(w, ū)), shifted w) the
output has a relative degree κ_j: y_j^[κ_j] is the first shift that depends on ū. When the
κ_j add up to n + Σd_j and both z = (y_j, y_j⁺, …, y_j^[κ_j − 1])_j (a function of (x, w)) and
the decoupling matrix ∂y^[κ]/∂ū have full rank, solving y^[κ](x, w, ū) = v for ū gives an
endogenous dynamic compensator

    w⁺ = a(x, w, v),    u = b(x, w, v),

under which z⁺ = A z + B v, a chain of κ_j delays per component (A shifts, B feeds v_j in at
the end of chain j). :func:`flat_compensator` searches the delays d (smallest total first; the
delayed scheme is :func:`~fldisc.flatness.prolong`'s) and :meth:`FlatCompensator.verify`
checks the closed loop. Whether such a compensator exists at all is the forward-flatness
question (:func:`~fldisc.flatness.forward_flatness_test`).
"""

from __future__ import annotations

import itertools
from functools import cached_property
from math import comb

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .._frozen import Frozen
from ..budget import Budget
from ..errors import InvalidInputError, ParameterError, RelativeDegreeError
from ..numeric import compile_matrix, newton
from ..simulation import Trajectory
from ..verdict import Verdict
from .flat_output import check_flat_output
from .prolong import prolong
from .shifts import RTOL, ShiftModel, numeric_rank

__all__ = ["FlatCompensator", "flat_compensator"]


def _brunovsky(kappa):
    """A (shifts within each chain) and B (v_j enters the end of chain j)."""
    N, m = sum(kappa), len(kappa)
    A, B = sp.zeros(N, N), sp.zeros(N, m)
    start = 0
    for j, k in enumerate(kappa):
        for i in range(k - 1):
            A[start + i, start + i + 1] = 1
        B[start + k - 1, j] = 1
        start += k
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


def _relative_degrees(P, y, params, at, owner):
    """κ_j, and whether z and the decoupling matrix have full rank, at random points."""
    model = ShiftModel(P, params, owner)
    N, m = len(P.x), len(P.u)
    start = None if at is None else list(at) + [0.8] * (N - P.n_plant)
    pts = model.points(3, N, start, 0)
    Js = [model.jacobian(model.output(sp.Matrix(y)), p) for p in pts]
    kappa = []
    for j in range(m):
        hits = [k for k in range(N + 1) if any(_nonzero(J[k * m + j, N: N + m], J) for J in Js)]
        if not hits:
            return None, False
        kappa.append(hits[0])
    if sum(kappa) != N:
        return tuple(kappa), False
    zrows = [k * m + j for j in range(m) for k in range(kappa[j])]
    vrows = [kappa[j] * m + j for j in range(m)]
    full = any(_full(J[zrows, :N]) and _full(J[vrows, N: N + m]) for J in Js)
    return tuple(kappa), full


def _nonzero(row, J):
    return float(np.max(np.abs(row))) > RTOL * max(1.0, float(np.max(np.abs(J))))


def _full(M):
    return numeric_rank(M) == min(np.shape(M))


def flat_compensator(dsys, y, at=None, params=None, max_delay=None, progress=None,
                     timeout=None) -> FlatCompensator:
    """The linearizing compensator of the flat output ``y`` of x⁺ = F(x, u) (module docstring).

    Parameters
    ----------
    dsys : DiscreteSystem
        An explicit scheme x⁺ = F(x, u).
    y : sequence of m sympy expressions in x
        A flat output (checked by :func:`~fldisc.flatness.check_flat_output` first).
    at : sequence of n numbers, optional
        Random points are drawn near this state.
    params : mapping, optional
        Values of the step and parameters (generic when left out).
    max_delay : int, optional
        The largest total delay Σd_j tried (default n).
    progress, timeout
        See :class:`fldisc.budget.Budget`.

    Returns
    -------
    FlatCompensator

    Raises
    ------
    InvalidInputError
        When ``y`` is not a flat output of ``dsys``, or depends on u.
    RelativeDegreeError
        When no delays up to ``max_delay`` give relative degrees adding to n + Σd with full-rank
        z and decoupling matrix.
    TimeLimitError
        When ``timeout`` runs out.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.flatness import flat_compensator
    >>> ex = fd.examples.unicycle()
    >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
    >>> c.delays, c.kappa
    ((1, 0), (2, 2))
    """
    owner = f"flat_compensator({getattr(dsys, 'name', dsys)!r})"
    y = sp.Matrix(list(y))
    if y.free_symbols & set(dsys.u):
        raise InvalidInputError(f"{owner}: the compensator needs a flat output of x alone, got {list(y)}")
    with Budget(owner, progress, timeout) as budget:
        flat = check_flat_output(dsys, y, at=at, params=params, progress=budget)
        if not flat:
            raise InvalidInputError(f"{owner}: {list(y)} is not a flat output: {flat.reason}")
        top = len(dsys.x) if max_delay is None else int(max_delay)
        for total in range(top + 1):
            for d in _splits(total, len(dsys.u)):
                budget.step(f"delays {list(d)}")
                P = prolong(dsys, d)
                kappa, full = _relative_degrees(P, y, params, at, owner)
                if full:
                    return FlatCompensator(dsys, tuple(y), P, kappa)
    raise RelativeDegreeError(f"{owner}: no input delays with total up to {top} make {list(y)} a "
                              f"linearizing output of the prolonged scheme")


def _splits(total, m):
    """All m-tuples of non-negative ints adding to ``total``."""
    for cut in itertools.combinations(range(total + m - 1), m - 1):
        bounds = (-1,) + cut + (total + m - 1,)
        yield tuple(bounds[i + 1] - bounds[i] - 1 for i in range(m))


class FlatCompensator(Frozen):
    """w⁺ = a(x, w, v), u = b(x, w, v): the compensator of :func:`flat_compensator`.

    Parameters
    ----------
    dsys : DiscreteSystem
        The plant's scheme.
    output : tuple of sympy expressions
        The flat output y(x).
    prolonged : Prolongation
        The plant with its inputs delayed.
    kappa : tuple of int
        The relative degrees of y on the prolonged scheme (they add up to its dimension).

    Attributes
    ----------
    dsys, output, prolonged, kappa
        As given.
    delays : tuple of int
        d_j, the delays of the inputs.
    w : tuple of sympy Dummy
        The compensator's state.
    z : sympy ImmutableMatrix
        The linear coordinates (y_j, …, y_j^[κ_j − 1])_j as functions of (x, w).
    top : sympy ImmutableMatrix
        y_j^[κ_j] as functions of (x, w, ū).
    A, B : sympy ImmutableMatrix
        The chains of delays: z⁺ = A z + B v.
    consts : tuple of sympy Symbol
        The step and the parameters, in the order the compiled functions take them.

    The object is immutable; its compiled functions are built on first use.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.flatness import flat_compensator
    >>> ex = fd.examples.unicycle()
    >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
    >>> xi = np.array([0.0, 0.0, 0.3, 1.0])
    >>> bool(np.allclose(c.coordinates(c.step(xi, [0.2, 0.1])),
    ...                  np.array(c.A, float) @ c.coordinates(xi) + np.array(c.B, float) @ [0.2, 0.1]))
    True
    """

    def __init__(self, dsys, output, prolonged, kappa):
        self.dsys, self.output, self.prolonged, self.kappa = dsys, tuple(output), prolonged, tuple(kappa)
        self.delays = prolonged.delays
        self.w = prolonged.x[prolonged.n_plant:]
        shifts = [sp.Matrix(self.output)]
        rule = dict(zip(prolonged.x, prolonged.F))
        for _ in range(max(self.kappa)):
            shifts.append(shifts[-1].xreplace(rule))
        m = len(self.kappa)
        self.z = sp.ImmutableMatrix([shifts[k][j] for j in range(m) for k in range(self.kappa[j])])
        self.top = sp.ImmutableMatrix([shifts[self.kappa[j]][j] for j in range(m)])
        self.A, self.B = _brunovsky(self.kappa)
        self.consts = (prolonged.h,) + tuple(prolonged.params)
        self._freeze()

    def __repr__(self) -> str:
        return (f"FlatCompensator({self.prolonged.name!r}, output {list(self.output)}, "
                f"relative degrees {list(self.kappa)})")

    # --- numeric pieces, compiled once --------------------------------------------------------

    @cached_property
    def _funs(self):
        P = self.prolonged
        g = (P.x, P.u, self.consts)
        return dict(z=compile_matrix(self.z, *g), top=compile_matrix(self.top, *g),
                    dtop=compile_matrix(self.top.jacobian(sp.Matrix(P.u)), *g),
                    dz=compile_matrix(self.z.jacobian(sp.Matrix(P.x)), *g),
                    F=compile_matrix(P.F, *g), u=compile_matrix(P.plant_input, *g))

    def _constants(self, params):
        values = {str(k): float(v) for k, v in dict(params or {}).items()}
        if self.prolonged.h_value is not None:
            values.setdefault(str(self.prolonged.h), self.prolonged.h_value)
        missing = [str(s) for s in self.consts if str(s) not in values]
        if missing:
            raise ParameterError(f"{self.prolonged.name}: give values for {missing} (params=)")
        return [values[str(s)] for s in self.consts]

    def coordinates(self, xi, params=None):
        """z(x, w) at the prolonged state ξ = (x, w).

        Parameters
        ----------
        xi : array-like
            (x, w).
        params : mapping, optional
            Values of the step and parameters (the step defaults to the scheme's ``h_value``).

        Returns
        -------
        numpy.ndarray
            z, chain after chain.

        Raises
        ------
        ParameterError
            When a parameter (or a symbolic step) has no value.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> c.coordinates([1.0, 2.0, 0.0, 1.0]).round(3).tolist()
        [1.0, 1.1, 2.0, 2.0]
        """
        c = self._constants(params)
        return self._funs["z"](np.asarray(xi, float), np.zeros(len(self.kappa)), c)[:, 0]

    def new_input(self, xi, v, params=None, start=None):
        """ū solving y^[κ](x, w, ū) = v, by Newton's method.

        Parameters
        ----------
        xi : array-like
            (x, w).
        v : array-like, (m,)
            The new input of the chains.
        params : mapping, optional
            Values of the step and parameters.
        start : array-like, optional
            Newton's start (default: the inputs held in w, and 0 for the inputs not delayed).

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        ConvergenceError, SingularPointError
            When Newton's method fails (v out of reach, or a singular decoupling matrix).

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> c.new_input([0.0, 0.0, 0.0, 1.0], [0.2, 0.0]).round(6).tolist()
        [1.0, 0.0]
        """
        c, xi, v = self._constants(params), np.asarray(xi, float), np.asarray(v, float)
        f = self._funs
        guess = np.asarray(f["u"](xi, np.zeros(len(v)), c)[:, 0] if start is None else start, float)
        return newton(lambda ub: f["top"](xi, ub, c)[:, 0] - v, lambda ub: f["dtop"](xi, ub, c),
                      guess, tol=1e-13, maxiter=40, scale=1.0 + float(np.max(np.abs(v))),
                      what=f"{self.prolonged.name}: ū for v = {v.tolist()} at ξ = {xi.tolist()}")

    def feedback(self, xi, v, params=None):
        """(w⁺, u) = (a(x, w, v), b(x, w, v)) at ξ = (x, w).

        Parameters
        ----------
        xi : array-like
            (x, w).
        v : array-like, (m,)
        params : mapping, optional

        Returns
        -------
        w_next : numpy.ndarray
        u : numpy.ndarray, (m,)
            The plant's input now.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> [a.round(6).tolist() for a in c.feedback([0.0, 0.0, 0.0, 1.0], [0.2, 0.0])]
        [[1.0], [1.0, 0.0]]
        """
        c, ub = self._constants(params), self.new_input(xi, v, params)
        xi = np.asarray(xi, float)
        nxt = self._funs["F"](xi, ub, c)[:, 0]
        return nxt[self.prolonged.n_plant:], self._funs["u"](xi, ub, c)[:, 0]

    def step(self, xi, v, params=None, start=None):
        """The closed loop's step: ξ⁺ = (F(x, b), a) at ξ = (x, w).

        Parameters
        ----------
        xi : array-like
            (x, w).
        v : array-like, (m,)
        params : mapping, optional
        start : array-like, optional
            Newton's start for ū (see :meth:`new_input`).

        Returns
        -------
        numpy.ndarray
            ξ⁺.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> c.step([0.0, 0.0, 0.0, 1.0], [0.2, 0.0]).round(6).tolist()
        [0.1, 0.0, 0.0, 1.0]
        """
        c, ub = self._constants(params), self.new_input(xi, v, params, start)
        return self._funs["F"](np.asarray(xi, float), ub, c)[:, 0]

    # --- verification -----------------------------------------------------------------------------

    def verify(self, method: str = "pointwise", points: int = 5, params=None, seed: int = 0,
               at=None, progress=None, timeout=None) -> Verdict:
        """Whether the closed loop is z⁺ = A z + B v: numerically at random points, or symbolically.

        Pointwise: at ``points`` random (x, w) and v = y^[κ](x, w, ū*) for a random ū* (the step
        and parameters drawn too when they have no value), ū is solved by Newton's method (from
        ū* perturbed) and the residual z(ξ⁺) − A z(ξ) − B v is
        compared with rounding (relative 1e-9); the ranks of ∂z/∂(x, w) and ∂y^[κ]/∂ū are full
        there. Symbolic: every shift z_i⁺ that is not the end of a chain equals z_(i+1) and does
        not depend on ū (residuals simplified to zero), the ends are y^[κ] by construction, and
        det ∂z/∂(x, w), det ∂y^[κ]/∂ū simplify to nonzero expressions; then z⁺ = A z + B v holds
        exactly wherever ū solves y^[κ] = v.

        Parameters
        ----------
        method : {"pointwise", "symbolic"}
        points : int, optional
            Random points of the pointwise check (default 5).
        params : mapping, optional
            Values of the step and parameters (default: ``h_value``; the others drawn).
        seed : int, optional
        at : sequence of numbers, optional
            Draw the plant states near it.
        progress, timeout
            See :class:`fldisc.budget.Budget`.

        Returns
        -------
        Verdict
            On failure, ``witness`` is the point (pointwise) or the residual (symbolic).

        Raises
        ------
        InvalidInputError
            When ``method`` is unknown.
        TimeLimitError
            When ``timeout`` runs out.

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> bool(c.verify()), bool(c.verify("symbolic"))
        (True, True)
        """
        if method not in ("pointwise", "symbolic"):
            raise InvalidInputError(f"FlatCompensator.verify: method must be 'pointwise' or 'symbolic', got {method!r}")
        with Budget(f"verify({self.prolonged.name!r})", progress, timeout) as budget:
            if method == "symbolic":
                return self._symbolic_verify(budget)
            return self._pointwise_verify(points, params, seed, at, budget)

    def _pointwise_verify(self, points, params, seed, at, budget) -> Verdict:
        P = self.prolonged
        model = ShiftModel(P, params, "FlatCompensator.verify")
        rng = np.random.default_rng(seed)
        A, B = np.array(self.A, float), np.array(self.B, float)
        worst = 0.0
        start = None if at is None else list(at) + [0.8] * len(self.w)
        for i, (xi, us, c) in enumerate(model.points(points, 0, start, seed)):
            budget.step(f"random point {i + 1} of {points}")
            c = dict(zip(map(str, model.consts), c))
            z = self.coordinates(xi, c)
            v = self._funs["top"](xi, us[0], self._constants(c))[:, 0]
            nxt = self.step(xi, v, c, start=us[0] + rng.uniform(-0.05, 0.05, us[0].shape))
            res = self.coordinates(nxt, c) - A @ z - B @ v
            worst = max(worst, float(np.max(np.abs(res))) / (1.0 + float(np.max(np.abs(z)))))
            if worst > 1e-9 or not self._ranks_full(xi, us[0], c):
                return Verdict(False, f"z⁺ ≠ A z + B v at ξ = {xi.tolist()} (relative residual "
                                      f"{worst:.2e}) or a rank drops there", witness=xi)
        return Verdict(True, f"z⁺ = A z + B v to rounding at {points} random points (largest "
                             f"relative residual {worst:.1e}); ∂z/∂(x, w) and ∂y^[κ]/∂ū of full "
                             f"rank there")

    def _ranks_full(self, xi, ub, c):
        c = self._constants(c)
        return _full(self._funs["dz"](xi, ub, c)) and _full(self._funs["dtop"](xi, ub, c))

    def _symbolic_verify(self, budget) -> Verdict:
        P = self.prolonged
        rule = dict(zip(P.x, P.F))
        ends = set(np.cumsum(self.kappa) - 1)
        for i in range(len(self.z)):
            if i in ends:
                continue
            budget.step(f"the shift of z_{i}")
            shifted = self.z[i].xreplace(rule)
            res = sp.simplify(shifted - self.z[i + 1])
            if res != 0 or any(sp.simplify(shifted.diff(s)) != 0 for s in P.u):
                return Verdict(False, f"z_{i}⁺ − z_{i + 1} = {res} is not zero", witness=res)
        dz = sp.simplify(self.z.jacobian(sp.Matrix(P.x)).det())
        dv = sp.simplify(self.top.jacobian(sp.Matrix(P.u)).det())
        if dz == 0 or dv == 0:
            return Verdict(False, "det ∂z/∂(x, w) or det ∂y^[κ]/∂ū is identically zero",
                           witness=(dz, dv))
        return Verdict(True, f"symbolic: the chains shift exactly, det ∂z/∂(x, w) = {dz} and "
                             f"det ∂y^[κ]/∂ū = {dv} are not identically zero; z⁺ = A z + B v "
                             f"wherever they do not vanish", witness=None, steps=(dz, dv))

    # --- closed loops -----------------------------------------------------------------------------

    def differences(self, xi, params=None):
        """ζ: per chain, the forward differences Δ^i y_j / h^i, i < κ_j.

        These are the coordinates in which a continuous-time gain acts: ζ⁺ = ζ + h(A_c ζ + B_c ν)
        with ν_j = Δ^κ_j y_j / h^κ_j, the explicit Euler step of the integrator chains.

        Parameters
        ----------
        xi : array-like
            (x, w).
        params : mapping, optional

        Returns
        -------
        numpy.ndarray

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> c.differences([1.0, 2.0, 0.0, 1.0]).round(6).tolist()
        [1.0, 1.0, 2.0, 0.0]
        """
        h = self._constants(params)[0]
        return self._difference_matrix(h) @ self.coordinates(xi, params)

    def _difference_matrix(self, h):
        blocks = [np.array([[(-1) ** (i - l) * comb(i, l) / h ** i if l <= i else 0.0
                             for l in range(k)] for i in range(k)]) for k in self.kappa]
        N = sum(self.kappa)
        T, start = np.zeros((N, N)), 0
        for blk, k in zip(blocks, self.kappa):
            T[start:start + k, start:start + k] = blk
            start += k
        return T

    def input_for(self, xi, nu, params=None):
        """v with Δ^κ_j y_j / h^κ_j = ν_j: the chains' input that applies ν to ζ.

        Parameters
        ----------
        xi : array-like
            (x, w).
        nu : array-like, (m,)
        params : mapping, optional

        Returns
        -------
        numpy.ndarray, (m,)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, 0.1), ex.system.x[:2])
        >>> c.input_for([0.0, 0.0, 0.0, 1.0], [0.0, 0.0]).round(6).tolist()
        [0.2, 0.0]
        """
        h = self._constants(params)[0]
        z, v, start = self.coordinates(xi, params), [], 0
        for j, k in enumerate(self.kappa):
            past = sum((-1) ** (k - l) * comb(k, l) * z[start + l] for l in range(k))
            v.append(h ** k * nu[j] - past)
            start += k
        return np.array(v)

    def simulate(self, xi0, gain, T, params=None) -> Trajectory:
        """The closed loop on the plant's scheme under ν = K ζ (ζ: :meth:`differences`).

        Parameters
        ----------
        xi0 : array-like
            (x_0, w_0).
        gain : array-like, (m, Σκ)
            K of ν = K ζ (a continuous-time gain in integrator-chain coordinates).
        T : float
            The horizon, a multiple of the step.
        params : mapping, optional
            Values of the parameters (the step from the scheme's ``h_value`` by default).

        Returns
        -------
        Trajectory
            States ξ_k = (x_k, w_k), controls the plant's inputs u_k.

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, ex.h), ex.system.x[:2])
        >>> traj = c.simulate(ex.x0, ex.controller.K, T=1.0)
        >>> traj.x.shape, traj.u.shape
        ((21, 4), (20, 2))
        """
        h = self._constants(params)[0]
        steps = int(round(T / h))
        K = np.asarray(gain, float)
        xs, us, ub = [np.asarray(xi0, float)], [], None
        for _ in range(steps):
            xi = xs[-1]
            v = self.input_for(xi, K @ self.differences(xi, params), params)
            ub = self.new_input(xi, v, params, ub)
            c = self._constants(params)
            us.append(self._funs["u"](xi, ub, c)[:, 0])
            xs.append(self._funs["F"](xi, ub, c)[:, 0])
        return Trajectory(h * np.arange(steps + 1), np.array(xs), np.array(us), h=h,
                          label=f"{self.prolonged.name}, flat compensator", method="compensator")

    def digital_loop(self, plant, xi0, gain, T, params=None) -> Trajectory:
        """The compensator run digitally on the continuous plant: at each t_k it reads the exact
        state x(t_k), updates w and holds u_k on [t_k, t_(k+1)) while the plant flows
        (``scipy.integrate.solve_ivp``, DOP853, rtol 1e-12, atol 1e-14).

        Parameters
        ----------
        plant : ControlAffineSystem
            The continuous plant whose scheme the compensator was built on.
        xi0, gain, T, params
            As for :meth:`simulate`.

        Returns
        -------
        Trajectory
            States (x(t_k), w_k), controls u_k.

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.flatness import flat_compensator
        >>> ex = fd.examples.unicycle()
        >>> c = flat_compensator(fd.euler_discretization(ex.system, ex.h), ex.system.x[:2])
        >>> c.digital_loop(ex.system, ex.x0, ex.controller.K, T=0.5).x.shape
        (11, 4)
        """
        h = self._constants(params)[0]
        steps, K, n = int(round(T / h)), np.asarray(gain, float), self.prolonged.n_plant
        rhs = compile_matrix(plant.rhs, plant.x, plant.u, plant.params)
        plant_values = plant.param_values({k: v for k, v in dict(params or {}).items()
                                           if str(k) in {str(p) for p in plant.params}})
        xs, us = [np.asarray(xi0, float)], []
        for k in range(steps):
            xi = xs[-1]
            v = self.input_for(xi, K @ self.differences(xi, params), params)
            w_next, u = self.feedback(xi, v, params)
            sol = solve_ivp(lambda t, x: rhs(x, u, plant_values)[:, 0], (0.0, h), xi[:n], method="DOP853",
                            rtol=1e-12, atol=1e-14)
            us.append(u)
            xs.append(np.concatenate([sol.y[:, -1], w_next]))
        return Trajectory(h * np.arange(steps + 1), np.array(xs), np.array(us), h=h,
                          label="digital loop: flat compensator on the plant", method="compensator")

"""Linear two-step methods applied in the linear coordinates and lifted back through Φ.

The paper leaves higher-order schemes by multistep discretizations as future work
:cite:`jindal2024dynamic`. A linear two-step method

    α₂z_{k+1} + α₁z_k + α₀z_{k−1} = h(β₂ż_{k+1} + β₁ż_k + β₀ż_{k−1})

is applied to the field that the input of the current step induces in z = Φ(ξ),
ż = V(ξ, μ_k) = DΦ(ξ)(F(ξ) + G(ξ)μ_k) (see :mod:`fldisc.schemes._linear_side`), *with μ_k at every
point it samples*: for μ held over the step this is the method applied to the autonomous field
F + Gμ_k, so its order is that of the method as an integrator. The scheme is not a map on the
state space of the system: it is a one-step map of the augmented state X_k = (ξ_{k−1}, ξ_k),

    (ξ_{k−1}, ξ_k) ↦ (ξ_k, ξ_{k+1}),   input μ_k,

a :class:`TwoStepScheme` (a :class:`~fldisc.schemes.DiscreteSystem` over a carrier system on the
doubled state). In the chart ψ = (Φ, Φ) it is explicit when β₂ = 0 (Adams–Bashforth), which is
what :func:`fldisc.grizzle_test` needs.

**The discrete feedback.** With v̄(ξ, μ) = Γ(ξ)μ + b(ξ) the new input that μ is at ξ, the
right-hand side is h(A Σβ_j z_j + B Σβ_j v̄(ξ_j, μ_k)). The feedback that solves
Σβ_j v̄(ξ_j, μ_k) = σv_k, σ = Σβ_j, i.e. μ_k = M⁻¹(σv_k − Σβ_j b(ξ_j)) with M = Σβ_jΓ(ξ_j) (for
β₂ ≠ 0, ξ_{k+1} = Φ⁻¹(z_{k+1}) with z_{k+1} from the linear recursion), makes the closed loop
the linear system Z_{k+1} = 𝔄Z_k + 𝔅v_k on Z_k = (z_{k−1}, z_k):

    𝔄 = [[0, I], [P(−α₀I + hβ₀A), P(−α₁I + hβ₁A)]],   𝔅 = [[0], [σhPB]],   P = (α₂I − hβ₂A)⁻¹.

M is invertible near the diagonal ξ_{k−1} = ξ_k (where it is σΓ(ξ_k)).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from ..errors import DimensionError, InvalidInputError, NonFiniteError, SingularPointError
from ..linearization import gain_array
from ..systems import ControlAffineSystem
from ._linear_side import ChainInput, CompiledLinearForm, require_lifting, subs_vector, velocity
from .discrete import DiscreteSystem, SchemeNumeric, check_step, suffixed
from .multistep_checks import TwoStepChecks

#: The two-step methods by name: (α₀, α₁, α₂), (β₀, β₁, β₂) for the points (k−1, k, k+1).
TWO_STEP_METHODS = {
    "AB2": ((0, -1, 1), (sp.Rational(-1, 2), sp.Rational(3, 2), 0)),
    "BDF2": ((sp.Rational(1, 3), sp.Rational(-4, 3), 1), (0, 0, sp.Rational(2, 3))),
}



def _carrier(system: ControlAffineSystem, prev) -> ControlAffineSystem:
    """The system whose states are (ξ_prev, ξ): ξ flows, ξ_prev is a memory (dξ_prev/dt = 0).
    It only carries the symbols and the parameters of the augmented scheme."""
    n, m = system.n, system.m
    return ControlAffineSystem(x=tuple(prev) + system.x, f=sp.Matrix.vstack(sp.zeros(n, 1), sp.Matrix(system.f)),
                               g=sp.Matrix.vstack(sp.zeros(n, m), sp.Matrix(system.g)), u=system.u,
                               params=system.params, name=f"{system.name} with its previous state")


class TwoStepScheme(TwoStepChecks, CompiledLinearForm, DiscreteSystem):
    """A linear two-step method in z = Φ(ξ), lifted back: a one-step map of the augmented state
    X_k = (ξ_{k−1}, ξ_k) with input μ_k (see the module docstring). Built by
    :func:`lifted_two_step`.

    Parameters
    ----------
    base : ControlAffineSystem
        The system discretized.
    lin : Linearization
        Its linearization.
    method : {"AB2", "BDF2"}
    hs : sympy Symbol
        The step symbol.
    hv : float or None
        The numeric step.
    name : str

    Attributes
    ----------
    base, lift : the system and its linearization
    method : str
    alpha, beta : tuples
        The coefficients (α₀, α₁, α₂), (β₀, β₁, β₂) for the points k−1, k, k+1.
    linear_form : (sympy ImmutableMatrix, sympy ImmutableMatrix)
        (𝔄, 𝔅) in the step symbol.
    n_base : int
        n, the dimension of the system; the scheme's own ``n`` is 2n.
    prev : tuple of sympy Symbols
        The symbols of ξ_{k−1} (the first n of ``x``).

    Notes
    -----
    The other attributes are those of :class:`~fldisc.schemes.DiscreteSystem`: ``x`` are the 2n
    augmented states and ``system`` the carrier system on them.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> bdf2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "BDF2", 0.01)
    >>> bdf2.method, bdf2.n, bdf2.n_base, bdf2.is_implicit
    ('BDF2', 10, 5, True)
    """

    def __init__(self, base, lin, method, hs, hv, name):
        self.base, self.lift, self.method = base, lin, method
        (a0, a1, a2), (b0, b1, b2) = TWO_STEP_METHODS[method]
        self.alpha, self.beta = (a0, a1, a2), (b0, b1, b2)
        n = base.n
        taken = base.symbol_names | {hs.name} | {s.name for s in lin.v + lin.z}
        prev = suffixed(base.x, "_prev", taken)
        carrier = _carrier(base, prev)
        xi = sp.Matrix(base.x)
        V = velocity(lin)
        phi = sp.Matrix(lin.phi)
        x_next = suffixed(carrier.x, "_next", carrier.symbol_names | taken)
        c_next = sp.Matrix(x_next[n:])
        at_prev = lambda e: subs_vector(e, base.x, prev)  # noqa: E731
        at_next = lambda e: subs_vector(e, base.x, c_next)  # noqa: E731
        right = hs * (b1 * V + b0 * at_prev(V))
        known = a1 * phi + a0 * at_prev(phi)
        residual = sp.Matrix.vstack(sp.Matrix(x_next[:n]) - xi,
                                    a2 * at_next(phi) + known - right - hs * b2 * at_next(V))
        self._chart = None
        if b2 == 0:
            self._chart = (sp.ImmutableMatrix(sp.Matrix.vstack(phi, (right - known) / a2)),
                           sp.ImmutableMatrix(sp.Matrix.vstack(at_prev(phi), phi)))
        self.linear_form = self._linear_form(lin, hs)
        guess = sp.Matrix.vstack(xi, xi + hs * sp.Matrix(base.rhs))
        self.n_base = n
        self.prev = prev
        super().__init__(carrier, hs, residual=residual, x_next=x_next, guess=guess, h_value=hv, name=name)

    def _linear_form(self, lin, hs):
        (a0, a1, a2), (b0, b1, b2) = self.alpha, self.beta
        A, B = sp.Matrix(lin.A), sp.Matrix(lin.B)
        n = A.rows
        I = sp.eye(n)
        P = (a2 * I - hs * b2 * A).inv()
        top = sp.Matrix.hstack(sp.zeros(n), I)
        bottom = sp.Matrix.hstack(P * (-a0 * I + hs * b0 * A), P * (-a1 * I + hs * b1 * A))
        sigma = b0 + b1 + b2
        frakA = sp.Matrix.vstack(top, bottom).applyfunc(sp.expand)
        frakB = sp.Matrix.vstack(sp.zeros(n, B.cols), sigma * hs * P * B).applyfunc(sp.expand)
        return sp.ImmutableMatrix(frakA), sp.ImmutableMatrix(frakB)

    @property
    def is_two_step(self) -> bool:
        """True: the state is the augmented (ξ_{k−1}, ξ_k) (simulation helpers test for it)."""
        return True

    @property
    def chart_form(self):
        """(Q, ψ) with ψ(X_{k+1}) = Q(X_k, μ_k), ψ = (Φ, Φ): for the explicit methods (β₂ = 0);
        None for the implicit ones."""
        return self._chart

    @property
    def sigma(self):
        """σ = β₀ + β₁ + β₂."""
        return sum(self.beta)

    # --- numeric side ------------------------------------------------------------------------
    @cached_property
    def _chain(self) -> ChainInput:
        return ChainInput(self.lift)

    def linear_matrices(self, h=None) -> tuple[np.ndarray, np.ndarray]:
        """(𝔄, 𝔅) as float arrays at the step ``h``.

        Parameters
        ----------
        h : float, optional
            The step (default: the scheme's numeric step).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            𝔄 of shape (2n, 2n) and 𝔅 of shape (2n, m).

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> A, B = ab2.linear_matrices()
        >>> A.shape, B.shape, float(B[7, 0])
        ((10, 10), (10, 2), 0.01)
        """
        return self._linear_matrices(h)

    def _split(self, X, owner):
        X = np.asarray(X, dtype=float)
        if X.shape != (2 * self.n_base,):
            raise DimensionError(f"{self.name}: {owner}: the augmented state (ξ_(k−1), ξ_k) has shape "
                                 f"{X.shape}, expected ({2 * self.n_base},)")
        if not np.all(np.isfinite(X)):
            raise NonFiniteError(f"{self.name}: {owner}: the augmented state {X.tolist()} is not finite")
        return X[:self.n_base], X[self.n_base:]

    def feedback(self, X, v, h=None, params=None) -> np.ndarray:
        """μ_k with Σβ_j v̄(ξ_j, μ_k) = σv_k: the input that makes Z_{k+1} = 𝔄Z_k + 𝔅v_k exactly.

        For an implicit method ξ_{k+1} = Φ⁻¹(z_{k+1}) is found by Newton's method from ξ_k.

        Parameters
        ----------
        X : array-like, (2n,)
            The augmented state (ξ_{k−1}, ξ_k).
        v : array-like, (m,)
            The new input.
        h : float, optional
            The step (needed by an implicit method; default: the scheme's).
        params : mapping, optional
            Parameter values.

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        DimensionError, NonFiniteError
            For X or v of the wrong shape or not finite.
        SingularPointError
            When a point is on the singular set, or Σβ_jΓ(ξ_j) is singular (X far from the diagonal).

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> X, v = np.r_[ex.x0, ex.x0], [0.5, -1.0]       # on the diagonal it is the law at ξ_k
        >>> bool(np.allclose(ab2.feedback(X, v), ab2.paper_feedback(X, v)))
        True
        """
        prev, cur = self._split(X, "feedback")
        v = np.asarray(v, dtype=float)
        if v.shape != (self.m,) or not np.all(np.isfinite(v)):
            raise DimensionError(f"{self.name}: feedback: v must be {self.m} finite numbers, got {v.tolist()}")
        hv = self.step_size(h) if self.is_implicit or h is not None else None
        return self.numeric(params, hv).feedback(np.concatenate([prev, cur]), v)

    @property
    def is_implicit(self) -> bool:
        """Whether the method samples the field at ξ_{k+1} (β₂ ≠ 0, e.g. BDF2)."""
        return self.beta[2] != 0

    def paper_feedback(self, X, v, params=None) -> np.ndarray:
        """μ_k = α̃(ξ_k) + β̃(ξ_k)v_k, the continuous-time law at the current state (not exact for a
        two-step scheme: see :meth:`verify` with ``feedback="paper"``).

        Parameters
        ----------
        X : array-like, (2n,)
        v : array-like, (m,)
        params : mapping, optional

        Returns
        -------
        numpy.ndarray, (m,)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> ab2.paper_feedback(np.r_[ex.x0, ex.x0], [0.0, 0.0]).shape
        (2,)
        """
        _, cur = self._split(X, "paper_feedback")
        return self.numeric(params).paper_feedback(cur, np.asarray(v, float))

    def start(self, xi0, mu0, h=None, params=None) -> np.ndarray:
        """The augmented initial state (ξ_{−1}, ξ_0).

        ξ_{−1} is one lifted Euler step backwards from ξ_0 with μ_0 held,
        Φ(ξ_{−1}) = Φ(ξ_0) − hV(ξ_0, μ_0) (Newton on Φ from ξ_0). Its error is O(h²), which keeps a
        method of order two of order two.

        Parameters
        ----------
        xi0 : array-like, (n,)
        mu0 : array-like, (m,)
            The input of the first step (e.g. the controller at ξ_0).
        h : float, optional
            The step of the run (default: the scheme's).
        params : mapping, optional

        Returns
        -------
        numpy.ndarray, (2n,)

        Raises
        ------
        DimensionError, NonFiniteError
            For ξ_0 or μ_0 of the wrong shape or not finite.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> X0 = ab2.start(ex.x0, ex.controller(ex.x0))
        >>> X0.shape, bool(np.allclose(X0[5:], ex.x0))
        ((10,), True)
        """
        n = self.n_base
        xi0, mu0 = np.asarray(xi0, float), np.asarray(mu0, float)
        if xi0.shape != (n,) or mu0.shape != (self.m,):
            raise DimensionError(f"{self.name}: start: ξ_0 of shape {xi0.shape} and μ_0 of shape {mu0.shape}, "
                                 f"expected ({n},) and ({self.m},)")
        if not (np.all(np.isfinite(xi0)) and np.all(np.isfinite(mu0))):
            raise NonFiniteError(f"{self.name}: start: ξ_0 = {xi0.tolist()}, μ_0 = {mu0.tolist()} is not finite")
        num = self.numeric(params, self.step_size(h))
        return num.start(xi0, mu0)

    def on_current(self, controller):
        """The controller ξ ↦ μ applied to the current state of the augmented state.

        Parameters
        ----------
        controller : callable ξ ↦ μ
            E.g. an Example's ``controller``.

        Returns
        -------
        callable X_k ↦ controller(ξ_k)
            For :func:`fldisc.simulate`, which then runs its honest loop.

        Raises
        ------
        InvalidInputError
            When ``controller`` is not callable.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> X0 = ab2.start(ex.x0, ex.controller(ex.x0))
        >>> fd.simulate(ab2, X0, ab2.on_current(ex.controller), T=0.05).x.shape
        (6, 10)
        """
        if not callable(controller):
            raise InvalidInputError(f"{self.name}: on_current needs a callable ξ ↦ μ, got {controller!r}")
        n = self.n_base
        return lambda X: controller(np.asarray(X, float)[n:])

    def linear_law(self, K, h=None, params=None):
        """v_k = Kz_k through this scheme's discrete feedback.

        Parameters
        ----------
        K : array-like, (m, n)
            The gain.
        h : float, optional
            The step of the loop (an implicit method needs it; default: the scheme's).
        params : mapping, optional

        Returns
        -------
        callable X_k ↦ μ_k
            Under it the closed loop is Z_{k+1} = (𝔄 + 𝔅[0 K])Z_k exactly.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> law = ab2.linear_law(ex.controller.K)
        >>> law(ab2.start(ex.x0, ex.controller(ex.x0))).shape
        (2,)
        """
        K = gain_array(K, self.m, self.n_base, f"{self.name}: linear_law")
        hv = self.step_size(h) if self.is_implicit or h is not None else None
        num, n = self.numeric(params, hv), self.n_base

        def law(X):
            X = np.asarray(X, float)
            return num.feedback(X, K @ num.lift.phi(X[n:]))
        return law

    def current(self, x) -> np.ndarray:
        """The ξ_k block of augmented states.

        Parameters
        ----------
        x : array-like (…, 2n) or Trajectory
            Augmented states (the last axis), or a Trajectory of this scheme.

        Returns
        -------
        numpy.ndarray (…, n)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> ab2.current(np.arange(10.0)).tolist()
        [5.0, 6.0, 7.0, 8.0, 9.0]
        """
        x = getattr(x, "x", x)
        return np.asarray(x)[..., self.n_base:]

    @property
    def numeric_type(self) -> type:
        """:class:`TwoStepNumeric`: the step with the two-step feedback."""
        return TwoStepNumeric

    def __repr__(self) -> str:
        return f"TwoStepScheme({self.method}, {self.base.name!r}, n={self.n_base}, m={self.m})"


class TwoStepNumeric(SchemeNumeric):
    """A lifted two-step scheme bound to parameter values and a step: the step of the augmented
    state X_k = (ξ_{k−1}, ξ_k), its start and the two-step feedback.

    Get it from :meth:`TwoStepScheme.numeric <DiscreteSystem.numeric>`; the arguments are float
    arrays of the right shape, not checked.

    Parameters
    ----------
    scheme : TwoStepScheme
    values : tuple of float
    h : float or None
        The step (None: a symbolic step; the explicit methods' feedback needs none).

    Attributes
    ----------
    lift : LinearizationNumeric
        The linearization of the base system bound to the same parameter values.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> num = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01).numeric()
    >>> X0 = num.start(ex.x0, np.zeros(2))
    >>> num.step(X0, num.feedback(X0, np.zeros(2))).shape
    (10,)
    """

    def __init__(self, scheme: TwoStepScheme, values, h):
        self.lift = scheme.lift.numeric(values.as_dict())
        super().__init__(scheme, values, h)

    def start(self, xi0, mu0) -> np.ndarray:
        """(ξ_{−1}, ξ_0) with Φ(ξ_{−1}) = Φ(ξ_0) − hV(ξ_0, μ_0) (Newton on Φ from ξ_0).

        Parameters
        ----------
        xi0 : numpy.ndarray, (n,)
        mu0 : numpy.ndarray, (m,)

        Returns
        -------
        numpy.ndarray, (2n,)

        Raises
        ------
        StepSizeError
            When the step is symbolic and no h was given.
        SingularPointError, DomainError, ConvergenceError
            When ξ_0 is not regular or Newton's method fails.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01).numeric()
        >>> bool(np.allclose(num.start(ex.x0, np.zeros(2))[5:], ex.x0))
        True
        """
        self._need_h()
        lin, lift = self.scheme.lift, self.lift
        lift.check_regular(xi0)
        z0 = lift.phi(xi0)
        psi = self.scheme._chain.psi(xi0, mu0, self.values)
        back = z0 - self.h * (np.array(lin.A, float) @ z0 + np.array(lin.B, float) @ psi)
        return np.concatenate([lift.inverse(back, xi0), xi0])

    def feedback(self, X, v) -> np.ndarray:
        """μ_k with Σβ_j v̄(ξ_j, μ_k) = σv_k: Z_{k+1} = 𝔄Z_k + 𝔅v_k exactly.

        Parameters
        ----------
        X : numpy.ndarray, (2n,)
            The augmented state (ξ_{k−1}, ξ_k).
        v : numpy.ndarray, (m,)

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When a point is not regular, or Σβ_jΓ(ξ_j) is singular.
        StepSizeError
            For an implicit method without a numeric step.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01).numeric()
        >>> X, v = np.r_[ex.x0, ex.x0], np.array([0.5, -1.0])
        >>> bool(np.allclose(num.feedback(X, v), num.paper_feedback(ex.x0, v)))
        True
        """
        d, lift, n = self.scheme, self.lift, self.scheme.n_base
        prev, cur = X[:n], X[n:]
        b0, b1, b2 = (float(b) for b in d.beta)
        points = [(b0, prev), (b1, cur)]
        if b2 != 0:
            self._need_h()
            A, B = d.linear_matrices(self.h)
            Z = np.concatenate([lift.phi(prev), lift.phi(cur)])
            points.append((b2, lift.inverse((A @ Z + B @ v)[n:], cur)))
        for _, p in points:
            lift.check_regular(p)
        ch, pv = d._chain, self.values
        M = sum(b * ch.gamma(p, pv) for b, p in points if b != 0)
        rhs = float(d.sigma) * v - sum(b * ch.drift(p, pv)[:, 0] for b, p in points if b != 0)
        try:
            return np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            raise SingularPointError(f"{d.name}: Σβ_jΓ(ξ_j) is singular at ξ_(k−1) = {prev.tolist()}, "
                                     f"ξ_k = {cur.tolist()}: the augmented state is too far from the diagonal")

    def paper_feedback(self, cur, v) -> np.ndarray:
        """μ_k = α̃(ξ_k) + β̃(ξ_k)v_k at the current state ξ_k (not exact for a two-step scheme).

        Parameters
        ----------
        cur : numpy.ndarray, (n,)
            ξ_k.
        v : numpy.ndarray, (m,)

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k is not regular.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01).numeric()
        >>> num.paper_feedback(ex.x0, np.zeros(2)).tolist()
        [0.0, 0.0]
        """
        self.lift.check_regular(cur)
        return self.lift.feedback(cur, v)


def lifted_two_step(system: ControlAffineSystem, lin, method: str, h) -> TwoStepScheme:
    """The linear two-step method ``method`` ("AB2": Adams–Bashforth, explicit; "BDF2": backward
    differentiation, implicit) applied in z = Φ(ξ) to the field of the held input and lifted
    back: a :class:`TwoStepScheme` on the augmented state (ξ_{k−1}, ξ_k).

    For AB2: Φ(ξ_{k+1}) = Φ(ξ_k) + h(3/2·V(ξ_k, μ_k) − 1/2·V(ξ_{k−1}, μ_k)),
    V(ξ, μ) = DΦ(ξ)(F(ξ) + G(ξ)μ).

    Parameters
    ----------
    system : ControlAffineSystem
    lin : Linearization
        A linearization of ``system`` (``linearize_by_outputs``).
    method : {"AB2", "BDF2"}
    h : positive sympy Symbol or positive number

    Returns
    -------
    TwoStepScheme
        Its ``chart_form`` is None for BDF2 (implicit in every chart).

    Raises
    ------
    InvalidInputError
        When ``system`` or ``lin`` is not of the right kind, ``lin`` is of another system, or
        ``method`` is unknown.
    StepSizeError, SymbolClashError
        For a bad step.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
    >>> ab2.n, ab2.m, ab2.chart_form is not None
    (10, 2, True)
    >>> X0 = ab2.start(ex.x0, ex.controller(ex.x0))
    >>> bool(np.allclose(X0[5:], ex.x0))
    True
    """
    system, lin = require_lifting(system, lin, "lifted_two_step")
    if not isinstance(method, str) or method not in TWO_STEP_METHODS:
        raise InvalidInputError(f"lifted_two_step: method must be one of {tuple(TWO_STEP_METHODS)}, got {method!r}")
    hs, hv = check_step(h, "lifted_two_step", system.symbol_names | {s.name for s in lin.v + lin.z})
    name = f"lifted {method} scheme of {system.name}"
    return TwoStepScheme(system, lin, method, hs, hv, name)


__all__ = ["TWO_STEP_METHODS", "TwoStepScheme", "lifted_two_step"]

"""The feedback-linearizable scheme of the main theorem and its certificate (paper:
``main_result``, ``ex1_disc_nonlin``, ``ex1_dlin``).

In z = Φ(ξ) and with the feedback μ_k = α(y_k) + β(y_k)v_k, *evaluated at the base point y_k*
(not at ξ_k unless θ = 0), the scheme induced by the lift of a θ-map is
z_{k+1} = A_h z_k + B_h v_k.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from .._params import param_point
from .._sym import as_count, residual_is_zero
from ..budget import Budget
from ..errors import ConvergenceError, DimensionError, DomainError, InvalidInputError, NonFiniteError, SingularPointError
from ..linearization.formulas import (FLOAT_CAVEAT, FLOAT_DIGITS, bound_text, check_at_points,
                                      field_identity_degree, grid_size, is_rational_data, numeric_matrix,
                                      schwartz_zippel)
from ..linearization import Linearization
from ..maps import AffineMap, DiscretizationMap, lift_map, require_discretization_map
from ..numeric import compile_matrix
from ..verdict import Verdict
from ._linear_side import subs_vector
from ..maps.base import require_map
from .base import induced_parts, linear_form, linear_form_numeric
from .discrete import DiscreteSystem, SchemeNumeric, check_step, step_value

#: The numeric certificate accepts a relative residual up to this.
CERTIFICATE_TOL = 1e-12


class FLScheme(DiscreteSystem):
    """The feedback-linearizable scheme of the main theorem (paper: ``main_result``).

    Extra attributes: ``linearization``, ``inner_map`` (R_Φ), ``lifted_map``, ``linear_form``
    = (A_h, B_h) in the step symbol, and the discrete linearizing feedback
    :meth:`feedback` (ξ_k, v_k) ↦ μ_k = α(y_k) + β(y_k)v_k, where the base point y_k solves
    Φ(y_k) = (I − θhA)⁻¹(Φ(ξ_k) + θhBv_k). For θ = 0 (forward map) y_k = ξ_k and the feedback is
    the paper's μ_k = α(ξ_k) + β(ξ_k)v_k; for θ ≠ 0 that formula is not exact (see
    :meth:`verify` with ``feedback="paper"``).

    Built by :func:`~fldisc.schemes.fl_discretization`, which checks the arguments.

    Parameters
    ----------
    system : ControlAffineSystem
        The (extended) system.
    lin : Linearization
    R : AffineMap
        R_Φ, the θ-map on the linear side.
    lifted : LiftedMap
        Its lift through Φ.
    hs : sympy Symbol
        The step symbol.
    hv : float or None
        The numeric step.
    parts : dict
        The induced scheme's parts (:func:`~fldisc.schemes.induced_parts` of ``lifted``).
    name : str

    Attributes
    ----------
    linearization : Linearization
    inner_map : AffineMap
    lifted_map : LiftedMap
    linear_form : tuple of sympy ImmutableMatrix
        (A_h, B_h) in the step symbol.
    theta : sympy number
        θ of the inner map.
    image_form : sympy ImmutableMatrix or None
        Φ(ξ_{k+1}) in (ξ_k, μ_k), for the forward map.

    See Also
    --------
    fldisc.fl_discretization : Builds it from a linearization, a map and a step.
    fldisc.grizzle_test : Feedback linearizability of the scheme as a discrete-time system.
    fldisc.simulate : Its closed loop.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> mid = fd.fl_discretization(ex.linearization, fd.midpoint_map(), 0.01)
    >>> mid.theta, mid.is_explicit, len(mid.unknowns)
    (1/2, False, 10)
    >>> mid.linear_form[1][:3, 0].T
    Matrix([[h**3/4, h**2/2, h]])
    """

    def __init__(self, system, lin, R, lifted, hs, hv, parts, name):
        self.linearization = lin
        self.inner_map = R
        self.lifted_map = lifted
        self._target = parts.pop("target", None)
        self.linear_form = linear_form(R, lin.A, lin.B, hs)
        guess = None
        if parts["aux"]:
            euler = sp.Matrix(system.x) + hs * system.rhs
            guess = sp.Matrix.vstack(euler, sp.Matrix(system.x) + R.theta * (euler - sp.Matrix(system.x)))
        super().__init__(system, hs, guess=guess, h_value=hv, name=name, **parts)

    @property
    def theta(self):
        """θ of the inner map R_Φ (0 forward, 1/2 midpoint, 1 backward)."""
        return self.inner_map.theta

    def linear_matrices(self, h=None) -> tuple[np.ndarray, np.ndarray]:
        """(A_h, B_h) as float arrays at the step ``h`` (default: the scheme's), from
        ``scipy.signal.cont2discrete`` (generalized bilinear transform, α = θ).

        Parameters
        ----------
        h : float, optional
            The step (default: ``h_value``).

        Returns
        -------
        A_h, B_h : numpy.ndarray
            (n, n) and (n, m).

        Raises
        ------
        StepSizeError
            When h is missing for a symbolic step, or is not positive and finite.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fwd = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)
        >>> Ah, Bh = fwd.linear_matrices()
        >>> Ah[:3, :3].tolist(), Bh[2].tolist()
        ([[1.0, 0.01, 0.0], [0.0, 1.0, 0.01], [0.0, 0.0, 1.0]], [0.01, 0.0])
        """
        lin = self.linearization
        return linear_form_numeric(float(self.theta), np.array(lin.A, float), np.array(lin.B, float),
                                   self.step_size(h))

    # --- the discrete feedback ----------------------------------------------------------------
    @cached_property
    def _base_z(self):
        """ζ(z_k, v_k) = (I − θhA)⁻¹(z_k + θhBv_k): Φ of the base point, compiled."""
        lin, hs = self.linearization, self.h
        M = (sp.eye(self.n) - self.theta * hs * sp.Matrix(lin.A)).inv()
        zeta = M * (sp.Matrix(lin.z) + self.theta * hs * sp.Matrix(lin.B) * sp.Matrix(lin.v))
        return compile_matrix(zeta.applyfunc(sp.expand), lin.z, lin.v, (hs,))

    def _xv(self, xi, v):
        xi, v = np.asarray(xi, dtype=float), np.asarray(v, dtype=float)
        if xi.shape != (self.n,) or v.shape != (self.m,):
            raise DimensionError(f"{self.name}: ξ of shape {xi.shape} and v of shape {v.shape}, expected "
                                 f"({self.n},) and ({self.m},)")
        if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(v))):
            raise NonFiniteError(f"{self.name}: ξ = {xi.tolist()}, v = {v.tolist()} is not finite")
        return xi, v

    @property
    def numeric_type(self) -> type:
        """:class:`FLSchemeNumeric`: the step with the discrete feedback."""
        return FLSchemeNumeric

    def base_point(self, xi, v, h=None, params=None) -> np.ndarray:
        """y_k = Φ⁻¹((I − θhA)⁻¹(Φ(ξ_k) + θhBv_k)), the point where the scheme evaluates F + Gμ
        (Newton on Φ from ξ_k: the branch of Φ⁻¹ continued from ξ_k).

        Parameters
        ----------
        xi : array-like, (n,)
            ξ_k.
        v : array-like, (m,)
            v_k.
        h : float, optional
            The step (default: ``h_value``).
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        numpy.ndarray, (n,)
            y_k (ξ_k itself for θ = 0).

        Raises
        ------
        DimensionError, NonFiniteError
            When ξ or v has the wrong shape or is not finite.
        SingularPointError, DomainError
            When ξ_k is not regular, or DΦ is singular along Newton's method.
        ConvergenceError
            When Newton's method for Φ⁻¹ does not converge.
        StepSizeError, ParameterError
            When h or ``params`` is missing or bad.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> mid = fd.fl_discretization(ex.linearization, fd.midpoint_map(), 0.01)
        >>> mid.base_point(ex.x0, [0.1, -0.2]).round(4).tolist()
        [0.5012, 0.2005, 0.1007, 0.2, -0.0009]
        """
        xi, v = self._xv(xi, v)
        return self.numeric(params, self.step_size(h)).base_point(xi, v)

    def feedback(self, xi, v, h=None, params=None) -> np.ndarray:
        """μ_k = α(y_k) + β(y_k)v_k: the input that makes z_{k+1} = A_h z_k + B_h v_k exactly.

        Parameters
        ----------
        xi : array-like, (n,)
            ξ_k.
        v : array-like, (m,)
            v_k.
        h : float, optional
            The step (default: ``h_value``).
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        numpy.ndarray, (m,)
            μ_k, with y_k from :meth:`base_point`.

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k or y_k is not a regular point.
        ConvergenceError
            When Newton's method for the base point does not converge.
        DimensionError, NonFiniteError, StepSizeError, ParameterError
            When an argument is malformed.

        Examples
        --------
        One step of the lifted midpoint scheme under this feedback lands exactly on
        A_h z_k + B_h v_k:

        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> lin = ex.linearization
        >>> mid = fd.fl_discretization(lin, fd.midpoint_map(), 0.01)
        >>> v = np.array([0.1, -0.2])
        >>> xi1 = mid.step(ex.x0, mid.feedback(ex.x0, v))
        >>> Ah, Bh = mid.linear_matrices()
        >>> bool(np.allclose(lin.phi_numeric(xi1), Ah @ lin.phi_numeric(ex.x0) + Bh @ v, rtol=0, atol=1e-12))
        True
        """
        xi, v = self._xv(xi, v)
        return self.numeric(params, self.step_size(h)).feedback(xi, v)

    def paper_feedback(self, xi, v, params=None) -> np.ndarray:
        """μ_k = α(ξ_k) + β(ξ_k)v_k, the feedback as the paper states it for every map.

        Exact (equal to :meth:`feedback`) only for the forward map.

        Parameters
        ----------
        xi : array-like, (n,)
            ξ_k.
        v : array-like, (m,)
            v_k.
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k is not a regular point.
        DimensionError, NonFiniteError, ParameterError
            When an argument is malformed.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fwd = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)
        >>> mid = fd.fl_discretization(ex.linearization, fd.midpoint_map(), 0.01)
        >>> v = [0.1, -0.2]
        >>> bool((fwd.paper_feedback(ex.x0, v) == fwd.feedback(ex.x0, v)).all())
        True
        >>> bool((mid.paper_feedback(ex.x0, v) == mid.feedback(ex.x0, v)).all())
        False
        """
        xi, v = self._xv(xi, v)
        return self.numeric(params).paper_feedback(xi, v)

    def explicit_form(self, at) -> sp.ImmutableMatrix | None:
        """For the forward map, ξ_{k+1} = Φ⁻¹(Φ(ξ_k) + h DΦ(ξ_k)(F + Gμ_k)) in closed form, on the
        branch of Φ⁻¹ through ``at`` (None when sympy finds no closed-form Φ⁻¹ or θ ≠ 0).

        Parameters
        ----------
        at : sequence of n numbers
            A state on the wanted branch of Φ⁻¹.

        Returns
        -------
        sympy ImmutableMatrix or None
            ξ_{k+1} in (ξ_k, μ_k, h).

        Raises
        ------
        SingularPointError
            When closed forms of Φ⁻¹ exist but none passes through ``at`` (forward map only).
        DimensionError, NonFiniteError, InvalidInputError
            When ``at`` is malformed (forward map only).

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fwd = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)
        >>> fwd.explicit_form(ex.x0)[1]
        h*(w*x4 + x3) + x2
        """
        if self._target is None:
            return None
        inv = self.linearization.inverse_expr(at)
        if inv is None:
            return None
        return sp.ImmutableMatrix(subs_vector(inv, self.linearization.z, self._target))

    @property
    def chart_form(self):
        """(Q, Φ) with Φ(ξ_{k+1}) = Q(ξ_k, μ_k), for the forward map; None otherwise.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fwd = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)
        >>> Q, psi = fwd.chart_form
        >>> psi == ex.linearization.phi, Q[1]
        (True, h*(w*x4 + x3) + x2)
        """
        if self._target is None:
            return None
        return sp.ImmutableMatrix(self._target), self.linearization.phi

    @property
    def image_form(self) -> sp.ImmutableMatrix | None:
        """Φ(ξ_{k+1}) as an expression in (ξ_k, μ_k), for the forward map (paper: ``ex1_disc_nonlin``)."""
        return None if self._target is None else sp.ImmutableMatrix(self._target)

    # --- the certificate ----------------------------------------------------------------------
    def verify(self, at=None, feedback=None, samples: int = 5, h_value: float | None = None,
               seed: int = 0, radius: float = 0.1, params=None, method: str = "numeric",
               points: int = 3, progress=None, timeout=None) -> Verdict:
        """Check that z_{k+1} = A_h z_k + B_h v_k under the discrete feedback.

        The claim rests on three identities, with μ = α(y) + β(y)v, X = F + Gμ and ζ = Φ(y):
        (i) the images of the lifted map along the field are P^i(y, hX) = ζ + c_i h DΦX
        (c_1 = a = −θ, c_2 = b = 1 − θ); (ii) DΦX = Aζ + Bv; (iii) eliminating ζ from
        z_k = ζ + a h(Aζ + Bv), z_{k+1} = ζ + b h(Aζ + Bv) gives z_{k+1} = A_h z_k + B_h v_k.
        (iii) is checked symbolically (it is linear algebra in z, v and h). With
        ``feedback=None``:

        - ``method="numeric"`` (default) checks (i) and (ii) together, P^i(y, hX) against
          ζ + c_i h(Aζ + Bv), at ``points`` random points of (y, v, h, the parameters unless
          ``params`` gives them): exactly for rational data, so that a "holds" is wrong with
          probability at most the Schwartz–Zippel bound the reason states; at 30 digits
          otherwise, with no bound claimed.
        - ``method="symbolic"`` proves (i) for a generic fibre vector and (ii) by
          :meth:`Linearization.verify` with ``method="symbolic"``.

        In both cases, and for every ``feedback``, one step is then solved numerically (Newton)
        at ``samples`` (≥ 1) random regular points ξ = ``at`` + ``radius``·N(0, I) (``at``
        defaults to the origin if it is regular, else a random regular point) with random
        standard-normal v and the feedback (ours, ``"paper"`` for μ_k = α(ξ_k) + β(ξ_k)v_k, or
        a callable (ξ, v) → μ) at the step ``h_value`` (default: the scheme's, else 0.01), and
        Φ(ξ_{k+1}) is compared with A_h Φ(ξ_k) + B_h v_k; it must agree to 1e-12 (relative to
        1 + max|Φ(ξ_{k+1})|). This floating-point part shows the claim at those steps to that
        tolerance, no more. ``params`` gives the parameter values (required for it when the
        system has parameters).

        Parameters
        ----------
        at : array-like, (n,), optional
            The centre of the sample points (must be regular).
        feedback : None, "paper" or callable, optional
            Which feedback to check (None: the scheme's own, with the identities above).
        samples : int, optional
            Number of numeric sample steps (default 5).
        h_value : float, optional
            The numeric step (default: the scheme's, else 0.01).
        seed : int, optional
            Seed of the sample points (default 0).
        radius : float, optional
            Standard deviation of the sample points around ``at`` (default 0.1).
        params : mapping, optional
            Values of the system's parameters (required when it has any).
        method : {"numeric", "symbolic"}, optional
            How the identities (i) and (ii) are checked (default "numeric").
        points : int, optional
            Number of random points for ``method="numeric"`` (default 3).
        progress : None, True, callable or Budget, optional
            Progress reports (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
        timeout : float, optional
            Seconds allowed; TimeLimitError names the step reached.

        Returns
        -------
        Verdict
            ``steps`` holds what the identities gave (for ``feedback=None``) and the worst
            numeric step residual; on failure the witness is the worst sample
            {"xi", "v", "h"}, or the failing point of an identity.

        Raises
        ------
        InvalidInputError
            When ``samples`` or ``points`` is not an integer ≥ 1, ``radius`` is not positive,
            ``method`` is unknown, or ``feedback`` is of another kind.
        SingularPointError
            When ``at`` is on the singular set, no regular centre is found, or too few regular
            sample points are found around it (up to 20·``samples`` draws).
        DomainError
            When ``at`` is outside the domain of Φ.
        DimensionError, NonFiniteError
            When ``at`` has the wrong shape or is not finite.
        StepSizeError, ParameterError
            When ``h_value`` or ``params`` is bad.
        UndecidedError
            When too few random points lie in the domain of the data.
        TimeLimitError
            When ``timeout`` runs out.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> s = fd.fl_discretization(ex.linearization, fd.midpoint_map(), 0.01)
        >>> v = s.verify(at=ex.x0)
        >>> bool(v), "Schwartz–Zippel" in v.reason
        (True, True)
        >>> bool(s.verify(at=ex.x0, method="symbolic"))
        True
        >>> bool(s.verify(at=ex.x0, feedback="paper"))
        False
        """
        owner = f"{self.name}: certificate"
        samples = as_count(samples, "samples", owner)
        points = as_count(points, "points", owner)
        if method not in ("numeric", "symbolic"):
            raise InvalidInputError(f"{owner}: method must be 'numeric' or 'symbolic', got {method!r}")
        hv = (self.h_value or 1e-2) if h_value is None else step_value(h_value, owner)
        num = self.numeric(params, hv)
        if isinstance(radius, bool) or not (isinstance(radius, (int, float)) and 0 < radius < np.inf):
            raise InvalidInputError(f"{self.name}: certificate radius must be a positive number, got {radius!r}")
        total = samples + (0 if feedback is not None else points + 2 if method == "numeric" else 3)
        with Budget(owner, progress, timeout, total=total) as budget:
            center = self._certificate_center(at, num.lin, seed)
            which, law = self._certificate_law(feedback)
            ident = None
            if feedback is None:
                ident = (self._symbolic_identities(budget) if method == "symbolic"
                         else self._identities_at_points(points, params, seed, budget))
                if not ident.holds:
                    return Verdict(False, f"{self.name}: with {which}, {ident.reason}",
                                   witness=ident.witness, steps=ident.steps)
            num_ok, worst, worst_point, skipped = self._numeric_certificate(
                center, law, samples, num, seed, radius, budget)
        steps = (ident.steps if ident else ()) + (("numeric: max relative |Φ(ξ⁺) − (A_h z + B_h v)|",
                                                    worst),)
        if num_ok:
            how = "" if ident is None else f"{ident.reason} and "
            skip = (f"; {skipped} sampled step(s) that Newton's method could not solve were skipped"
                    if skipped else "")
            return Verdict(True, f"{self.name}: with {which}, z_(k+1) = A_h z_k + B_h v_k holds {how}"
                                 f"numerically (max relative residual {worst:.1e} at {samples} points near "
                                 f"{np.round(center, 6).tolist()}, h = {hv:g}){skip}", steps=steps)
        return Verdict(False, f"{self.name}: with {which}, z_(k+1) ≠ A_h z_k + B_h v_k "
                              f"(max relative residual {worst:.1e})", witness=worst_point, steps=steps)

    def _linear_identity(self):
        """(iii): z_(k+1) − (A_h z_k + B_h v_k) after eliminating ζ, simplified (small)."""
        lin, R, hs = self.linearization, self.inner_map, self.h
        Z, V = sp.Matrix(lin.z), sp.Matrix(lin.v)
        lin_z = sp.Matrix(lin.A) * Z + sp.Matrix(lin.B) * V
        zk, zn = Z + R.a * hs * lin_z, Z + R.b * hs * lin_z
        Ah, Bh = self.linear_form
        return residual_is_zero(zn - (sp.Matrix(Ah) * zk + sp.Matrix(Bh) * V))

    def _symbolic_identities(self, budget) -> Verdict:
        lin, R = self.linearization, self.inner_map
        budget.step("(i) the images of the map on the linear side")
        Z = sp.Matrix([sp.Dummy(f"zeta{i}") for i in range(self.n)])
        W = sp.Matrix([sp.Dummy(f"w{i}") for i in range(self.n)])
        P1, P2 = R.images(Z, W)
        ok1, r1 = residual_is_zero(sp.Matrix.vstack(P1 - (Z + R.a * W), P2 - (Z + R.b * W)))
        budget.step("(ii) DΦ(F + Gμ) = AΦ + Bv, symbolically")
        closed = lin.verify(method="symbolic", progress=budget)
        budget.step("(iii) eliminating ζ")
        ok3, r3 = self._linear_identity()
        steps = (("symbolic: P^i(ζ, w) − (ζ + c_i w)", r1), ("symbolic: " + closed.reason, closed.steps),
                 ("symbolic: z_(k+1) − (A_h z_k + B_h v_k) after eliminating ζ", r3))
        holds = ok1 and bool(closed) and ok3
        return Verdict(holds, "symbolically" if holds else "an identity (i)–(iii) does not simplify to zero",
                       witness=None if holds else steps, steps=steps)

    def _identities_at_points(self, points, params, seed, budget) -> Verdict:
        lin, R, system, hs = self.linearization, self.inner_map, self.system, self.h
        pp = param_point(system.params, params, f"{self.name}: certificate")
        X = system.f + system.g * lin.feedback
        parts = [lin.phi, lin.jacobian, X]
        free = tuple(system.x) + tuple(p for p in system.params if p not in pp) + tuple(lin.v) + (hs,)
        A, B = sp.Matrix(lin.A), sp.Matrix(lin.B)

        def evaluate(point):
            full = {**pp, **point}
            full[hs] = abs(full[hs]) if not hs.is_positive else full[hs]
            vals = [numeric_matrix(M, full) for M in parts]
            if any(m is None for m in vals):
                return None
            zeta, J, Xv = (sp.Matrix([[e if isinstance(e, sp.Rational) else sp.Float(e, FLOAT_DIGITS + 5)
                                       for e in row] for row in m]) for m in vals)
            h, v = full[hs], sp.Matrix([full[q] for q in lin.v])
            P1, P2 = R.images(zeta, h * J * Xv)
            target = h * (A * zeta + B * v)
            lhs = list(P1) + list(P2)
            rhs = list(zeta + R.a * target) + list(zeta + R.b * target)
            return lhs, rhs

        budget.step("(i)–(ii) the images along the field at random points")
        rational = is_rational_data(list(X) + list(lin.phi), tuple(system.x) + tuple(system.params)
                                    + tuple(lin.v))
        check = check_at_points(evaluate, free, points, seed, budget, "P^i(y, hX) − (ζ + c_i h(Aζ + Bv))",
                                small=not rational)
        budget.step("(iii) eliminating ζ")
        ok3, r3 = self._linear_identity()
        steps = (("numeric: max relative |P^i(y, hX) − (ζ + c_i h(Aζ + Bv))|", check.worst),
                 ("symbolic: z_(k+1) − (A_h z_k + B_h v_k) after eliminating ζ", r3))
        if not check.holds:
            how = "exactly" if check.exact else "in 30-digit floating point"
            return Verdict(False, f"P^i(y, hX) ≠ ζ + c_i h(Aζ + Bv) at a random point (computed {how}, "
                                  f"relative residual {check.worst:.1e})", witness=check.witness, steps=steps)
        if not ok3:
            return Verdict(False, "z_(k+1) − (A_h z_k + B_h v_k) does not vanish after eliminating ζ",
                           witness=r3, steps=steps)
        if check.exact and rational:
            d = field_identity_degree(lin.jacobian, X, lin.phi, free)
            degree = d.num + 1  # the residual is c_i·h times DΦX − (AΦ + Bv)
            tail = bound_text(schwartz_zippel(degree, d.den, check.points, grid_size(free)), degree,
                              check.points)
        else:
            tail = FLOAT_CAVEAT
        where = " at the given parameter values" if pp else ""
        return Verdict(True, f"at {check.points} random points{where} for the images P^i(y, hX) = "
                             f"ζ + c_i h(Aζ + Bv) ({tail}; eliminating ζ gives A_h, B_h symbolically)",
                       steps=steps)

    @staticmethod
    def _regular(lin, x) -> bool:
        try:
            lin.check_regular(x)
            return True
        except (SingularPointError, DomainError):
            return False

    def _certificate_center(self, at, lin, seed) -> np.ndarray:
        if at is not None:
            center = np.asarray(at, dtype=float)
            if center.shape != (self.n,):
                raise DimensionError(f"{self.name}: certificate at has shape {center.shape}, expected ({self.n},)")
            if not np.all(np.isfinite(center)):
                raise NonFiniteError(f"{self.name}: certificate at = {center.tolist()} is not finite")
            lin.check_regular(center)
            return center
        rng = np.random.default_rng(seed + 1)
        for c in [np.zeros(self.n)] + [rng.uniform(0.2, 1.0, self.n) * rng.choice([-1, 1], self.n)
                                      for _ in range(50)]:
            if self._regular(lin, c):
                return c
        raise SingularPointError(f"{self.name}: no regular point found for the certificate; pass at=")

    def _certificate_law(self, feedback):
        """(label, law (num, ξ, v) ↦ μ) for the feedback a certificate is asked to check."""
        if feedback is None:
            return "μ = α(y_k) + β(y_k)v_k", lambda num, xi, v: num.feedback(xi, v)
        if isinstance(feedback, str) and feedback == "paper":
            return "the paper's μ = α(ξ_k) + β(ξ_k)v_k", lambda num, xi, v: num.paper_feedback(xi, v)
        if callable(feedback):
            return "the given feedback", lambda num, xi, v: np.asarray(feedback(xi, v), dtype=float)
        raise InvalidInputError(f"{self.name}: feedback must be None, 'paper' or a callable (ξ, v) → μ, "
                                f"got {feedback!r}")

    def _numeric_certificate(self, center, law, samples, num, seed, radius, budget):
        lin, hv = num.lin, num.h
        rng = np.random.default_rng(seed)
        Ah, Bh = self.linear_matrices(hv)
        worst, worst_point, done, skipped = 0.0, None, 0, 0
        for _ in range(20 * samples):
            if done == samples:
                break
            xi = center + radius * rng.standard_normal(self.n)
            v = rng.standard_normal(self.m)
            if not self._regular(lin, xi):
                continue
            try:
                with np.errstate(all="ignore"):
                    mu = law(num, xi, v)
            except (SingularPointError, DomainError, ConvergenceError):
                continue
            budget.step(f"one step at sample {done + 1} of {samples}")
            try:
                with np.errstate(all="ignore"):  # a diverging Newton is caught just below
                    xn = num.step(xi, mu)
                    zn = lin.phi(xn)
            except (SingularPointError, DomainError, ConvergenceError):
                skipped += 1  # the step has no solution Newton finds: no evidence either way
                continue
            if not np.all(np.isfinite(zn)):
                skipped += 1
                continue
            z = lin.phi(xi)
            err = float(np.max(np.abs(zn - (Ah @ z + Bh @ v))) / (1 + np.max(np.abs(zn))))
            done += 1
            if err >= worst:
                worst, worst_point = err, {"xi": xi, "v": v, "h": hv}
        if done < samples:
            raise SingularPointError(f"{self.name}: too few regular sample points near {center.tolist()} "
                                     f"(radius {radius}) where one step can be solved ({skipped} "
                                     f"steps failed); pass a smaller radius, h_value or another at=")
        return worst <= CERTIFICATE_TOL, worst, worst_point, skipped



def fl_discretization(lin, R: DiscretizationMap, h, progress=None, timeout=None) -> FLScheme:
    """The scheme of the main theorem: the scheme induced on ``lin.system`` by the lift
    (Φ⁻¹ × Φ⁻¹)∘R∘TΦ of the θ-family map R on the linear coordinates of ``lin`` (an
    :class:`~fldisc.schemes.FLScheme`).

    For the forward map it is ξ_{k+1} = Φ⁻¹(Φ(ξ_k) + h DΦ(ξ_k)(F(ξ_k) + G(ξ_k)μ_k))
    (paper: ``ex1_disc_nonlin``), solved numerically for ξ_{k+1} by Newton on Φ.

    Parameters
    ----------
    lin : Linearization
        A linearization of the (extended) system dξ/dt = F + Gμ (gives the system, Φ, α, β, A,
        B).
    R : AffineMap
        The θ-family map on the linear side (forward, backward, midpoint, ``theta_map``).
    h : sympy Symbol or float
        A positive symbol (kept) or a positive number.
    progress : None, True, callable or Budget, optional
        Progress reports (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
    timeout : float, optional
        Seconds allowed; TimeLimitError names the step reached.

    Returns
    -------
    FLScheme
        In z = Φ(ξ) and with its discrete feedback, z_{k+1} = A_h z_k + B_h v_k (see
        :meth:`FLScheme.verify`).

    Raises
    ------
    InvalidInputError
        When ``lin`` is not a Linearization, or R is not an :class:`~fldisc.maps.AffineMap`.
    NotADiscretizationMapError
        When R violates an axiom.
    StepSizeError, SymbolClashError
        When h is not a valid step, or its symbol is one of the system's (or v, z).
    TimeLimitError
        When ``timeout`` runs out.

    See Also
    --------
    fldisc.lift_map : The lift of a discretization map through Φ.
    fldisc.euler_discretization : The explicit Euler scheme of a system.
    fldisc.induced_scheme : The scheme a discretization map induces.
    fldisc.grizzle_test : Feedback linearizability of a discrete-time system (Grizzle).
    fldisc.simulate : The closed loop of a scheme.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> scheme = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), 0.01)
    >>> bool(scheme.verify(at=ex.x0))
    True
    """
    if not isinstance(lin, Linearization):
        raise InvalidInputError(f"fl_discretization: expected a Linearization as the first argument, got "
                                f"{type(lin).__name__}")
    require_map(R, "fl_discretization")
    system = lin.system
    if not isinstance(R, AffineMap):
        raise InvalidInputError(
            f"fl_discretization: the main theorem needs a map on the linear side whose induced "
            f"scheme of dz/dt = Az + Bv is linear; fldisc builds it for the θ-family "
            f"(forward, backward, midpoint, theta_map), not for {R!r}")
    with Budget(f"fl_discretization ({system.name})", progress, timeout, total=3) as budget:
        budget.step(f"checking the {R.name}")
        require_discretization_map(R, system.n)
        hs, hv = check_step(h, "fl_discretization", system.symbol_names | {s.name for s in lin.v + lin.z})
        lifted = lift_map(R, lin)
        budget.step("the scheme the lifted map induces")
        parts = induced_parts(system, lifted, hs)
        budget.step("the scheme's linear form")
        name = f"FL scheme of {system.name} ({R.name} lifted through Φ)"
        return FLScheme(system, lin, R, lifted, hs, hv, parts, name)


class FLSchemeNumeric(SchemeNumeric):
    """An FL scheme bound to parameter values and a step: the step, and the discrete feedback
    μ_k = α(y_k) + β(y_k)v_k with its base point y_k.

    Get it from :meth:`FLScheme.numeric <DiscreteSystem.numeric>`. As for
    :class:`SchemeNumeric`, the arguments are float arrays of the right shape, not checked.

    Parameters
    ----------
    scheme : FLScheme
    values : tuple of float
    h : float or None

    Attributes
    ----------
    lin : LinearizationNumeric
        The scheme's linearization bound to the same parameter values.
    theta : float
        θ of the inner map.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> num = ex.scheme("lifted midpoint").numeric()
    >>> v = np.array([0.1, -0.2])
    >>> z1 = num.lin.phi(num.step(ex.x0, num.feedback(ex.x0, v)))
    >>> Ah, Bh = ex.scheme("lifted midpoint").linear_matrices()
    >>> bool(np.allclose(z1, Ah @ num.lin.phi(ex.x0) + Bh @ v, rtol=0, atol=1e-12))
    True
    """

    def __init__(self, scheme: FLScheme, values, h):
        self.lin = scheme.linearization.numeric(values.as_dict())
        self.theta = float(scheme.theta)
        super().__init__(scheme, values, h)

    def base_z(self, z, v) -> np.ndarray:
        """ζ = (I − θhA)⁻¹(z + θhBv): Φ of the base point.

        Parameters
        ----------
        z : numpy.ndarray, (n,)
            z_k = Φ(ξ_k).
        v : numpy.ndarray, (m,)
            v_k.

        Returns
        -------
        numpy.ndarray, (n,)

        Raises
        ------
        StepSizeError
            When the step is symbolic and no h was given.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> num = fd.examples.paper_example().scheme("lifted forward").numeric()
        >>> num.base_z(np.ones(5), np.ones(2)).tolist()        # θ = 0: ζ = z
        [1.0, 1.0, 1.0, 1.0, 1.0]
        """
        self._need_h()
        return self.scheme._base_z(z, v, self._hs)[:, 0]

    def base_point(self, xi, v) -> np.ndarray:
        """y_k = Φ⁻¹(ζ(Φ(ξ_k), v_k)) by Newton's method from ξ_k (ξ_k itself for θ = 0).

        Parameters
        ----------
        xi : numpy.ndarray, (n,)
            ξ_k.
        v : numpy.ndarray, (m,)
            v_k.

        Returns
        -------
        numpy.ndarray, (n,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k is not regular, or DΦ is singular along Newton's method.
        ConvergenceError
            When Newton's method does not converge.
        StepSizeError
            When the step is symbolic and no h was given.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.scheme("lifted midpoint").numeric()
        >>> num.base_point(ex.x0, np.array([0.1, -0.2])).round(4).tolist()
        [0.5012, 0.2005, 0.1007, 0.2, -0.0009]
        """
        if self.theta == 0:
            return xi
        return self.lin.inverse(self.base_z(self.lin.phi(xi), v), xi)

    def feedback(self, xi, v) -> np.ndarray:
        """μ_k = α(y_k) + β(y_k)v_k, the input that makes z_{k+1} = A_h z_k + B_h v_k.

        Parameters
        ----------
        xi : numpy.ndarray, (n,)
            ξ_k.
        v : numpy.ndarray, (m,)
            v_k.

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k or y_k is not a regular point.
        ConvergenceError
            When Newton's method for the base point does not converge.
        StepSizeError
            When the step is symbolic and no h was given.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.scheme("lifted forward").numeric()
        >>> v = np.array([0.1, -0.2])
        >>> bool(np.allclose(num.feedback(ex.x0, v), num.paper_feedback(ex.x0, v)))
        True
        """
        y = self.base_point(xi, v)
        self.lin.check_regular(y, "the base point y_k")
        return self.lin.feedback(y, v)

    def paper_feedback(self, xi, v) -> np.ndarray:
        """μ_k = α(ξ_k) + β(ξ_k)v_k, the feedback as the paper states it (exact for θ = 0 only).

        Parameters
        ----------
        xi : numpy.ndarray, (n,)
            ξ_k.
        v : numpy.ndarray, (m,)
            v_k.

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k is not a regular point.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.scheme("lifted midpoint").numeric().paper_feedback(ex.x0, np.zeros(2)).tolist()
        [0.0, 0.0]
        """
        self.lin.check_regular(xi)
        return self.lin.feedback(xi, v)

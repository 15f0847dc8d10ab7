"""The checks of a lifted two-step scheme: its local error as a model of the plant and its
certificate (the closed loop in Z = (z_{k−1}, z_k) is Z_{k+1} = 𝔄Z_k + 𝔅v_k). A mixin of
:class:`~fldisc.schemes.multistep.TwoStepScheme`, kept apart so that each file holds one idea."""

from __future__ import annotations

import numpy as np
import sympy as sp

from .._sym import as_count, residual_is_zero
from ..budget import Budget
from ..errors import DimensionError, DomainError, InvalidInputError, NonFiniteError, SingularPointError
from ..flows import exact_step
from ..verdict import Verdict
from ._linear_side import identity_check
from .discrete import step_value

#: The numeric certificate accepts a relative residual up to this.
CERTIFICATE_TOL = 1e-12


class TwoStepChecks:
    """local_error and certificate of a TwoStepScheme."""

    def local_error(self, xi0, mu, hs, params=None, mu_rate=None) -> np.ndarray:
        """‖ξ_1 − ξ(h)‖∞ for each h in ``hs``: one step with μ from exact states (ξ(−h), ξ_0),
        against the flow from ξ_0 with μ held over [0, h] (:func:`fldisc.flows.exact_step`).

        ξ(−h) is the exact state one step back: by default with μ held on [−h, 0] too (ξ(−h) by
        integrating backwards); with ``mu_rate`` = μ̇ the input of the previous step is
        μ − hμ̇, as in a closed loop whose input changes by O(h) from step to step (the
        zero-order hold then has a jump of hμ̇ at t = 0).

        Parameters
        ----------
        xi0 : array-like, (n,)
        mu : array-like, (m,)
            The input held over [0, h].
        hs : sequence of float
            The step sizes.
        params : mapping, optional
        mu_rate : array-like, (m,), optional
            μ̇: the previous step's input is μ − hμ̇ (default 0).

        Returns
        -------
        numpy.ndarray
            One max-norm error per step size.

        Raises
        ------
        DimensionError
            For ξ_0, μ or ``mu_rate`` of the wrong shape.
        StepSizeError
            For a step that is not a positive number.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> hs = 0.02 * 2.0 ** -np.arange(4)
        >>> round(fd.simulation.observed_order(ab2.local_error(ex.x0, [1.0, -0.5], hs), hs))
        3
        """
        xi0, mu = np.asarray(xi0, float), np.asarray(mu, float)
        if xi0.shape != (self.n_base,) or mu.shape != (self.m,):
            raise DimensionError(f"{self.name}: local_error: ξ_0 of shape {xi0.shape} and μ of shape {mu.shape}, "
                                 f"expected ({self.n_base},) and ({self.m},)")
        rate = np.zeros(self.m) if mu_rate is None else np.asarray(mu_rate, float)
        if rate.shape != (self.m,) or not np.all(np.isfinite(rate)):
            raise DimensionError(f"{self.name}: local_error: mu_rate must be {self.m} finite numbers")
        out = []
        for h in hs:
            hv = step_value(h, f"{self.name}: local_error")
            prev = exact_step(self.base, xi0, mu - hv * rate, -hv, params)
            one = self.step(np.concatenate([prev, xi0]), mu, h=hv, params=params)[self.n_base:]
            out.append(float(np.max(np.abs(one - exact_step(self.base, xi0, mu, hv, params)))))
        return np.array(out)

    # --- the certificate ---------------------------------------------------------------------
    def verify(self, at=None, feedback=None, samples: int = 5, h_value: float | None = None,
               seed: int = 0, radius: float = 0.1, params=None, progress=None,
               timeout=None) -> Verdict:
        """Check that Z_{k+1} = 𝔄Z_k + 𝔅v_k, Z_k = (Φ(ξ_{k−1}), Φ(ξ_k)), under the discrete feedback.

        Symbolic part (``feedback=None``): the identity V(ξ, μ) = AΦ + B(Γμ + b) (for a free μ),
        and, in free symbols z_{k−1}, z_k, z_{k+1}, v, that the method's equation with
        Σβ_j v̄_j = σv is the bottom block of 𝔄Z + 𝔅v. Numeric part: at ``samples`` random
        augmented states near (``at``, ``at``) (ξ_k within ``radius`` of ``at``, ξ_{k−1} within
        ``radius``/10 of ξ_k) and random v, one step under the feedback (ours, ``"paper"`` for
        μ_k = α̃(ξ_k) + β̃(ξ_k)v_k, or a callable (X, v) → μ), compared with 𝔄Z_k + 𝔅v_k to 1e-12
        (relative), at the step ``h_value`` (default: the scheme's, else 0.01).

        Parameters
        ----------
        at : array-like, (n,), optional
            The centre of the samples (default: the origin).
        feedback : None, "paper" or callable (X, v) → μ
        samples : int
        h_value : float, optional
        seed : int
        radius : float
        params : mapping, optional
        progress : None, True, callable or Budget, optional
            Progress reports (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
        timeout : float, optional
            Seconds allowed; TimeLimitError names the step reached.

        Returns
        -------
        Verdict
            ``steps`` hold the symbolic residuals and the largest numeric one.

        Raises
        ------
        InvalidInputError
            For a bad ``radius`` or ``feedback``.
        DimensionError, NonFiniteError
            For a bad ``at``.
        SingularPointError
            When ``at`` is singular or too few regular sample points are found.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ab2 = fd.schemes.lifted_two_step(ex.extended, ex.linearization, "AB2", 0.01)
        >>> bool(ab2.verify(at=ex.x0)), bool(ab2.verify(at=ex.x0, feedback="paper"))
        (True, False)
        """
        with Budget(f"{self.name}: certificate", progress, timeout) as budget:
            return self._certificate(at, feedback, samples, h_value, seed, radius, params, budget)

    def _certificate(self, at, feedback, samples, h_value, seed, radius, params, budget) -> Verdict:
        samples = as_count(samples, "samples", f"{self.name}: certificate")
        hv = (self.h_value or 1e-2) if h_value is None else step_value(h_value, f"{self.name}: certificate")
        num = self.numeric(params, hv)
        if isinstance(radius, bool) or not (isinstance(radius, (int, float)) and 0 < radius < np.inf):
            raise InvalidInputError(f"{self.name}: certificate radius must be a positive number, got {radius!r}")
        lin, n = num.lift, self.n_base
        if at is None:
            center = np.zeros(n)
        else:
            center = np.asarray(at, dtype=float)
            if center.shape != (n,):
                raise DimensionError(f"{self.name}: certificate at has shape {center.shape}, expected ({n},)")
            if not np.all(np.isfinite(center)):
                raise NonFiniteError(f"{self.name}: certificate at = {center.tolist()} is not finite")
        lin.check_regular(center)
        if feedback is None:
            which, law = "the two-step feedback", lambda p, c, v: num.feedback(np.concatenate([p, c]), v)
        elif isinstance(feedback, str) and feedback == "paper":
            which, law = "the paper's μ = α̃(ξ_k) + β̃(ξ_k)v_k", lambda p, c, v: lin.feedback(c, v)
        elif callable(feedback):
            which, law = "the given feedback", lambda p, c, v: np.asarray(feedback(np.concatenate([p, c]), v), float)
        else:
            raise InvalidInputError(f"{self.name}: feedback must be None, 'paper' or a callable (X, v) → μ, "
                                    f"got {feedback!r}")
        steps = []
        symbolic_ok = True
        budget.step("the symbolic identities")
        if feedback is None:
            symbolic_ok, sym_steps = self._symbolic_certificate()
            steps += sym_steps
        A, B = self.linear_matrices(hv)
        rng = np.random.default_rng(seed)
        worst, worst_point, done = 0.0, None, 0
        for _ in range(20 * samples):
            if done == samples:
                break
            budget.step(f"one step at sample {done + 1} of {samples}")
            cur = center + radius * rng.standard_normal(n)
            prev = cur + 0.1 * radius * rng.standard_normal(n)
            v = rng.standard_normal(self.m)
            try:
                lin.check_regular(cur)
                lin.check_regular(prev)
                mu = law(prev, cur, v)
                nxt = num.solve(np.concatenate([prev, cur]), mu)[:2 * n]
            except (SingularPointError, DomainError):
                continue
            Z = np.concatenate([lin.phi(prev), lin.phi(cur)])
            Zn = np.concatenate([lin.phi(nxt[:n]), lin.phi(nxt[n:])])
            err = float(np.max(np.abs(Zn - (A @ Z + B @ v))) / (1 + np.max(np.abs(Zn))))
            done += 1
            if err >= worst:
                worst, worst_point = err, {"X": np.concatenate([prev, cur]), "v": v, "h": hv}
        if done < samples:
            raise SingularPointError(f"{self.name}: too few regular sample points near {center.tolist()} "
                                     f"(radius {radius}); pass a smaller radius or another at=")
        steps.append(("numeric: max relative |Z_(k+1) − (𝔄Z_k + 𝔅v_k)|", worst))
        if symbolic_ok and worst <= CERTIFICATE_TOL:
            how = "symbolically and " if feedback is None else ""
            return Verdict(True, f"{self.name}: with {which}, Z_(k+1) = 𝔄Z_k + 𝔅v_k holds {how}numerically "
                                 f"(max relative residual {worst:.1e} at {samples} augmented states near "
                                 f"{np.round(center, 6).tolist()}, h = {hv:g})", steps=tuple(steps))
        return Verdict(False, f"{self.name}: with {which}, Z_(k+1) ≠ 𝔄Z_k + 𝔅v_k (max relative residual "
                              f"{worst:.1e})", witness=worst_point, steps=tuple(steps))

    def _symbolic_certificate(self):
        lin, hs = self.lift, self.h
        ok1, r1 = identity_check(lin)
        (a0, a1, a2), (b0, b1, b2) = self.alpha, self.beta
        A, B = sp.Matrix(lin.A), sp.Matrix(lin.B)
        n = A.rows
        zp, zc, zn = (sp.Matrix(sp.symbols(f"{s}1:{n + 1}", real=True)) for s in ("zp", "zc", "zn"))
        v = sp.Matrix(lin.v)
        # the method with V_j = Az_j + Bv̄_j and Σβ_j v̄_j = σv, solved for z_{k+1}
        method = a2 * zn + a1 * zc + a0 * zp - hs * (A * (b2 * zn + b1 * zc + b0 * zp) + self.sigma * B * v)
        fA, fB = self.linear_form
        pred = (sp.Matrix(fA) * sp.Matrix.vstack(zp, zc) + sp.Matrix(fB) * v)
        ok2, r2 = residual_is_zero(pred[:n, :] - zc)
        solved = sp.Matrix(method).subs(dict(zip(zn, pred[n:, :])), simultaneous=True)
        ok3, r3 = residual_is_zero(solved)
        steps = [("symbolic: V(ξ, μ) − (AΦ + B(Γμ + b))", r1),
                 ("symbolic: the top block of 𝔄Z + 𝔅v is z_k", r2),
                 ("symbolic: the method's equation at z_(k+1) = bottom block of 𝔄Z + 𝔅v", r3)]
        return ok1 and ok2 and ok3, steps

"""The sentences an explorer shows instead of a figure: an initial state on the singular set or
outside the domain of Φ, a loop that diverged or left the domain (with the largest stable step
h* of the loop in z), gains for which no step is stable, and values that make no sense."""

from __future__ import annotations

import math
import re

import numpy as np
import sympy as sp

from .controls import chains, pretty_expr, pretty_name


def state_text(example, x0) -> str:
    """An initial state of the extended system, named component by component.

    Parameters
    ----------
    example : Example
        Gives the names (``example.extended.x``).
    x0 : sequence of float

    Returns
    -------
    str
        'x₁ = 0.5, x₂ = 0.2, …', three significant digits, with the minus sign −.

    Examples
    --------
    >>> import fldisc as fd
    >>> state_text(fd.examples.unicycle(), [-1.0, 1.0, 0.0, 1.0])
    'x = −1, y = 1, θ = 0, v = 1'
    """
    return ", ".join(f"{pretty_name(s)} = {float(v) + 0.0:.3g}".replace("-", "−")
                     for s, v in zip(example.extended.x, x0))


def singular_set_text(lin) -> str:
    """The singular set of a linearization, as the book writes it.

    Parameters
    ----------
    lin : Linearization

    Returns
    -------
    str
        '{−w·x₄ + x₃ + 1 = 0}' (a union for several factors), or 'empty'.

    Examples
    --------
    >>> import fldisc as fd
    >>> singular_set_text(fd.examples.paper_example().linearization)
    '{−w·x₄ + x₃ + 1 = 0}'
    >>> singular_set_text(fd.examples.lander().linearization)
    'empty'
    """
    return " ∪ ".join(f"{{{pretty_expr(f)} = 0}}" for f in lin.singular_set) or "empty"


def singular_message(example, x0, pv) -> str:
    """The sentence for an initial state on the singular set: which factor vanishes there, and
    what that means.

    Parameters
    ----------
    example : Example
    x0 : sequence of float
        The initial state.
    pv : tuple of float
        The parameter values (``example.extended.param_values(...)``).

    Returns
    -------
    str

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.pvtol()
    >>> x0 = [0.5, -0.3, 0.1, 0, 0, 0, 0.0, 0]
    >>> print(singular_message(ex, x0, ex.extended.param_values(dict(ex.params))))
    The initial state (x = 0.5, ..., ζ₁ = 0, ζ₂ = 0) lies on the singular set {ζ₁ = 0}, where DΦ ...
    """
    lin = example.linearization
    where = ""
    if lin.singular_set:
        with np.errstate(all="ignore"):
            num = lin.numeric(dict(zip(example.extended.params, pv)))
            vals = num.factors(np.asarray(x0, float)[None, :])[0]
        j = int(np.nanargmin(np.abs(vals))) if np.any(np.isfinite(vals)) else 0
        where = f" (There {pretty_expr(lin.singular_set[j])} = {vals[j]:.2g}.)"
        sset = f"the singular set {singular_set_text(lin)}"
    else:
        sset = "the singular set (a parameter factor vanishes)"
    return (f"The initial state ({state_text(example, x0)}) lies on {sset}, where DΦ or the decoupling "
            f"matrix is not invertible: Φ has no inverse and the linearizing feedback is not defined "
            f"there.{where} Move the initial state off it.")


def positivity_violations(example, x0) -> list[str]:
    """The components of an initial state that break their symbol's sign assumption.

    Parameters
    ----------
    example : Example
    x0 : sequence of float

    Returns
    -------
    list of str
        One phrase per state declared positive (or nonnegative) whose value is not; empty when
        there is none.

    Examples
    --------
    >>> import fldisc as fd
    >>> positivity_violations(fd.examples.two_tanks(), [0.0, 0.3])
    ['x₁ = 0, but x₁ is declared positive']
    """
    out = []
    for s, v in zip(example.extended.x, x0):
        if (s.is_positive and not v > 0) or (s.is_nonnegative and not v >= 0):
            kind = "positive" if s.is_positive else "nonnegative"
            out.append(f"{pretty_name(s)} = {float(v) + 0.0:.3g}, but {pretty_name(s)} is declared {kind}"
                       .replace("-", "−"))
    return out


def domain_message(example, x0) -> str:
    """The sentence for an initial state outside the domain of the system and of Φ.

    Parameters
    ----------
    example : Example
    x0 : sequence of float

    Returns
    -------
    str
        Names the states declared positive that are not, or says that Φ is not real there.

    Examples
    --------
    >>> import fldisc as fd
    >>> domain_message(fd.examples.two_tanks(), [0.5, -0.1])
    'The initial state (x₁ = 0.5, x₂ = −0.1) is outside the domain of the system and of Φ: x₂ = −0.1, but x₂ is declared positive. Choose a state inside it.'
    """
    bad = positivity_violations(example, x0)
    why = "; ".join(bad) if bad else "Φ, its Jacobian or the feedback is not real and finite there"
    return (f"The initial state ({state_text(example, x0)}) is outside the domain of the system and of Φ: "
            f"{why}. Choose a state inside it.")


def _detail(failure) -> str:
    """The reason inside a Failure's message, e.g. 'the factor v of the singular set changed sign'."""
    m = re.search(r"\(step k = \d+\)(?: \(batch row \d+\))?: (.*?); ξ_k = ", failure.message)
    return m.group(1) if m else ""


def _pretty_factors(text: str, lin) -> str:
    """``text`` with each factor of the singular set, as sympy prints it, in the book's notation."""
    for f in lin.singular_set:
        text = text.replace(sp.sstr(f), pretty_expr(f))
    return text


def _unstable_chains(example, K) -> list[int]:
    """The chains (1-based) whose block of A + BK has an eigenvalue with Re λ ≥ 0."""
    lin = example.linearization
    M = np.array(lin.A, float) + np.array(lin.B, float) @ np.asarray(K, float)
    return [j + 1 for j, (s, r) in enumerate(chains(lin))
            if np.any(np.linalg.eigvals(M[s:s + r, s:s + r]).real >= 0)]


def failure_message(example, scheme: str, failure, h: float, steps: int, bound, K, gain_keys) -> str:
    """The sentence for a loop that diverged or left the domain: when and where, and how h
    compares with the largest stable step h*.

    Parameters
    ----------
    example : Example
    scheme : str
        One of :data:`fldisc.widgets.SCHEMES`.
    failure : fldisc.simulation.Failure
        What the simulation reported.
    h : float
        The step used. steps : int, the number of steps of the run (T/h).
    bound : float or None
        The largest stable step of the scheme's loop in z (for the plain Euler loop, the lifted
        forward loop's: the bound of its linearization at the equilibrium Φ = 0); 0 when no
        step is stable; None when unknown.
    K : array-like
        The gain of v = Kz. gain_keys : sequence of str, the names of the chain gains.

    Returns
    -------
    str

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> law = fd.LinearLaw(ex.controller.K, ex.linearization)
    >>> traj = fd.simulate(ex.scheme("lifted forward"), ex.x0, law, 0.25, 10.0, on_failure="return",
    ...                    bound_factor=1e3)
    >>> print(failure_message(ex, "lifted forward", traj.failure, 0.25, 40, 0.2219, law.K, ["k1", "k2"]))
    The lifted forward loop diverged at t = 6.5 s (step 26 of 40), with h = 0.25: max |ξ_i| reached
    1.24e+03, beyond the explorer's bound 1e+03. This h is above the largest stable step h* = 0.2219 of
    the lifted forward loop in z with these gains.
    """
    lin = example.linearization
    detail = _detail(failure)
    if failure.kind == "diverged":
        what = "diverged"
        detail = re.sub(r"the state has max-norm (\S+) > (\S+)", r"max |ξ_i| reached \1, beyond the explorer's bound \2",
                        detail)
    else:
        what = "left the domain of Φ"
        if detail.startswith("no solution of the step"):
            detail = ("no step from there lands in the part of the domain that contains ξ(0) (Newton's "
                      "method found no root of the scheme's equations there)")
        elif "of the singular set" in detail:
            detail = (_pretty_factors(detail, lin)
                      + f": the state reached or crossed the singular set {singular_set_text(lin)}")
    msg = (f"The {scheme} loop {what} at t = {failure.t:.3g} s (step {failure.k} of {steps}), "
           f"with h = {h:.4g}" + (f": {detail}." if detail else "."))
    if bound is None:
        return msg
    if bound == 0:
        bad = _unstable_chains(example, K)
        names = ", ".join(gain_keys[j - 1] for j in bad) or ", ".join(gain_keys)
        return msg + (f" With these gains the loop is unstable for every h: A + BK has an eigenvalue with "
                      f"Re λ ≥ 0 (chain {', '.join(map(str, bad)) or '?'}), so the continuous loop is not "
                      f"stable either; change {names}.")
    if not math.isfinite(bound):
        return msg + " The loop in z is stable for every h with these gains."
    rel = "above" if h > bound else "below"
    if scheme == "plain Euler":
        return msg + (f" The plain Euler loop is not linear in z; near the equilibrium Φ = 0 it is stable "
                      f"for h < h* = {bound:.4g} (the bound of the lifted forward loop, which has the same "
                      f"linearization there), and this h is {rel} it.")
    return msg + f" This h is {rel} the largest stable step h* = {bound:.4g} of the {scheme} loop in z with these gains."


__all__ = ["domain_message", "failure_message", "positivity_violations", "singular_message",
           "singular_set_text", "state_text"]

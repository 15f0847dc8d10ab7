"""The sentences an explorer shows instead of a figure: an initial state on the singular set or
outside the domain of Φ, a loop that diverged or left the domain (with the largest stable step
h* of the loop in z), gains for which no step is stable, and values that make no sense."""

from __future__ import annotations

import math
import re

import numpy as np

from .controls import pretty_expr, pretty_name


def state_text(example, x0) -> str:
    """ξ(0) as 'x₁ = 0.5, x₂ = 0.2, …'."""
    return ", ".join(f"{pretty_name(s)} = {float(v) + 0.0:.3g}".replace("-", "−") for s, v in zip(example.extended.x, x0))


def singular_set_text(lin) -> str:
    """The singular set as '{−w·x₄ + x₃ + 1 = 0}', or 'empty'."""
    return " ∪ ".join(f"{{{pretty_expr(f)} = 0}}" for f in lin.singular_set) or "empty"


def singular_message(example, x0, pv, detail: str = "") -> str:
    """ξ(0) lies on the singular set: which factor vanishes there, and what that means."""
    lin = example.linearization
    where = ""
    if lin.singular_set:
        with np.errstate(all="ignore"):
            vals = lin._factors_batch(np.asarray(x0, float)[None, :], pv)[0][:len(lin.singular_set)]
        j = int(np.nanargmin(np.abs(vals))) if np.any(np.isfinite(vals)) else 0
        where = f" (There {pretty_expr(lin.singular_set[j])} = {vals[j]:.2g}.)"
        sset = f"the singular set {singular_set_text(lin)}"
    else:
        sset = "the singular set (a parameter factor vanishes)"
    return (f"The initial state ({state_text(example, x0)}) lies on {sset}, where DΦ or the decoupling "
            f"matrix is not invertible: Φ has no inverse and the linearizing feedback is not defined "
            f"there.{where} Move the initial state off it." + (f" [{detail}]" if detail else ""))


def positivity_violations(example, x0) -> list[str]:
    """The states declared positive (or nonnegative) whose initial value is not."""
    out = []
    for s, v in zip(example.extended.x, x0):
        if (s.is_positive and not v > 0) or (s.is_nonnegative and not v >= 0):
            kind = "positive" if s.is_positive else "nonnegative"
            out.append(f"{pretty_name(s)} = {float(v) + 0.0:.3g}, but {pretty_name(s)} is declared {kind}".replace("-", "−"))
    return out


def domain_message(example, x0, detail: str = "") -> str:
    """ξ(0) is outside the domain of Φ (a declared-positive state that is not, or Φ not real)."""
    bad = positivity_violations(example, x0)
    why = "; ".join(bad) if bad else "Φ, its Jacobian or the feedback is not real and finite there"
    return (f"The initial state ({state_text(example, x0)}) is outside the domain of the system and of Φ: "
            f"{why}. Choose a state inside it." + (f" [{detail}]" if detail else ""))


def _detail(failure) -> str:
    """The reason inside a Failure's message, e.g. 'the factor v of the singular set changed sign'."""
    m = re.search(r"\(step k = \d+\)(?: \(batch row \d+\))?: (.*?); ξ_k = ", failure.message)
    return m.group(1) if m else ""


def _pretty_factors(text: str, lin) -> str:
    """``text`` with each factor of the singular set, as sympy prints it, in the book's notation."""
    import sympy as sp

    for f in lin.singular_set:
        text = text.replace(sp.sstr(f), pretty_expr(f))
    return text


def unstable_chains(example, K) -> list[int]:
    """The chains (1-based) whose block of A + BK has an eigenvalue with Re λ ≥ 0."""
    from .controls import chains

    lin = example.linearization
    M = np.array(lin.A, float) + np.array(lin.B, float) @ np.asarray(K, float)
    out = []
    for j, (s, r) in enumerate(chains(lin)):
        if np.any(np.linalg.eigvals(M[s:s + r, s:s + r]).real >= 0):
            out.append(j + 1)
    return out


def failure_message(example, scheme: str, failure, h: float, steps: int, bound, K, gain_keys) -> str:
    """A loop that diverged or left the domain: when and where, and how h compares with h*.

    ``bound`` is the largest stable step of the scheme's loop in z (for the plain Euler loop:
    the lifted forward loop's, which is the bound of its linearization at the equilibrium), or
    None when it is not known."""
    lin = example.linearization
    detail = _detail(failure)
    if failure.kind == "diverged":
        what = "diverged"
        detail = re.sub(r"the state has max-norm (\S+) > (\S+)", r"max |ξ_i| reached \1, beyond the explorer's bound \2", detail)
    else:
        what = "left the domain of Φ"
        if detail.startswith("no solution of the step"):
            detail = ("no step from there lands in the part of the domain that contains ξ(0) (Newton's "
                      "method found no root of the scheme's equations there)")
        elif "of the singular set" in detail:
            detail = _pretty_factors(detail, lin) + f": the state reached or crossed the singular set {singular_set_text(lin)}"
    msg = (f"The {scheme} loop {what} at t = {failure.t:.3g} s (step {failure.k} of {steps}), "
           f"with h = {h:.4g}" + (f": {detail}." if detail else "."))
    if bound is None:
        return msg
    if bound == 0:
        bad = unstable_chains(example, K)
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
           "singular_set_text", "state_text", "unstable_chains"]

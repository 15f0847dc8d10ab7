"""Initial states worth exploring for any Example: on or near the singular set of Φ, and a few
variations of the example's own initial state that stay inside the domain."""

from __future__ import annotations

import numpy as np

from ..errors import DomainError, SingularPointError
from .controls import pretty_expr
from .messages import positivity_violations


def _factor(example, j: int, pv):
    num = example.linearization.numeric(dict(zip(example.extended.params, pv)))

    def f(x):
        with np.errstate(all="ignore"):
            return float(num.factors(np.asarray(x, float)[None, :])[0][j])
    return f


def singular_point(example, fraction: float = 1.0, factor: int = 0):
    """A point on the way from ``example.x0`` to the singular set of Φ.

    The path moves the one coordinate on which the factor ``factor`` of the singular set depends
    most at x0; the point on the set is found by Newton's method along it.

    Parameters
    ----------
    example : Example
    fraction : float
        1 gives a point on the set, 0.9 one nine tenths of the way there (near it).
    factor : int
        Which factor of ``example.linearization.singular_set``.

    Returns
    -------
    (numpy.ndarray, str) or None
        The point and a text naming the factor's value there; None when the singular set is
        empty or Newton's method does not reach it.

    Examples
    --------
    >>> import fldisc as fd
    >>> point, text = singular_point(fd.examples.unicycle(), 0.9)
    >>> point.round(3).tolist(), text
    ([-1.0, 1.0, 0.0, 0.1], 'v = 0.1')
    """
    lin = example.linearization
    if factor >= len(lin.singular_set):
        return None
    pv = example.extended.param_values(dict(example.params) or None)
    f = _factor(example, factor, pv)
    x0 = np.array(example.x0, dtype=float)
    f0 = f(x0)
    if not np.isfinite(f0):
        return None
    eps = 1e-6 * (1.0 + np.abs(x0))
    grad = np.array([(f(x0 + eps[i] * e) - f(x0 - eps[i] * e)) / (2 * eps[i]) for i, e in enumerate(np.eye(len(x0)))])
    if not np.any(np.isfinite(grad) & (grad != 0)):
        return None
    i = int(np.nanargmax(np.abs(grad)))
    e = np.eye(len(x0))[i]
    s = 0.0
    for _ in range(50):  # Newton on s ↦ f(x0 + s e_i), with a numerical derivative
        val = f(x0 + s * e)
        if abs(val) <= 1e-14 * (1 + abs(f0)):
            break
        d = (f(x0 + (s + eps[i]) * e) - f(x0 + (s - eps[i]) * e)) / (2 * eps[i])
        if not (np.isfinite(d) and d != 0):
            return None
        s -= val / d
    else:
        return None
    point = x0 + fraction * s * e
    return point, f"{pretty_expr(lin.singular_set[factor])} = {f(point):.2g}"


def is_regular(example, x) -> bool:
    """Whether x is inside the domain and off the singular set of the example's Φ.

    Parameters
    ----------
    example : Example
    x : sequence of float

    Returns
    -------
    bool

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.two_tanks()
    >>> is_regular(ex, [0.5, 0.3]), is_regular(ex, [0.0, 0.3])
    (True, False)
    """
    if positivity_violations(example, x):
        return False
    try:
        example.linearization.check_regular(x, dict(example.params) or None)
    except (SingularPointError, DomainError):
        return False
    return True


def initial_states(example, count: int = 6) -> dict[str, np.ndarray]:
    """Labelled initial states of the extended system worth exploring.

    The example's ξ(0); a point nine tenths of the way to the singular set (when it is not
    empty); then the plant's part of ξ(0) scaled by 2, −1, 1/2, 3/2, 3/4 and shifted, the
    compensator's part kept — each only if it is a regular point inside the domain.

    Parameters
    ----------
    example : Example
    count : int
        How many (fewer when not enough candidates are regular).

    Returns
    -------
    dict of str to numpy.ndarray

    Examples
    --------
    >>> import fldisc as fd
    >>> list(initial_states(fd.examples.paper_example()))[:3]
    ["the example's ξ(0)", 'near the singular set (−w·x₄ + x₃ + 1 = 0.11)', 'plant state × 2']
    """
    x0 = np.array(example.x0, dtype=float)
    n_plant = example.system.n
    plant = "plant state" if example.compensator is not None else "state"
    out = {"the example's ξ(0)": x0}
    near = singular_point(example, 0.9)
    candidates = []
    if near is not None:
        candidates.append((f"near the singular set ({near[1]})", near[0]))
    for scale, name in ((2.0, "× 2"), (-1.0, "× −1"), (0.5, "× 1/2"), (1.5, "× 3/2"), (0.75, "× 3/4")):
        x = x0.copy()
        x[:n_plant] *= scale
        candidates.append((f"{plant} {name}", x))
    for shift in (0.3, -0.3, 0.6, -0.6):
        x = x0.copy()
        x[:n_plant] += shift * (1 + np.abs(x0[:n_plant])) * np.where(np.arange(n_plant) % 2, -1, 1)
        candidates.append((f"{plant} shifted {shift:+g}".replace("-", "−"), x))
    for label, x in candidates:
        if len(out) >= count:
            break
        x = x + 0.0  # no −0.0 in a label or in the data
        if is_regular(example, x) and not any(np.allclose(x, y) for y in out.values()):
            out[label] = x
    return out


__all__ = ["initial_states", "is_regular", "singular_point"]

"""Every scheme of the book for one system and one linearization, by label, in one call."""

from __future__ import annotations

from ..maps import backward_euler_map, forward_euler_map, midpoint_map
from ._linear_side import require_lifting
from .base import euler_discretization
from .exact import lifted_exact
from .fl import fl_discretization
from .multistep import lifted_two_step

#: The labels of :func:`scheme_family`, in its order.
FAMILY = ("Euler", "lifted forward", "lifted backward", "lifted midpoint", "lifted AB2", "lifted BDF2",
          "lifted exact")


def scheme_family(system, lin, h) -> dict:
    """{label: scheme} for every label of :data:`FAMILY`: the plain explicit Euler scheme, the
    lifted forward, backward and midpoint maps (:func:`~fldisc.schemes.fl_discretization`), the
    lifted two-step methods AB2 and BDF2 (:func:`~fldisc.schemes.lifted_two_step`, on the
    augmented state) and the lifted exact discretization (:func:`~fldisc.schemes.lifted_exact`),
    all with the step ``h`` (a positive symbol or number).

    Parameters
    ----------
    system : ControlAffineSystem
    lin : Linearization of ``system``
    h : positive sympy Symbol or positive number

    Returns
    -------
    dict
        {label: DiscreteSystem}, in the order of :data:`FAMILY`.

    Raises
    ------
    InvalidInputError, StepSizeError
        As the constructors it calls.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.unicycle()
    >>> fam = fd.schemes.scheme_family(ex.extended, ex.linearization, 0.05)
    >>> list(fam) == list(fd.schemes.FAMILY), fam["lifted AB2"].n
    (True, 8)
    """
    system, lin = require_lifting(system, lin, "scheme_family")
    out = {"Euler": euler_discretization(system, h)}
    for name, R in (("forward", forward_euler_map()), ("backward", backward_euler_map()),
                    ("midpoint", midpoint_map())):
        out[f"lifted {name}"] = fl_discretization(lin, R, h)
    for method in ("AB2", "BDF2"):
        out[f"lifted {method}"] = lifted_two_step(system, lin, method, h)
    out["lifted exact"] = lifted_exact(system, lin, h)
    return out


__all__ = ["FAMILY", "scheme_family"]

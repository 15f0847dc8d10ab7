"""What both paths of Grizzle's test start from: the scheme in chart form, its symbols, the given
parameter values and the operating point, all checked (bad input is refused with an error that
names the object and the point)."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .._params import param_point
from .._sym import as_point
from ..errors import InvalidInputError
from ..schemes import DiscreteSystem


@dataclass(frozen=True, eq=False)
class Problem:
    """The scheme ψ(x_{k+1}) = Q(x_k, u_k) as the test sees it.

    ``generic`` are the symbols kept generic (the step h and the parameters without a value);
    ``Q`` and ``psi`` have the given parameter values substituted; ``op`` is the operating point
    {x: at, u: u0} (exact numbers) or None.
    """

    dsys: DiscreteSystem
    name: str
    x: tuple
    u: tuple
    Q: sp.ImmutableMatrix
    psi: sp.ImmutableMatrix
    generic: tuple
    values: dict
    op: dict | None

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def m(self) -> int:
        return len(self.u)

    @property
    def coords(self) -> tuple:
        return self.x + self.u

    @property
    def symbols(self) -> tuple:
        return self.coords + self.generic

    @property
    def psi_is_identity(self) -> bool:
        return self.psi == sp.ImmutableMatrix(self.x)


def chart_form(dsys, owner: str = "grizzle_test"):
    """(Q, ψ) of an explicit scheme, or InvalidInputError naming what was given instead."""
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"{owner}: expected a DiscreteSystem (a scheme such as "
                                f"fd.euler_discretization(system, h)), got {type(dsys).__name__}")
    form = dsys.chart_form
    if form is None:
        raise InvalidInputError(
            f"{owner}: {dsys.name} is implicit; the test needs x_(k+1) = F(x_k, u_k) explicitly "
            f"(or in a chart, ψ(x_(k+1)) = Q(x_k, u_k))")
    return form


def prepare(dsys, at=None, u0=None, params=None, owner: str = "grizzle_test") -> Problem:
    """Check the arguments of :func:`~fldisc.grizzle.grizzle_test` and build the Problem.

    Parameters
    ----------
    dsys, at, u0, params
        As for :func:`~fldisc.grizzle.grizzle_test`.
    owner : str
        The name errors start with.

    Returns
    -------
    Problem

    Raises
    ------
    InvalidInputError
        Not a DiscreteSystem, an implicit scheme, a point that is not a sequence of numbers.
    DimensionError
        ``at`` or ``u0`` of the wrong length.
    NonFiniteError
        NaN or infinity in them.
    ParameterError
        A missing, unknown or non-finite parameter value.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.grizzle.problem import prepare
    >>> ex = fd.examples.flexible_joint()
    >>> pb = prepare(ex.scheme("euler", sp.Symbol("h", positive=True)), at=[0, 0, 0, 0], params={"k": 20})
    Traceback (most recent call last):
    ...
    fldisc.errors.ParameterError: grizzle_test(Euler scheme of flexible joint): no value for the parameter(s) I, J, MgL; pass params={'I': …, 'J': …, 'MgL': …}
    >>> pb = prepare(ex.scheme("euler", sp.Symbol("h", positive=True)), at=[0, 0, 0, 0], params=dict(ex.params))
    >>> pb.generic, pb.psi_is_identity, pb.op[pb.u[0]]
    ((h,), True, 0)
    """
    Q, psi = chart_form(dsys, owner)
    who = f"{owner}({dsys.name})"
    values: dict = {}
    if params is not None:
        dsys.system.param_values(params, who)  # ParameterError for a missing or unknown value
        values = param_point(dsys.params, params, who)
    op = None
    if at is not None:
        op = as_point(dsys.x, at, "at", who)
        op.update(as_point(dsys.u, [0] * dsys.m if u0 is None else u0, "u0", who))
    elif u0 is not None:
        as_point(dsys.u, u0, "u0", who)  # checked, but without ``at`` there is no operating point
    if values:
        Q = sp.ImmutableMatrix(sp.Matrix(Q).xreplace(values))
        psi = sp.ImmutableMatrix(sp.Matrix(psi).xreplace(values))
    generic = (dsys.h,) + tuple(p for p in dsys.params if p not in values)
    return Problem(dsys, dsys.name, tuple(dsys.x), tuple(dsys.u), sp.ImmutableMatrix(Q),
                   sp.ImmutableMatrix(psi), generic, values, op)

"""The verdict type of the forward-flatness test, :class:`FlatnessVerdict`: a
:class:`~fldisc.verdict.Verdict` (its steps :class:`~fldisc.verdict.Step` records) with the static
verdict, the guarantee and (when the system is forward-flat) a flat output.

The flat output comes from :mod:`fldisc.flatness.flat_output`, built on top of the test: its
``flat_output_of(system, verdict)`` returns a flat output (a tuple of sympy expressions in x) or
None, and is called on first access of ``verdict.flat_output`` for a forward-flat verdict.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import sympy as sp

from ..budget import Budget
from ..verdict import Verdict
from .dual import dual_sequence, kernel_of_rref
from .flat_output import flat_output_of


@dataclass(frozen=True, repr=False)
class FlatnessVerdict(Verdict):
    """The verdict of :func:`~fldisc.flatness.forward_flatness_test`: a :class:`Verdict`
    (``holds``: forward-flat; ``steps``: :class:`~fldisc.verdict.Step` records) with more fields.

    Attributes
    ----------
    holds, reason, witness, steps
        As for every Verdict. On failure ``witness`` is a :class:`~fldisc.verdict.Witness` of
        kind "stops growing" (``step`` = k, ``dim`` = d = dim Δ_k < n) or "rank drop" (also
        ``point``) when a dimension drops at the operating point.
    static : Verdict
        Static feedback linearizability: every G_(k−1) projectable and the sequence reaching n
        (the special case of the same sequence; Grizzle's test decides the same property).
    guarantee : str
        What the random-point verdict is worth (a bound, or "no probabilistic bound").
    method : str
        The implementation that decided it.
    system : DiscreteSystem
        The system tested (not shown, not compared).
    problem : Problem
        The system as the test saw it (given parameter values substituted).
    codistributions : tuple of sympy ImmutableMatrix
        P_k = Δ_k^⊥ for k = 1, 2, … (reduced row-echelon rows, functions of x): from the dual
        path, computed symbolically on first access for a pointwise verdict (an explicit map
        only: InvalidInputError for a scheme in a chart).
    distributions : tuple of sympy Matrix
        Bases (columns) of Δ_1, Δ_2, …, the kernels of the codistributions.
    flat_output : tuple or None
        A flat output of a forward-flat system, computed on first access; None when the
        system is not forward-flat or no flat output is found.

    See Also
    --------
    fldisc.forward_flatness_test : Returns it.
    fldisc.Step : Its steps.
    fldisc.Witness : Its witness.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> v = fd.forward_flatness_test(fd.discrete_system([x1, x2], [u], [x2, u]))
    >>> bool(v), bool(v.static), [s.dim for s in v.steps]
    (True, True, [1, 2])
    >>> v.distributions[0].T, v.codistributions[0]
    (Matrix([[0, 1]]), Matrix([[1, 0]]))
    """

    static: Verdict | None = None
    guarantee: str = ""
    method: str = ""
    system: Any = field(default=None, compare=False)
    problem: Any = field(default=None, compare=False)
    known_codistributions: tuple | None = field(default=None, compare=False)

    @cached_property
    def codistributions(self) -> tuple:
        """P_1, P_2, … (rows spanning Δ_k^⊥), symbolically (the dual path)."""
        if self.known_codistributions is not None:
            return self.known_codistributions
        with Budget(f"codistributions of {self.problem.name}") as budget:
            return dual_sequence(self.problem, budget)[1]

    @cached_property
    def distributions(self) -> tuple:
        """Δ_1, Δ_2, … as matrices whose columns span them."""
        n = self.problem.n
        return tuple(kernel_of_rref(P, n) if P.rows else sp.eye(n) for P in self.codistributions)

    @cached_property
    def flat_output(self):
        """A flat output (functions of x), or None (not forward-flat, or none found)."""
        if not self.holds:
            return None
        return flat_output_of(self.system, self)

    def __repr__(self) -> str:
        head = "holds" if self.holds else "fails"
        return f"FlatnessVerdict({head}: {self.reason})"

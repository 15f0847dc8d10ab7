"""The records a verdict of Grizzle's test carries: one :class:`GrizzleStep` per step of the
recursion, and on failure a witness.

Both paths fill the same records. The dimensions, the involutivity verdict and the chain point
are always there. The symbolic objects (Δ_i as a :class:`~fldisc.geometry.Distribution`, the
fields of D_i and D_(i+1), the bracket of a witness) are computed by the symbolic path as it
goes; the pointwise path leaves them to a :class:`~fldisc.grizzle.symbolic.SymbolicTrack` that
builds them on first access (with the same formulas, hence the same fields), so a verdict is
fast and a chapter that prints the objects still gets them.
"""

from __future__ import annotations

from collections.abc import Mapping

from .._frozen import Frozen


class GrizzleStep(Frozen):
    """What step i of the recursion found.

    Attributes
    ----------
    i : int
    Delta_labels : tuple of str
        Names of the spanning fields of Δ_i (∂/∂u_j, then D{i},{j}).
    dim_Delta, dim_sum, dim_intersection : int
        Generic dimensions of Δ_i, Δ_i + K and Δ_i ∩ K.
    sum_involutive : Verdict or None
        Whether Δ_i + K is involutive (None when the step stopped before deciding it).
    dim_D_next : int
        dim D_(i+1) (0 when the step failed before pushing forward).
    section : str
        How D_(i+1) was carried to X.
    point : dict or None
        The chain point {symbol: number} at which the pointwise path decided this step (its
        coordinates are elements of the prime field for exact modular arithmetic); None for the
        symbolic path.
    Delta, D, D_next : Distribution, tuple, tuple
        Δ_i on X × U, the fields of D_i and of D_(i+1) on X (sympy). Computed on first access
        when the step comes from the pointwise path (that may take as long as the symbolic test).
    """

    def __init__(self, i, Delta_labels, dim_Delta=0, dim_sum=0, dim_intersection=0, sum_involutive=None,
                 dim_D_next=0, section="", point=None, Delta=None, D=None, D_next=None, track=None):
        self.i = i
        self.Delta_labels = tuple(Delta_labels)
        self.dim_Delta, self.dim_sum, self.dim_intersection = dim_Delta, dim_sum, dim_intersection
        self.sum_involutive = sum_involutive
        self.dim_D_next = dim_D_next
        self.section = section
        self.point = point
        self._Delta, self._D, self._D_next = Delta, D, D_next
        self._track = track
        self._freeze()

    @property
    def Delta(self):
        if self._Delta is None:
            return self._track.delta(self.i)
        return self._Delta

    @property
    def D(self) -> tuple:
        if self._D is None:
            return self._track.fields(self.i)
        return self._D

    @property
    def D_next(self) -> tuple:
        if self._D_next is None:
            if self.dim_D_next == 0:
                return ()
            return self._track.fields(self.i + 1)
        return self._D_next

    def __repr__(self) -> str:
        inv = "—" if self.sum_involutive is None else ("yes" if self.sum_involutive else "no")
        return (f"GrizzleStep(i={self.i}, dim Δ={self.dim_Delta}, dim(Δ+K)={self.dim_sum}, "
                f"dim(Δ∩K)={self.dim_intersection}, involutive={inv}, dim D_next={self.dim_D_next})")


class Witness(Mapping):
    """The witness of a failing step: a read-only mapping. Keys ``step``, ``fields`` (the labels
    of the two fields), ``point`` (where the bracket leaves Δ_i + K), ``value`` (the bracket
    there), ``arithmetic`` (how point and value were computed) and, computed symbolically on
    first access, ``a``, ``b`` (the two fields) and ``bracket`` ([a, b] = Db·a − Da·b)."""

    _LAZY = ("a", "b", "bracket")

    def __init__(self, eager: dict, lazy):
        self._eager = dict(eager)
        self._lazy = lazy  # callable: key -> value
        self._done: dict = {}

    def __getitem__(self, key):
        if key in self._eager:
            return self._eager[key]
        if key in self._LAZY:
            if key not in self._done:
                self._done[key] = self._lazy(key)
            return self._done[key]
        raise KeyError(key)

    def __iter__(self):
        yield from self._eager
        yield from self._LAZY

    def __len__(self) -> int:
        return len(self._eager) + len(self._LAZY)

    def __repr__(self) -> str:
        shown = ", ".join(f"{k!r}: {v!r}" for k, v in self._eager.items() if k not in ("value",))
        return f"Witness({{{shown}, 'a', 'b', 'bracket': computed on access}})"

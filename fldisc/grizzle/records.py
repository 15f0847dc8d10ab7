"""The records a verdict of Grizzle's test carries: one :class:`~fldisc.verdict.Step` per step
of the recursion (``test="grizzle"``), and on failure a :class:`~fldisc.verdict.Witness`.

Both paths fill the same records. The dimensions, the involutivity verdict and the chain point
are always there. The symbolic objects (Δ_i as a :class:`~fldisc.geometry.Distribution`, the
fields of D_i and D_(i+1), the bracket of a witness) are computed by the symbolic path as it
goes; the pointwise path leaves them to a :class:`~fldisc.grizzle.symbolic.SymbolicTrack` that
builds them on first access (with the same formulas, hence the same fields), so a verdict is
fast and a chapter that prints the objects still gets them.
"""

from __future__ import annotations

from functools import cache

from ..verdict import Step, Witness

#: The symbolic objects of a step of Grizzle's test.
STEP_OBJECTS = ("Delta", "D", "D_next")

#: The symbolic objects of a failing bracket.
BRACKET_OBJECTS = ("a", "b", "bracket")


def grizzle_step(i: int, labels, dim: int, dim_sum: int, dim_intersection: int, involutive=None,
                 dim_next: int = 0, section: str = "", point=None, track=None, known=None) -> Step:
    """The Step of step i: the objects in ``known`` as given, the others from ``track``.

    Parameters
    ----------
    i : int
    labels : sequence of str
        Names of the spanning fields of Δ_i (∂/∂u_j, then D{i},{j}).
    dim, dim_sum, dim_intersection : int
        Generic dimensions of Δ_i, Δ_i + K and Δ_i ∩ K.
    involutive : Verdict, optional
        Whether Δ_i + K is involutive (None when the step stopped before deciding it).
    dim_next : int, optional
        dim D_(i+1) (0 when the step failed before pushing forward).
    section : str, optional
        How D_(i+1) was carried to X.
    point : dict, optional
        The chain point at which the pointwise path decided this step.
    track : SymbolicTrack, optional
        Builds Δ_i, D_i and D_(i+1) on first access.
    known : dict, optional
        The objects already computed ("Delta", "D", "D_next").

    Returns
    -------
    Step

    Examples
    --------
    >>> st = grizzle_step(0, ("∂/∂u",), 1, 2, 0, known={"Delta": None, "D": (), "D_next": ()})
    >>> st, st.D_next
    (Step(test='grizzle', i=0, dim=1, labels=('∂/∂u',), dim_sum=2, dim_intersection=0, dim_next=0), ())
    """
    known = dict(known or {})

    def build(name: str):
        if name in known:
            return known[name]
        if name == "Delta":
            return track.delta(i)
        if name == "D":
            return track.fields(i)
        return track.fields(i + 1) if dim_next else ()

    return Step("grizzle", i, dim, involutive, tuple(labels), dim_sum, dim_intersection, dim_next,
                section, point, symbolic_names=STEP_OBJECTS, build=build)


def bracket_witness(i: int, pair, point, value, arithmetic: str, build, columns=()) -> Witness:
    """The Witness of a bracket that leaves Δ_i + K; ``build(name)`` makes a, b and the bracket
    (called once per name).

    Parameters
    ----------
    i : int
    pair : pair of str
        The two fields' labels.
    point : dict
        Where the bracket leaves Δ_i + K.
    value : sympy Matrix
        The bracket there.
    arithmetic : str
        How ``point`` and ``value`` were computed.
    build : callable
        ``build(name)`` for name in "a", "b", "bracket".
    columns : pair of int, optional
        The two fields' positions in Δ_i + K.

    Returns
    -------
    Witness

    Examples
    --------
    >>> w = bracket_witness(1, ("D1,1", "K1"), {}, None, "exact", {"a": 1, "b": 2, "bracket": 3}.get)
    >>> w, w.bracket
    (Witness(test='grizzle', kind='bracket', step=1, pair=('D1,1', 'K1'), point={}), 3)
    """
    return Witness("grizzle", "bracket", step=i, pair=tuple(pair), point=point, value=value,
                   columns=tuple(columns), arithmetic=arithmetic, symbolic_names=BRACKET_OBJECTS,
                   build=cache(build))

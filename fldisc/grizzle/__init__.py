"""Grizzle's discrete-time feedback-linearizability test (paper: Appendix).

For x_{k+1} = F(x_k, u_k) on X × U (n states, m inputs), as the paper's appendix applies it
:cite:`grizzle1986feedback,jindal2024dynamic`:

- K = ker DF, a distribution on X × U;
- Δ₀ = span{∂/∂u₁, …, ∂/∂u_m};
- for i = 0, 1, …: Δ_i + K must be involutive and Δ_i ∩ K of constant dimension; then
  D_{i+1} = F_*(Δ_i) is a well-defined distribution on X and Δ_{i+1} = Δ₀ ⊕ D_{i+1}(x);
- feedback linearizable iff every requirement holds and the sequence reaches D_i = TX.

The exact wording of Grizzle's 1986 theorem was not available to us; this is the recursion the
appendix applies, cross-checked against the linear case, where D_i = Im[B, …, A^{i−1}B].

Two paths compute it:

- ``method="pointwise"`` (the default, :mod:`~fldisc.grizzle.pointwise`): every decision at
  chains of random points, from exact second-order jets of the scheme (:mod:`~fldisc.pointwise.jets`),
  in exact modular arithmetic for rational explicit schemes, else in 60-digit floating point;
- ``method="symbolic"`` (:mod:`~fldisc.grizzle.symbolic`): the reference, with every object a
  sympy expression (sections of F by ``sympy.solve``, brackets by bordered minors).

Both return the same records (:class:`~fldisc.verdict.Step`, :class:`~fldisc.verdict.Witness`); the pointwise path
builds the symbolic objects of a record only when they are accessed.

Modules: ``problem`` (inputs), ``pointwise`` (the chains), ``decide`` (its verdict), ``symbolic``
(the reference), ``records``; the arithmetics and jets come from :mod:`fldisc.pointwise`.
"""

from __future__ import annotations

from ..errors import InvalidInputError
from ..verdict import Verdict
from .decide import pointwise_test
from .problem import prepare
from .symbolic import kernel_distribution, symbolic_test

#: The methods of :func:`grizzle_test`.
METHODS = ("pointwise", "symbolic")


def grizzle_test(dsys, at=None, u0=None, params=None, progress=None, method: str = "pointwise",
                 timeout=None) -> Verdict:
    """Grizzle's feedback-linearizability test on the explicit scheme ``dsys`` (h stays generic).

    Parameters
    ----------
    dsys : DiscreteSystem
        An explicit scheme x_{k+1} = F(x_k, u_k), or one explicit in a chart, ψ(x_{k+1}) = Q(x_k, u_k)
        (the forward-map scheme of the main theorem).
    at : sequence of n numbers, optional
        An operating state: the ranks of Δ_i, Δ_i + K and K are confirmed there (with the input
        ``u0`` and h generic), which is the "constant dimension" requirement near it; with the
        pointwise method the chains of random points also start near it.
    u0 : sequence of m numbers, optional
        The operating input (default 0).
    params : mapping, optional
        Values {symbol or name: number} for all the system's parameters; by default they stay
        generic (symbolic), like h.
    progress : None, True, callable or Budget, optional
        Progress reports: True draws a bar on standard error; a callable is called as
        ``progress(done, total, message)`` (see :class:`fldisc.budget.Budget`). It may raise to
        stop the test: nothing catches KeyboardInterrupt.
    method : {"pointwise", "symbolic"}
        "pointwise" (default) decides every rank and bracket at chains of random points (fast);
        "symbolic" computes every object symbolically (the reference; slow on large systems).
    timeout : float, optional
        Seconds allowed; TimeLimitError names the step reached.

    Returns
    -------
    Verdict
        ``bool(verdict)`` is the answer; ``reason`` says how it was decided (the arithmetic, the
        number of random points); ``steps`` are :class:`~fldisc.verdict.Step` records
        (``test="grizzle"``: ``dim`` = dim Δ_i, ``dim_sum``, ``dim_intersection``, ``involutive``
        for Δ_i + K, ``dim_next`` = dim D_(i+1), and Δ_i, D_i, D_(i+1) as ``Delta``, ``D``,
        ``D_next``). On failure ``witness`` is a :class:`~fldisc.verdict.Witness`: of kind
        "bracket" with ``step``, ``pair`` (the two fields' labels), ``point`` (a point where
        their bracket leaves Δ_i + K: rational when the scheme is rational), ``value`` (the
        bracket there) and ``a``, ``b``, ``bracket`` (symbolic, built on access for the pointwise
        path); "stops growing" with ``step`` and ``dim``; "rank drop" with ``step`` and
        ``point`` (the operating point); "rank DF" with ``dim`` for a map that is not a
        submersion.

    Raises
    ------
    InvalidInputError
        ``dsys`` is not a DiscreteSystem or is implicit; ``method`` or ``progress`` is unknown.
    DimensionError
        ``at`` or ``u0`` has the wrong length.
    NonFiniteError
        ``at`` or ``u0`` holds NaN or an infinity.
    ParameterError
        ``params`` misses a value, names an unknown parameter, or gives a non-finite value.
    UndecidedError
        No sampled point lies in the domain of the scheme (give ``at`` inside it).
    TimeLimitError
        When ``timeout`` runs out.

    See Also
    --------
    fldisc.static_fl_test : Static feedback linearizability of a continuous-time system.
    fldisc.forward_flatness_test : Forward flatness of a discrete-time system.
    fldisc.fl_discretization : The feedback-linearizable scheme of the main theorem.
    fldisc.Verdict : The answer, with its Step records and Witness.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> h = sp.Symbol("h", positive=True)
    >>> ex = fd.examples.paper_example()
    >>> euler = fd.euler_discretization(ex.extended, h)
    >>> v = fd.grizzle_test(euler, at=[0, 0, 0, 0, 0])
    >>> bool(v), v.witness.step, v.witness.pair
    (False, 1, ('D1,1', 'K1'))
    >>> lifted = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), h)
    >>> [s.dim_next for s in fd.grizzle_test(lifted).steps]
    [2, 4, 5]
    """
    if method not in METHODS:
        raise InvalidInputError(f"grizzle_test: method must be one of {METHODS}, got {method!r}")
    pb = prepare(dsys, at, u0, params)
    if method == "symbolic":
        return symbolic_test(pb, progress, timeout=timeout)
    return pointwise_test(pb, progress, timeout=timeout)


__all__ = ["METHODS", "grizzle_test", "kernel_distribution"]

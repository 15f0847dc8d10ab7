"""The forward-flatness test of discrete-time systems x⁺ = F(x, u) (beyond the paper).

A discrete-time system is forward-flat when there is an output y, a function of x and of finitely
many forward shifts of u, such that x and u are functions of y and finitely many of its forward
shifts; equivalently, it is linearizable by an endogenous dynamic feedback in discrete time
:cite:`kolar2022necessary`. With K = ker F_* on X × U, the test builds a unique sequence

    Δ_0 = 0,   G_k = Δ_k ⊕ span{∂/∂u},   E_(k+1) = largest F-projectable subdistribution of G_k,
    Δ_(k+1) = F_*(E_(k+1)),

and the system is forward-flat iff the sequence, stopped when dim Δ_k no longer grows, ends at
Δ = TX. Static feedback linearizability is the special case where every G_k is itself
projectable (E_(k+1) = G_k); for x⁺ = Ax + Bu, Δ_k = im[B, AB, …, A^(k−1)B] (Kalman's ranks).

Two implementations:

- ``method="pointwise"`` (the default, :mod:`~fldisc.flatness.pointwise`): the distribution
  sequence at random points in double precision (no probabilistic bound), the image of E_(k+1)
  as the intersection of the subspaces ∂F/∂x·Δ_k + im ∂F/∂u over points of the fibre F⁻¹(θ);
- ``method="dual"`` (:mod:`~fldisc.flatness.dual`): the dual sequence of codistributions
  P_k = Δ_k^⊥ :cite:`kolar2025dual,schrotshamer2024duality`, symbolically: the 1-forms of P_k
  that are combinations of the dF_i, closed under Lie derivatives along K, shifted back.

Modules, one idea each: ``records`` (the verdict), ``linalg`` (subspaces in floating
point), ``pointwise`` and ``dual`` (the two sequences), ``decide`` (:func:`forward_flatness_test`,
the verdict from the dimensions); on top of the test, ``shifts`` (forward shifts and their
Jacobians), ``straighten`` (first integrals of a distribution), ``flat_output`` (checking and
finding a flat output), ``prolong`` (inputs delayed), ``compensator`` (the linearizing
discrete-time compensator) and ``zoh`` (the exact zero-order-hold model of a digital loop).
Their public names are exported here. The verdicts for every scheme of the book, a study over the
gallery, are :func:`fldisc.examples.flatness_table`.
"""

from __future__ import annotations

from .compensator import FlatCompensator, flat_compensator
from .decide import METHODS, forward_flatness_test
from .flat_output import FlatOutputVerdict, ShiftRank, check_flat_output, find_flat_output, flat_output_of
from .prolong import Prolongation, prolong
from .records import FlatnessVerdict
from .shifts import RTOL, ShiftModel, explicit_scheme, forward_shifts, numeric_rank, output_matrix
from .straighten import straighten
from .zoh import zoh_model

__all__ = [
    "FlatCompensator", "FlatOutputVerdict", "FlatnessVerdict", "METHODS",
    "Prolongation", "RTOL", "ShiftModel", "ShiftRank", "check_flat_output", "explicit_scheme",
    "find_flat_output", "flat_compensator", "flat_output_of", "forward_flatness_test",
    "forward_shifts", "numeric_rank", "output_matrix", "prolong", "straighten", "zoh_model",
]

"""Static feedback linearization in continuous time (paper: ``def: static FL``, the dynamic
feedback linearization definition and Example 1).

- :func:`static_fl_test`: the Jakubczyk–Respondek / Hunt–Su–Meyer conditions on the
  distributions G_i = span{ad_f^j g_k : 0 ≤ j ≤ i, 1 ≤ k ≤ m}.
- :func:`linearize_by_outputs`: from linearizing outputs y_1..y_m with vector relative degree
  (r_1, …, r_m), Σ r_j = n, build z = Φ(x) = (y_j, L_f y_j, …, L_f^{r_j−1} y_j)_j and the feedback
  u = α(x) + β(x)v, α = −Γ⁻¹ (L_f^{r_j} y_j)_j, β = Γ⁻¹, with Γ = [L_{g_k} L_f^{r_j−1} y_j] the
  decoupling matrix, so that DΦ(f + g(α + βv)) = AΦ + Bv with (A, B) in Brunovsky form.

The numeric side of a :class:`Linearization` (Φ, its inverse by Newton's method, the feedback,
the singular set, the regularity check) is :meth:`Linearization.numeric`, a
:class:`LinearizationNumeric` bound to the system's parameter values
``params={symbol or name: value}``.
"""

from .law import FeedbackLaw, gain_array
from .numeric_side import LinearizationNumeric
from .outputs import linearize_by_outputs, relative_degree
from .static import brunovsky, require_system, static_fl_test
from .transform import Linearization

__all__ = ["FeedbackLaw", "Linearization", "LinearizationNumeric", "brunovsky", "gain_array",
           "linearize_by_outputs", "relative_degree",
           "require_system", "static_fl_test"]

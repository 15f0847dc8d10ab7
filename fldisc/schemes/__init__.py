"""Discrete-time systems (``discrete``) and schemes: the schemes discretization maps induce (``base``), the
feedback-linearizable scheme of the main theorem with its certificate (``fl``), and the lifted
schemes beyond the θ-family: linear two-step methods on the augmented state (``multistep``) and
the exact discretization of the linear system (``exact``)."""

from .base import (euler_discretization, induced_parts, induced_scheme, linear_form,
                   linear_form_numeric)
from .discrete import DiscreteSystem, check_step, step_value
from .exact import ExactScheme, exact_linear_form, lifted_exact
from .family import FAMILY, scheme_family
from .fl import FLScheme, fl_discretization
from .multistep import TWO_STEP_METHODS, TwoStepScheme, lifted_two_step
from .standalone import MapSystem, discrete_system

__all__ = ["DiscreteSystem", "ExactScheme", "FAMILY", "FLScheme", "MapSystem", "TWO_STEP_METHODS", "TwoStepScheme", "check_step",
           "euler_discretization", "exact_linear_form", "fl_discretization", "induced_parts", "induced_scheme",
           "discrete_system", "lifted_exact", "lifted_two_step", "linear_form", "linear_form_numeric", "scheme_family", "step_value"]

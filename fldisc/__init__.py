"""fldisc: feedback-linearizable discretizations of nonlinear control systems.

The package behind the book on Jindal, Nicolau, Martín de Diego & Banavar, "Constructing Dynamic
Feedback Linearizable Discretizations" (arXiv:2406.00982). Lie bracket convention:
[a, b] = Db·a − Da·b, ad_f g = [f, g].
"""

import importlib

from . import errors, examples, flatness, grizzle, interop, maps, numeric, schemes, simulation
from ._frozen import clear_caches
from .flatness import forward_flatness_test
from .geometry import Distribution, ad, jacobian, lie_bracket, lie_derivative
from .grizzle import grizzle_test, kernel_distribution
from .linearization import (FeedbackLaw, Linearization, brunovsky, linearize_by_outputs,
                            relative_degree, static_fl_test)
from .linearization.output_search import (OutputSearch, check_linearizing_output, find_linearizing_output,
                                          output_codistribution)
from .maps import (AffineMap, DiscretizationMap, LiftedMap, backward_euler_map, forward_euler_map,
                   discretization_map_test, is_symmetric, lift_map, midpoint_map, theta_map)
from .schemes import (DiscreteSystem, FLScheme, discrete_system, euler_discretization,
                      fl_discretization, induced_scheme, linear_form, linear_form_numeric)
from .systems import ControlAffineSystem, DynamicCompensator, ExtendedSystem, extend
from .systems_general import InputExtension, NonlinearSystem, input_extension
from .simulation import LinearLaw, Trajectory, global_error, reference_trajectory, simulate
from .verdict import Step, Verdict, Witness

__version__ = "0.1.0"

__all__ = [
    "ControlAffineSystem", "DynamicCompensator", "ExtendedSystem", "extend",
    "InputExtension", "NonlinearSystem", "input_extension",
    "Distribution", "ad", "jacobian", "lie_bracket", "lie_derivative",
    "FeedbackLaw", "Linearization", "brunovsky", "linearize_by_outputs", "relative_degree",
    "static_fl_test", "OutputSearch", "check_linearizing_output", "find_linearizing_output",
    "output_codistribution", "Step", "Verdict", "Witness", "errors", "examples", "maps", "numeric", "schemes", "simulate",
    "simulation",
    "AffineMap", "DiscretizationMap", "LiftedMap", "backward_euler_map", "forward_euler_map",
    "discretization_map_test", "is_symmetric", "lift_map", "midpoint_map", "theta_map",
    "DiscreteSystem", "FLScheme", "euler_discretization", "fl_discretization", "induced_scheme",
    "linear_form", "linear_form_numeric", "grizzle", "grizzle_test", "interop", "kernel_distribution",
    "LinearLaw", "Trajectory", "global_error", "reference_trajectory", "plots", "widgets",
    "discrete_system", "flatness", "forward_flatness_test", "clear_caches",
]


def __getattr__(name):
    # fldisc.plots and fldisc.widgets need matplotlib (and, for the widget itself, ipywidgets):
    # they are imported on first use, so that ``import fldisc`` works without them.
    if name in ("plots", "widgets"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'fldisc' has no attribute {name!r}")

"""Closed loops, reference solutions, errors and stability (paper: Simulation Results).

- :func:`simulate` (``loops``): one trajectory or a batch, by the honest loop or generated C;
- :class:`LinearLaw` and the normalisation of controllers (``laws``);
- :class:`Trajectory` and :class:`Failure` (``trajectory``);
- :func:`reference_trajectory`: continuous, sampled, digital and replay loops (``references``);
- :func:`global_error`, :func:`local_error`, :func:`observed_order`, :func:`convergence_study`
  (``accuracy``);
- :func:`work_precision`: error against wall time, for several schemes and steps (``cost``);
- :func:`closed_loop_matrix`, :func:`closed_loop_eigenvalues`, :func:`largest_stable_step`
  (``stability``);
- :func:`digital_loop`, :func:`zoh_step`, :func:`prediction_error`: the digital controller on the
  continuous plant, in generated C (``digital``);
- :func:`design_law`, :func:`discrete_gain`: discrete designs in z (``designs``);
  :func:`outcomes`, :func:`largest_converging_step`, :func:`basin`: how far a controller carries
  on a loop (``basins``).
"""

from .accuracy import (ConvergenceStudy, controller_for_reference, convergence_study, global_error,
                       local_error, observed_order)
from .cost import WorkPrecision, work_precision
from ..linearization import gain_array
from .laws import LinearLaw
from .tracking import TrackingLaw
from .loops import DIVERGENCE_FACTOR, METHODS, initial_state, methods_for, simulate
from .references import LOOPS, REF_ATOL, REF_RTOL, exact_step, reference_trajectory
from .stability import closed_loop_eigenvalues, closed_loop_matrix, largest_stable_step, spectral_radius
from .trajectory import Failure, Trajectory
from .digital import digital_loop, prediction_error, zoh_step
from .designs import DESIGNS, chain_gain, design_law, discrete_gain, lqr_gain
from .basins import OUTCOMES, Basin, StepLimit, basin, horizon_for, largest_converging_step, outcomes

__all__ = ["Basin", "DESIGNS", "OUTCOMES", "StepLimit", "basin", "chain_gain", "design_law", "digital_loop",
           "discrete_gain", "horizon_for", "largest_converging_step", "lqr_gain", "outcomes", "prediction_error",
           "zoh_step",
           "ConvergenceStudy", "DIVERGENCE_FACTOR", "Failure", "LOOPS", "LinearLaw", "METHODS", "REF_ATOL",
           "REF_RTOL", "TrackingLaw", "Trajectory", "closed_loop_eigenvalues", "closed_loop_matrix", "controller_for_reference",
           "convergence_study", "exact_step", "gain_array", "global_error", "initial_state",
           "largest_stable_step", "local_error", "methods_for", "observed_order", "reference_trajectory",
           "simulate", "spectral_radius", "WorkPrecision", "work_precision"]

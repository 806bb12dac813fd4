"""Linear analysis and step responses of the robot and its cascaded controller.

What is here (issue 4):

* :func:`linearize_closed_loop`: Drake's ``Linearize`` / ``FirstOrderTaylorApproximation`` of
  the whole closed loop (plant, task-space controller eq. 17–19, angle mapper eq. 20–28, PFL
  eq. 29–33) at rest or with a tilt commanded; eigenvalues with each mode labelled by the
  states it moves.
* :func:`linearize_actuator_loop`: the inner loop alone (plant + PFL, ``α_d`` an input); with
  a matched model its α poles are exactly ``−ζ₂ωn₂ ± j ωn₂ sqrt(1 − ζ₂²)``.
* :func:`linearize_plant` and :func:`controllability`: the open-loop plant (input: the two
  torques) about rest and about steady straight rolling; rank and uncontrollable directions.
* :func:`alpha_step`, :func:`velocity_step`: nonlinear step responses simulated with Drake's
  ``Simulator`` and loggers, against the linear model (Drake ``LinearSystem`` in a Simulator)
  and the second-order formulas (:func:`step_metrics`, :func:`second_order_step_metrics`).
* :func:`write_analysis_report`: figures and a markdown report (``spherobot analyze``).
* :func:`rolling_modes`: the closed loop's exponents about steady rolling, in the frame that
  rolls with the shell (the snapshot's eigenvalues are not the motion's), and
  :func:`rolling_run`, the perturbed nonlinear run they predict (README, "Fast rolling").

**Jacobians come from Drake's AutoDiff** (``Linearize`` at equilibria,
``FirstOrderTaylorApproximation`` elsewhere). This works at rest because the task-space block
feeds the mapper a Cartesian tilt vector ``β1 â`` (``tilt.tilt_vector_for_acceleration``),
which is smooth through zero demand; the polar pair ``(β1, β2)`` has no derivative there.
Central differences of the same diagram (``jacobian="central_difference"``) remain as an
independent cross-check (tests: they agree to ~1e-8).
"""

from .controllability_rank import (
                                   TANGENT_STATE_NAMES,
                                   controllability,
                                   describe_uncontrollable,
                                   pbh_test,
                                   tangent_space_projection,
)
from .jacobians import label_modes, linearize_system
from .linearization import (
                                   linearize_actuator_loop,
                                   linearize_closed_loop,
                                   linearize_plant,
                                   make_actuator_loop,
                                   make_analysis_closed_loop,
                                   steady_rolling_state,
)
from .models import (
                                   REFERENCE_NAMES,
                                   ControllabilityResult,
                                   LinearModel,
                                   Mode,
                                   StepMetrics,
                                   StepResponse,
)
from .modes import designed_poles
from .report import write_analysis_report
from .rolling_modes import RollingModes, misalignment, rolling_modes, rolling_run
from .steps import (
                                   alpha_step,
                                   second_order_step,
                                   second_order_step_metrics,
                                   simulate_linear_step,
                                   step_metrics,
                                   velocity_step,
)

__all__ = [
    "LinearModel", "Mode", "StepMetrics", "StepResponse", "ControllabilityResult",
    "linearize_closed_loop", "linearize_actuator_loop", "linearize_plant",
    "make_analysis_closed_loop", "make_actuator_loop", "label_modes", "linearize_system",
    "controllability",
    "tangent_space_projection", "pbh_test", "describe_uncontrollable",
    "steady_rolling_state", "TANGENT_STATE_NAMES", "step_metrics", "second_order_step_metrics",
    "second_order_step", "designed_poles", "alpha_step", "velocity_step",
    "simulate_linear_step", "write_analysis_report", "REFERENCE_NAMES",
    "RollingModes", "rolling_modes", "rolling_run", "misalignment",
]

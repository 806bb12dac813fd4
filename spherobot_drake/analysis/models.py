"""Result types and names shared by the analysis modules."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.primitives import LinearSystem

from ..signals import ACTUATION, ALPHA_DESIRED, REFERENCE, TASK_SPACE_STATE

#: Names of the linear models' inputs and states, with units (from ``signals``).
REFERENCE_NAMES = REFERENCE.labels
TORQUE_NAMES = ACTUATION.labels
ALPHA_DESIRED_NAMES = ALPHA_DESIRED.labels
#: Names of the task-space block's states (velocity mode: ξ, then z when Kd > 0).
TASK_SPACE_STATE_NAMES = TASK_SPACE_STATE.labels

#: Central-difference step [state units] for Jacobians at non-differentiable points.
DIFFERENCE_STEP = 1e-6


# --------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------
@dataclasses.dataclass
class Mode:
    """One eigenvalue of a linear model and the states its eigenvector moves.

    ``participation``: ``(state name, |v_i| / max |v|)`` for the entries above the labelling
    threshold, largest first (eigenvector magnitudes in the states' own SI units).
    ``explanation``: why the mode is where it is (zero / marginal / designed modes).
    """

    eigenvalue: complex
    participation: list[tuple[str, float]]
    explanation: str = ""

    @property
    def states(self) -> list[str]:
        return [name for name, _ in self.participation]

    def describe(self) -> str:
        """One line: eigenvalue, main states, explanation."""
        lam = self.eigenvalue
        text = (f"{lam.real:+.6g}" + (f" {lam.imag:+.6g}j" if abs(lam.imag) > 0 else "")
                + ": " + ", ".join(f"{n.split(' ')[0]} {w:.2f}"
                                   for n, w in self.participation[:4]))
        return text + (f"  -- {self.explanation}" if self.explanation else "")


@dataclasses.dataclass
class LinearModel:
    """``δẋ = A δx + B δu (+ f0)``, ``δy = C δx + D δu`` about ``(x0, u0)``.

    ``f0`` is ``ẋ(x0, u0)``: zero at an equilibrium (``Linearize``), nonzero otherwise
    (``FirstOrderTaylorApproximation``: the model is the first-order Taylor expansion along a
    moving trajectory, valid for short horizons). ``method`` names how A and B were
    computed; ``autodiff_A`` holds Drake's AutoDiff A when ``method`` is central differences.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    f0: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    method: str
    is_equilibrium: bool
    modes: list[Mode] = dataclasses.field(default_factory=list)
    autodiff_A: np.ndarray | None = None
    description: str = ""

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A [1/s], sorted by real part then imaginary part."""
        return np.array([m.eigenvalue for m in self.modes])

    def linear_system(self) -> LinearSystem:
        """A Drake ``LinearSystem`` (A, B, C, D) of the deviation model (f0 ignored)."""
        return LinearSystem(self.A, self.B, self.C, self.D)


@dataclasses.dataclass
class StepMetrics:
    """Step-response figures of merit, relative to the step ``target − initial``.

    rise_time [s] (10 % → 90 %), overshoot [-] (fraction of the step, ≥ 0), peak_time [s],
    settling_time [s] (last exit from the ±``band`` band around the target),
    steady_state_error [signal units] (target − final value).
    """

    rise_time: float
    overshoot: float
    peak_time: float
    settling_time: float
    steady_state_error: float
    band: float = 0.02

    def as_row(self) -> str:
        return (f"{self.rise_time:.4f} | {100 * self.overshoot:.3f} % | {self.peak_time:.4f} | "
                f"{self.settling_time:.4f} | {self.steady_state_error:.3g}")


@dataclasses.dataclass
class StepResponse:
    """A simulated step: times, nonlinear and linear responses and their metrics."""

    name: str
    t: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    ideal: np.ndarray
    step: float
    metrics_nonlinear: StepMetrics
    metrics_linear: StepMetrics
    metrics_formula: StepMetrics
    damping_ratio: float
    natural_frequency: float

    @property
    def max_relative_difference(self) -> float:
        """``max |y_nonlinear − y_linear| / |step|`` [-]."""
        return float(np.max(np.abs(self.nonlinear - self.linear)) / abs(self.step))


@dataclasses.dataclass
class ControllabilityResult:
    """Rank test of ``(A, B)``: singular values of the scaled controllability matrix.

    ``uncontrollable``: orthonormal basis (columns) of the complement of the controllable
    subspace; ``labels`` names the states each basis vector moves.
    """

    rank: int
    size: int
    singular_values: np.ndarray
    tolerance: float
    uncontrollable: np.ndarray
    labels: list[str]
    pbh: list[tuple[complex, float]] = dataclasses.field(default_factory=list)

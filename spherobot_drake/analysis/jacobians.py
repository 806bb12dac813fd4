"""Linearisation of any Drake system at a point, and its eigenmodes (issue 4).

Jacobians come from Drake's AutoDiff (``Linearize`` at an equilibrium,
``FirstOrderTaylorApproximation`` elsewhere), or, as an independent cross-check, from central
differences of the same float system. ``linearization.py`` builds the robot's diagrams and
operating points and calls :func:`linearize_system`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import InputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation, Linearize

from .models import DIFFERENCE_STEP, LinearModel, Mode


def system_derivatives(system, x: np.ndarray, u: np.ndarray | None) -> np.ndarray:
    """``ẋ`` of a float Drake ``system`` at continuous state ``x`` with its input port 0 fixed
    at ``u`` (None: no input)."""
    context = system.CreateDefaultContext()
    context.SetContinuousState(x)
    if u is not None:
        system.get_input_port(0).FixValue(context, u)
    return system.EvalTimeDerivatives(context).CopyToVector()


def central_difference_jacobians(system, x0: np.ndarray, u0: np.ndarray | None,
                                 h: float = DIFFERENCE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """``(∂ẋ/∂x, ∂ẋ/∂u)`` of a float Drake system by central differences (step ``h``)."""
    def column(f, z, i):
        e = np.zeros_like(z)
        e[i] = h
        return (f(z + e) - f(z - e)) / (2.0 * h)
    A = np.column_stack([column(lambda z: system_derivatives(system, z, u0), x0, i)
                         for i in range(len(x0))])
    if u0 is None:
        return A, np.zeros((len(x0), 0))
    B = np.column_stack([column(lambda v: system_derivatives(system, x0, v), u0, i)
                         for i in range(len(u0))])
    return A, B


def linearize_system(system, x0: np.ndarray, u0: np.ndarray | None, *, jacobian: str,
                     state_names: Sequence[str], input_names: Sequence[str],
                     output_names: Sequence[str], description: str) -> LinearModel:
    """The :class:`~.models.LinearModel` of ``system`` at state ``x0`` and input ``u0``
    (None: no input), its modes labelled (:func:`label_modes`).

    Drake ``Linearize`` if ``(x0, u0)`` is an equilibrium (``|ẋ| <= 1e-10 max(1, |x0|)``),
    else ``FirstOrderTaylorApproximation`` (``f0`` then holds ``ẋ``); with
    ``jacobian="central_difference"``, A and B are central differences of the same system
    (step 1e-6) and Drake's AutoDiff A is kept as ``autodiff_A`` (a cross-check).
    """
    context = system.CreateDefaultContext()
    context.SetContinuousState(x0)
    if u0 is not None:
        system.get_input_port(0).FixValue(context, u0)
    f0 = system.EvalTimeDerivatives(context).CopyToVector()
    scale = max(1.0, float(np.max(np.abs(x0))))
    is_equilibrium = bool(np.max(np.abs(f0)) <= 1e-10 * scale)
    selection = {} if u0 is not None else {"input_port_index": InputPortSelection.kNoInput}
    if is_equilibrium:
        drake_model = Linearize(system, context, equilibrium_check_tolerance=1e-8, **selection)
        method = "Drake Linearize (AutoDiffXd)"
    else:
        drake_model = FirstOrderTaylorApproximation(system, context, **selection)
        method = "Drake FirstOrderTaylorApproximation (AutoDiffXd; not an equilibrium)"
    A, B = drake_model.A(), drake_model.B()
    C, D = drake_model.C(), drake_model.D()
    autodiff_A = None
    if jacobian == "central_difference":
        autodiff_A = A
        A, B = central_difference_jacobians(system, x0, u0)
        method = ("central differences of the Drake diagram (h = 1e-6), "
                  + ("an equilibrium" if is_equilibrium else "not an equilibrium")
                  + "; Drake's AutoDiff A kept as autodiff_A")
    elif jacobian != "autodiff":
        raise ValueError(f"jacobian = {jacobian!r} is invalid; allowed: 'auto', 'autodiff', "
                         "'central_difference'")
    if B.size == 0:
        B = np.zeros((len(x0), 0))
    model = LinearModel(A=A, B=B, C=C, D=D, x0=np.array(x0), u0=np.array(
        u0 if u0 is not None else []), f0=f0, state_names=tuple(state_names),
        input_names=tuple(input_names), output_names=tuple(output_names), method=method,
        is_equilibrium=is_equilibrium, autodiff_A=autodiff_A, description=description)
    model.modes = label_modes(A, model.state_names)
    return model


def label_modes(A: np.ndarray, state_names: Sequence[str], threshold: float = 0.2
                ) -> list[Mode]:
    """Eigenvalues of ``A`` with the states their eigenvectors move.

    An entry counts when ``|v_i| >= threshold · max |v|`` (eigenvector magnitudes in the
    states' SI units; angles and rates are O(1) so this is meaningful for this robot).
    Sorted by real part, then imaginary part; complex pairs appear twice (conjugates).
    """
    values, vectors = np.linalg.eig(A)
    order = np.lexsort((values.imag, values.real))
    modes = []
    for k in order:
        magnitude = np.abs(vectors[:, k])
        magnitude = magnitude / magnitude.max()
        idx = [i for i in np.argsort(-magnitude) if magnitude[i] >= threshold]
        modes.append(Mode(complex(values[k]), [(state_names[i], float(magnitude[i]))
                                               for i in idx]))
    return modes

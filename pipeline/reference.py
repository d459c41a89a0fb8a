"""Exact (and modal) reference solutions of a lumped model's receptance.

``direct`` and ``determinant`` are exact; ``modal-complex`` (first-order,
state-space modes) is exact for any viscous damping; ``modal-real`` (real normal
modes with modal damping, the paper's eqs. 37-39) ignores the off-diagonal modal
damping terms and so is approximate when the damping is not proportional.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
import scipy.linalg

from pipeline.errors import InvalidOptionError
from pipeline.frf import FRF, frozen
from pipeline.models.assembled import AssembledModel
from pipeline.models.lumped import LumpedModel

if TYPE_CHECKING:
    from pipeline.compute import Backend
    from pipeline.models.matrices import MatrixModel

REFERENCES = ("direct", "determinant", "modal-complex", "modal-real")


@dataclass(frozen=True)
class Modes:
    """Modes of a lumped model, sorted by frequency.

    Attributes
    ----------
    undamped_hz : ndarray, shape (n_modes_undamped,)
        Undamped natural frequencies from ``K phi = w^2 M phi``, Hz, one per
        mass-carrying mode (``n_dof`` when the mass matrix is regular).
    damped_hz : ndarray, shape (n_modes,)
        Damped natural frequencies ``|Im(lambda)| / 2 pi`` of the underdamped modes, Hz.
    damping_ratio : ndarray, shape (n_modes,)
        ``-Re(lambda) / |lambda|`` of the same modes.
    """

    undamped_hz: np.ndarray
    damped_hz: np.ndarray
    damping_ratio: np.ndarray


def _labels(
    model: LumpedModel, outputs: Sequence[str] | None, inputs: Sequence[str] | None
) -> tuple[list[int], list[int], tuple[str, ...], tuple[str, ...]]:
    outputs = model.dofs if outputs is None else tuple(outputs)
    inputs = model.dofs if inputs is None else tuple(inputs)
    return model.index(outputs), model.index(inputs), outputs, inputs


def direct(
    model: LumpedModel,
    frequency: np.ndarray,
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
) -> FRF:
    """``H = (K + j w C - w^2 M)^-1`` by a batched solve, columns ``inputs`` only."""
    rows, cols, outputs, inputs = _labels(model, outputs, inputs)
    rhs = np.zeros((len(frequency), len(model.dofs), len(cols)))
    rhs[:, cols, np.arange(len(cols))] = 1.0
    values = np.linalg.solve(model.dynamic_stiffness(frequency), rhs)[:, rows]
    return FRF(frequency, frozen(values), outputs, inputs, name="direct")


def determinant(
    model: LumpedModel,
    frequency: np.ndarray,
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
) -> FRF:
    """Cramer's rule (paper eq. 32): ``H_ij = (-1)^(i+j) det(Delta_ji) / det(Delta)``.

    ``Delta_ji`` is the dynamic stiffness with row ``j`` and column ``i`` removed.
    Cost grows as n^5 per line: meant for small models, as a cross-check of
    :func:`direct`.
    """
    rows, cols, outputs, inputs = _labels(model, outputs, inputs)
    delta = model.dynamic_stiffness(frequency)
    full = np.linalg.det(delta)
    n = len(model.dofs)
    values = np.empty((len(frequency), len(rows), len(cols)), dtype=np.complex128)
    for a, i in enumerate(rows):
        for b, j in enumerate(cols):
            keep_rows = [r for r in range(n) if r != j]
            keep_cols = [c for c in range(n) if c != i]
            minor = np.linalg.det(delta[:, keep_rows][:, :, keep_cols])
            values[:, a, b] = (-1) ** (i + j) * minor / full
    return FRF(frequency, values, outputs, inputs, name="determinant")


def _truncate(n_modes: int | None, available: int) -> int:
    if n_modes is None:
        return available
    if not 1 <= n_modes <= available:
        raise InvalidOptionError(f"n_modes must be between 1 and {available}, got {n_modes}")
    return n_modes


def modal_real(
    model: LumpedModel,
    frequency: np.ndarray,
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    *,
    n_modes: int | None = None,
) -> FRF:
    """Real normal modes with modal damping (paper eqs. 37-39).

    ``H_ij = sum_r phi_ir phi_jr / (w_r^2 - w^2 + j w c_r)`` with mass-normalised
    ``phi`` and ``c_r = phi_r^T C phi_r`` (i.e. ``2 xi_r w_r``); the off-diagonal
    terms of ``phi^T C phi`` are dropped, which is the error of this method.

    Parameters
    ----------
    n_modes : int, optional
        Keep the ``n_modes`` lowest modes (default: all).
    """
    rows, cols, outputs, inputs = _labels(model, outputs, inputs)
    eigenvalues, shapes = scipy.linalg.eigh(model.stiffness, model.mass)
    keep = _truncate(n_modes, eigenvalues.size)
    eigenvalues, shapes = eigenvalues[:keep], shapes[:, :keep]
    modal_damping = np.einsum("ir,ij,jr->r", shapes, model.damping, shapes)
    omega = 2.0 * np.pi * np.asarray(frequency)[:, None]
    denominator = eigenvalues[None, :] - omega**2 + 1j * omega * modal_damping[None, :]
    values = np.einsum("ir,jr,fr->fij", shapes[rows], shapes[cols], 1.0 / denominator)
    return FRF(frequency, values, outputs, inputs, name="modal-real")


def _state_space_modes(model: LumpedModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues, displacement part of the eigenvectors and modal 'a' constants."""
    n = len(model.dofs)
    zeros = np.zeros((n, n))
    a_matrix = np.block([[model.damping, model.mass], [model.mass, zeros]])
    b_matrix = np.block([[model.stiffness, zeros], [zeros, -model.mass]])
    # (A s + B) psi = 0, i.e. eig(-B, A)
    eigenvalues, vectors = scipy.linalg.eig(-b_matrix, a_matrix)
    order = np.lexsort((eigenvalues.imag, np.abs(eigenvalues)))
    eigenvalues, vectors = eigenvalues[order], vectors[:, order]
    scale = np.einsum("ir,ij,jr->r", vectors, a_matrix, vectors)
    return eigenvalues, vectors[:n], scale


def modal_complex(
    model: LumpedModel,
    frequency: np.ndarray,
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    *,
    n_modes: int | None = None,
) -> FRF:
    """First-order (state-space) modal superposition, exact for any viscous damping.

    ``H_ij = sum_r psi_ir psi_jr / (a_r (j w - lambda_r))`` over the 2n complex
    modes of ``(s A + B) psi = 0``, ``A = [[C, M], [M, 0]]``, ``B = [[K, 0], [0, -M]]``,
    ``a_r = psi_r^T A psi_r``.

    Parameters
    ----------
    n_modes : int, optional
        Keep the ``n_modes`` lowest-frequency modes, each with its complex
        conjugate (default: all n).
    """
    rows, cols, outputs, inputs = _labels(model, outputs, inputs)
    eigenvalues, shapes, scale = _state_space_modes(model)
    keep = 2 * _truncate(n_modes, len(model.dofs))
    eigenvalues, shapes, scale = eigenvalues[:keep], shapes[:, :keep], scale[:keep]
    s = 2j * np.pi * np.asarray(frequency)[:, None]
    weights = 1.0 / (scale[None, :] * (s - eigenvalues[None, :]))
    values = np.einsum("ir,jr,fr->fij", shapes[rows], shapes[cols], weights)
    return FRF(frequency, values, outputs, inputs, name="modal-complex")


def _finite(eigenvalues: np.ndarray) -> np.ndarray:
    """Drop the infinite eigenvalues that a singular mass matrix (massless DoFs) adds."""
    return eigenvalues[np.isfinite(eigenvalues)]


def modes(model: LumpedModel) -> Modes:
    """Undamped and damped natural frequencies and damping ratios of a model.

    Massless DoFs (a singular mass matrix, e.g. the suspension tops with
    ``m_d = 0``) are allowed: the eigenproblems are solved as generalised
    problems and their infinite eigenvalues dropped, so ``undamped_hz`` has one
    entry per mass-carrying mode and overdamped (real) poles are left out of
    ``damped_hz``.
    """
    n = len(model.dofs)
    undamped = np.sort(_finite(scipy.linalg.eigvals(model.stiffness, model.mass)).real)
    identity, zeros = np.eye(n), np.zeros((n, n))
    # first-order form s [[I, 0], [0, M]] x = [[0, I], [-K, -C]] x, regular for singular M
    eigenvalues = _finite(
        scipy.linalg.eigvals(
            np.block([[zeros, identity], [-model.stiffness, -model.damping]]),
            np.block([[identity, zeros], [zeros, model.mass]]),
        )
    )
    oscillating = eigenvalues[eigenvalues.imag > 0]
    oscillating = oscillating[np.argsort(oscillating.imag)]
    return Modes(
        np.sqrt(np.clip(undamped, 0.0, None)) / (2 * np.pi),
        oscillating.imag / (2 * np.pi),
        -oscillating.real / np.abs(oscillating),
    )


#: Reference solvers by method name.
SOLVERS: dict[str, Callable[..., FRF]] = {
    "direct": direct,
    "determinant": determinant,
    "modal-complex": modal_complex,
    "modal-real": modal_real,
}


def _sparse_direct(
    assembled: AssembledModel, method: str, frequency: np.ndarray, backend: Backend | None
) -> FRF:
    """A sparse assembly's receptance at its ``dofs`` by its own evaluation path."""
    if method != "direct":
        raise InvalidOptionError(
            f"reference method {method!r} needs a dense assembly; a sparse "
            "one (a large matrix model) is solved by 'direct' only"
        )
    model = cast("MatrixModel", assembled.model)  # a sparse assembly's (assembled.sparse)
    frf = model.frf(frequency, backend=backend)
    return FRF(frequency, frf.values, frf.outputs, frf.inputs, name=method, metadata=frf.metadata)


def solve(
    assembled: AssembledModel,
    method: str,
    frequency: np.ndarray,
    *,
    n_modes: int | None = None,
    backend: Backend | None = None,
) -> FRF:
    """A reference method on an assembly, on the assembly's physical DoFs.

    The method solves the assembly in its coordinates; with an output map
    ``T`` (modal substructures) the result is ``T H T^T``.

    Parameters
    ----------
    method : str
        A name of :data:`SOLVERS`.
    n_modes : int, optional
        Modes kept by the modal methods (default: all).
    backend : Backend, optional
        Where a sparse assembly's lines run (default: here).

    Returns
    -------
    FRF
        Receptance, shape (n_freq, n_dof, n_dof), labels ``assembled.dofs``.
    """
    if assembled.sparse:
        return _sparse_direct(assembled, method, frequency, backend)
    options = {"n_modes": n_modes} if method.startswith("modal") else {}
    frf = SOLVERS[method](assembled.model, frequency, **options)
    if assembled.output is None:
        return frf
    values = assembled.output @ frf.values @ assembled.output.T
    return FRF(frequency, values, assembled.dofs, assembled.dofs, name=method)

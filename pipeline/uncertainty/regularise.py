"""Interface regularisation chosen per line from the measurement's own noise estimate.

LM-FBS solves ``G x = B Y`` (``G = B Y B^T``) for the interface forces.  With noisy
FRFs, fixed TSVD / Tikhonov settings (:mod:`pipeline.coupling.regularise`) need a
parameter the user rarely knows.  Here the parameter is chosen per line:

``"discrepancy"`` (Morozov's principle with the residual's degrees of freedom)
    The largest Tikhonov ``alpha`` (or the smallest TSVD rank) whose residual
    ``|G x - B Y|_F`` does not exceed ``tau delta sqrt((k - p) / k)``: ``delta^2 =
    sum Var(rhs) + sum_c,e Var(G_ce) |x_e|^2`` is the expected squared norm of the
    noise in the ``k`` equations (first order, ``x`` the unregularised solution,
    entries independent) and ``p = sum f`` the effective rank (``f`` the filter
    factors): a solution of rank ``p`` leaves only the noise of ``k - p``
    directions in its residual.  Morozov's plain ``|r| <= tau delta`` assumes more
    equations than unknowns; on a square interface (the usual case, residual 0
    without regularisation) it over-regularises.
``"upre"`` (unbiased predictive risk, Mallows' C_L)
    The parameter minimising ``|G x - B Y|_F^2 + 2 (delta^2 / k) p``: an unbiased
    estimate (up to a constant) of ``E|G (x - x_true)|^2``.

Generalised cross-validation, which needs no noise level, is not offered: on
interfaces of a few DoFs it has too few equations to estimate the noise (on the
half-car's 2 x 2 interface it chose ``alpha`` up to 1 and was up to 5 noise
standard deviations worse than no regularisation).

``alpha`` is relative to the line's largest singular value, as in
:func:`pipeline.coupling.regularise.solve_interface`, and searched on a
logarithmic grid.  References: Morozov, *Methods for solving incorrectly posed
problems*, Springer 1984;
Mallows, Technometrics 15(4), 1973; Vogel, *Computational methods for inverse
problems*, SIAM 2002, sect. 7.1; Hansen, *Rank-deficient and discrete ill-posed
problems*, SIAM 1998, ch. 7.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from pipeline.coupling.assembly import Assembly
from pipeline.coupling.kernels import SignedSelection, gather
from pipeline.coupling.regularise import interface_matrix, solve_interface
from pipeline.errors import InvalidOptionError
from pipeline.uncertainty.estimate import MeasuredFRF

Rule = Literal["discrepancy", "upre"]
#: Relative Tikhonov parameters searched, from almost none to strong.
ALPHAS = np.logspace(-4.0, 0.0, 33)


@dataclass(frozen=True, eq=False)
class AutomaticRegularisation:
    """Coupled values with the interface regularisation chosen per line.

    Attributes
    ----------
    values : ndarray, shape (n_freq, n_outputs, n_inputs), complex
        Coupled receptance, m/N.
    parameter : ndarray, shape (n_freq,)
        Chosen relative ``alpha`` (Tikhonov) or rank (TSVD) of every line.
    residual, noise : ndarray, shape (n_freq,)
        ``|G x - B Y|_F`` of the chosen solution and the noise norm ``delta`` (m/N).
    method, rule : str
    """

    values: np.ndarray
    parameter: np.ndarray
    residual: np.ndarray
    noise: np.ndarray
    method: str
    rule: str


def _unsigned(selection: SignedSelection) -> SignedSelection:
    return replace(selection, sign=np.abs(selection.sign))


def equation_noise(
    assembly: Assembly, measured: Sequence[MeasuredFRF], x: np.ndarray, inputs: Sequence[str]
) -> np.ndarray:
    """``delta`` per line: expected Frobenius norm of the noise in ``G x = B Y``.

    Parameters
    ----------
    assembly : Assembly
    measured : sequence of MeasuredFRF
        Substructures with their uncertainty, in the order of ``assembly.frfs``.
    x : ndarray, shape (n_freq, k, n_inputs), complex
        Interface forces at which ``dG x`` is evaluated.
    inputs : sequence of str
        Columns of the right-hand side.

    Returns
    -------
    ndarray, shape (n_freq,), m/N
    """
    variances = [m.uncertainty.variance for m in measured]
    rows = _unsigned(assembly.constraints("output"))
    cols = _unsigned(assembly.constraints("input"))
    var_g = gather(variances, rows, cols).real  # (n_freq, k, k)
    var_rhs = gather(variances, rows, assembly.dofs(inputs, "input")).real
    return np.sqrt(var_rhs.sum(axis=(-2, -1)) + np.einsum("fce,fei->f", var_g, np.abs(x) ** 2))


def automatic_values(
    measured: Sequence[MeasuredFRF],
    interfaces: Sequence[Sequence[str]],
    outputs: Sequence[str],
    inputs: Sequence[str],
    *,
    method: Literal["tikhonov", "tsvd"] = "tikhonov",
    rule: Rule = "discrepancy",
    tau: float = 1.0,
) -> AutomaticRegularisation:
    """LM-FBS with the interface regularisation chosen per line by ``rule``.

    Parameters
    ----------
    measured : sequence of MeasuredFRF
        Substructure receptances (m/N) with their uncertainty (``"discrepancy"``).
    interfaces, outputs, inputs
        As for :func:`pipeline.coupling.methods.couple` (rigid pairs).
    method : {"tikhonov", "tsvd"}
    rule : {"discrepancy", "upre"}
    tau : float
        Safety factor of the discrepancy principle (1 by default).

    Raises
    ------
    InvalidOptionError
        An unknown method or rule, or ``tau <= 0``.
    """
    if method not in ("tikhonov", "tsvd") or rule not in ("discrepancy", "upre") or not tau > 0:
        raise InvalidOptionError(
            f"automatic regularisation: method must be 'tikhonov' or 'tsvd', rule "
            f"'discrepancy' or 'upre', tau > 0; got method={method!r}, "
            f"rule={rule!r}, tau={tau!r}"
        )
    assembly = Assembly.of([m.frf for m in measured], interfaces)
    blocks = [m.frf.values for m in measured]
    interface = interface_matrix(assembly, blocks)
    rhs = gather(blocks, assembly.constraints("output"), assembly.dofs(inputs, "input"))
    k = interface.shape[-1]
    grid = list(ALPHAS[::-1]) if method == "tikhonov" else list(range(1, k + 1))
    options = [{"alpha": float(a)} if method == "tikhonov" else {"rank": int(a)} for a in grid]
    solutions = [solve_interface(interface, rhs, method=method, **o) for o in options]
    x = np.stack([s[0] for s in solutions])  # (n_grid, n_freq, k, m)
    residual = np.linalg.norm(interface @ x - rhs, axis=(-2, -1))  # (n_grid, n_freq)
    noise = equation_noise(assembly, measured, np.linalg.solve(interface, rhs), inputs)
    kept = np.stack([s[1]["rank"] for s in solutions])  # (n_grid, n_freq)
    if rule == "discrepancy":  # the grid runs from strongest to weakest regularisation
        consistent = residual <= tau * noise * np.sqrt((k - kept) / k)
        choice = np.where(consistent.any(axis=0), np.argmax(consistent, axis=0), len(grid) - 1)
    else:
        choice = np.argmin(residual**2 + 2.0 * noise**2 * kept / k, axis=0)
    lines = np.arange(interface.shape[0])
    chosen = x[choice, lines]
    columns = gather(blocks, assembly.dofs(outputs, "output"), assembly.constraints("input"))
    values = gather(blocks, assembly.dofs(outputs, "output"), assembly.dofs(inputs, "input"))
    return AutomaticRegularisation(
        values - columns @ chosen,
        np.asarray(grid)[choice],
        residual[choice, lines],
        noise,
        method,
        rule,
    )

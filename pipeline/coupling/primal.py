"""Primal (impedance) coupling: invert each substructure, assemble, invert back.

Primal assembly is the classical impedance coupling of de Klerk, Rixen &
Voormeeren (AIAA J. 46(5), 2008, section III.A): each substructure's receptance
``Y_s`` is inverted to its dynamic stiffness ``Z_s = Y_s^-1``; the stiffnesses are
summed on the unique set of assembled DoFs with the Boolean localisation
``Z = sum_s L_s^T Z_s L_s`` (a rigid interface pair is one assembled DoF, a bushing
adds ``1 / Y_bush`` between the two DoFs of its pair); the assembled receptance is
``Z^-1``, of which only the requested input columns are solved for.

It is algebraically the same operation as LM-FBS (the dual assembly in
:mod:`pipeline.coupling.methods`): on identical input data the two agree to
round-off, noisy or not.  It needs the *full square* receptance of every
substructure (every DoF both measured and excited), which LM-FBS does not: LM-FBS
needs only the rows and columns of the interface and of the requested DoFs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from pipeline.coupling.assembly import Assembly, Bushing, Pair
from pipeline.coupling.methods import DEFAULT_MEMORY_BUDGET_MB
from pipeline.errors import DimensionError
from pipeline.frf import FRF


def assembled_dofs(assembly: Assembly) -> dict[str, int]:
    """Index of every substructure DoF in the primal (assembled) DoF set.

    The two DoFs of a rigid interface pair (and chains of rigid pairs) share one
    index; a bushing keeps its two DoFs apart.

    Raises
    ------
    DimensionError
        A substructure whose output and input DoFs differ: its receptance cannot
        be inverted.
    """
    for frf in assembly.frfs:
        if frf.outputs != frf.inputs:
            raise DimensionError(
                f"primal coupling inverts the receptance of substructure {frf.name!r}, so it "
                f"needs a square FRF with the same output and input DoFs in the same order; "
                f"got outputs {list(frf.outputs)} and inputs {list(frf.inputs)}. Measure "
                "the missing entries or use method 'lm-fbs', which needs only the interface "
                "rows and columns")
    parent = {label: label for frf in assembly.frfs for label in frf.outputs}

    def root(label: str) -> str:
        while parent[label] != label:
            label = parent[label]
        return label

    for (a, b), bushing in zip(assembly.pairs, assembly.bushings):
        if bushing is None:
            parent[root(b)] = root(a)
    roots = list(dict.fromkeys(root(label) for label in parent))
    return {label: roots.index(root(label)) for label in parent}


def _lines_per_chunk(n_lines: int, per_line_values: int, budget_mb: float) -> int:
    return int(max(1, min(n_lines, budget_mb * 1e6 // (16 * 3 * per_line_values))))


def primal_values(
    assembly: Assembly, blocks: Sequence[np.ndarray], outputs: Sequence[str],
    inputs: Sequence[str], *, memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> np.ndarray:
    """Array-level primal coupling with substituted substructure values.

    Parameters
    ----------
    assembly : Assembly
        Labels, interface pairs and bushings (its FRFs give the labels only).
    blocks : sequence of ndarray, each shape (..., n_freq, n_s, n_s)
        Square receptances (m/N) of the substructures in the order of
        ``assembly.frfs``; leading batch axes (Monte Carlo trials) are coupled
        independently.
    outputs, inputs : sequence of str
        Requested DoFs (any DoF of a rigid pair names the same assembled DoF).
    memory_budget_mb : float
        Bound on the working arrays per frequency chunk, in MB.

    Returns
    -------
    ndarray, shape (..., n_freq, n_outputs, n_inputs), complex
        Coupled receptance in m/N.
    """
    index = assembled_dofs(assembly)
    for label in (*outputs, *inputs):
        assembly.locate(label, "output")  # UnknownDofError naming the known DoFs
    rows, cols = [index[label] for label in outputs], [index[label] for label in inputs]
    n_dofs = max(index.values()) + 1
    batch = blocks[0].shape[:-2]
    n_lines = batch[-1]
    values = np.empty(batch + (len(rows), len(cols)), dtype=np.complex128)
    trials = int(np.prod(batch[:-1], dtype=np.int64))
    step = _lines_per_chunk(n_lines, trials * (n_dofs * (n_dofs + len(cols))
                                               + sum(b.shape[-1] ** 2 for b in blocks)),
                            memory_budget_mb)
    bushing = assembly.bushing_receptance()
    for start in range(0, n_lines, step):
        lines = slice(start, min(start + step, n_lines))
        stiffness = _assembled_stiffness(assembly, blocks, index, n_dofs, bushing, lines)
        unit = np.zeros(stiffness.shape[:-1] + (len(cols),), dtype=np.complex128)
        unit[..., cols, np.arange(len(cols))] = 1.0
        values[..., lines, :, :] = np.linalg.solve(stiffness, unit)[..., rows, :]
    return values


def _assembled_stiffness(assembly: Assembly, blocks: Sequence[np.ndarray],
                         index: Mapping[str, int], n_dofs: int, bushing: np.ndarray | None,
                         lines: slice) -> np.ndarray:
    """``sum_s L_s^T Y_s^-1 L_s`` plus the bushings, shape (..., n_lines, n_dofs, n_dofs)."""
    batch = blocks[0][..., lines, :, :].shape[:-2]
    stiffness = np.zeros(batch + (n_dofs, n_dofs), dtype=np.complex128)
    for frf, block in zip(assembly.frfs, blocks):
        where = np.array([index[label] for label in frf.outputs])
        stiffness[..., where[:, None], where[None, :]] += np.linalg.inv(block[..., lines, :, :])
    if bushing is not None:
        for k, ((a, b), element) in enumerate(zip(assembly.pairs, assembly.bushings)):
            if element is None:
                continue
            z = 1.0 / bushing[lines, k]
            i, j = index[a], index[b]
            stiffness[..., i, i] += z
            stiffness[..., j, j] += z
            stiffness[..., i, j] -= z
            stiffness[..., j, i] -= z
    return stiffness


def couple_primal(
    frfs: Sequence[FRF], interfaces: Sequence[Sequence[str]], *,
    outputs: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
    interface_compliance: Mapping[Pair, Bushing] | None = None,
    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> FRF:
    """Couple labelled substructure receptances by primal (impedance) assembly.

    Parameters
    ----------
    frfs : sequence of FRF
        Square receptances (m/N) on one frequency axis, disjoint DoF labels.
    interfaces : sequence of (dof_a, dof_b)
        Pairs made compatible (``u_a = u_b``) or joined by a bushing.
    outputs, inputs : sequence of str, optional
        Requested DoFs; default every assembled DoF once, a rigid pair under its
        first label (as :func:`pipeline.coupling.couple`).
    interface_compliance : mapping of (dof_a, dof_b) to Bushing, optional
        Flexible interface pairs; the others are rigid.
    memory_budget_mb : float
        Bound on the working arrays per frequency chunk, in MB.

    Returns
    -------
    FRF
        Coupled receptance, shape (n_freq, n_outputs, n_inputs).
    """
    assembly = Assembly.of(frfs, interfaces, interface_compliance)
    outputs = assembly.default_labels("output") if outputs is None else tuple(outputs)
    inputs = assembly.default_labels("input") if inputs is None else tuple(inputs)
    values = primal_values(assembly, [frf.values for frf in assembly.frfs], outputs, inputs,
                           memory_budget_mb=memory_budget_mb)
    return FRF(assembly.frfs[0].frequency, values, outputs, inputs,
               name="+".join(f.name for f in assembly.frfs))

"""Jetmundsen's two-substructure formula (the paper's eq. 10) on batched arrays.

For substructures A and B joined at interface DoFs c (``c_A`` in A, ``c_B`` in B),

    H = blockdiag(Y_A, Y_B) - [Y_A[:, c_A]; -Y_B[:, c_B]] G^-1 R,
    G = Y_A[c_A, c_A] + Y_B[c_B, c_B] (+ Y_bush),

where the row block ``R`` is, as printed in eq. 10, the transpose of the column
block, ``[Y_A[:, c_A]; -Y_B[:, c_B]]^T`` (it assumes reciprocity, ``Y = Y^T``, and
needs only the interface columns to be measured), or, in the *measured* variant,
the measured rows ``[Y_A[c_A, :], -Y_B[c_B, :]]``.  The measured variant is the
dual (LM-FBS) assembly written blockwise; both variants agree with it on
reciprocal data.  This module computes both from one factorisation of G and does
not form any Boolean matrix, so it is an independent implementation to check
:func:`pipeline.coupling.methods.coupled_values` against.

References
----------
Jetmundsen, Bielawa & Flannelly, "Generalized frequency domain substructure
synthesis", J. American Helicopter Society 33(1), 1988.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.coupling.assembly import Assembly
from pipeline.coupling.methods import DEFAULT_MEMORY_BUDGET_MB
from pipeline.errors import DimensionError

#: Row-block variants: ``transposed`` is eq. 10 as printed, ``measured`` uses B Y.
ROW_BLOCKS = ("transposed", "measured")
_SIGN = (1.0, -1.0)
#: Interface DoFs of A and of B as (output position, input position), in pair order.
Sides = tuple[list[tuple[int, int]], list[tuple[int, int]]]
#: Per substructure: (positions among the requested labels, positions in the block).
Places = list[tuple[np.ndarray, np.ndarray]]


def _interface(assembly: Assembly) -> Sides:
    """Interface DoFs of A and of B as ``(output position, input position)``, pair order."""
    if len(assembly.frfs) != 2:
        raise DimensionError(
            f"Jetmundsen's eq. 10 joins exactly two substructures, got {len(assembly.frfs)} "
            f"({[f.name for f in assembly.frfs]}); use method 'lm-fbs' for more")
    sides: Sides = ([], [])
    for pair in assembly.pairs:
        ends = [assembly.locate(label, "output") for label in pair]
        if ends[0][0] == ends[1][0]:
            raise DimensionError(f"interface pair {pair} lies inside substructure "
                                 f"{assembly.frfs[ends[0][0]].name!r}; eq. 10 needs one DoF "
                                 "in each substructure")
        for label, (s, position) in zip(pair, ends):
            sides[s].append((position, assembly.locate(label, "input")[1]))
    return sides


def jetmundsen_values(
    assembly: Assembly, blocks: Sequence[np.ndarray], outputs: Sequence[str],
    inputs: Sequence[str], *, row_blocks: Sequence[str] = ROW_BLOCKS,
    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> tuple[np.ndarray, ...]:
    """Eq. 10 with one or both row-block variants, from one solve of G.

    Parameters
    ----------
    assembly : Assembly
        Two substructures, their interface pairs and bushings (labels only).
    blocks : sequence of two ndarray, each shape (..., n_freq, n_out_s, n_in_s)
        Receptances (m/N) of A and B; leading batch axes (trials) are coupled
        independently.
    outputs, inputs : sequence of str
        Requested DoFs.
    row_blocks : sequence of {"transposed", "measured"}
        Variants to compute, in the order returned.
    memory_budget_mb : float
        Bound on the working arrays per frequency chunk, in MB.

    Returns
    -------
    tuple of ndarray, each shape (..., n_freq, n_outputs, n_inputs), complex
        Coupled receptance (m/N) per variant.
    """
    unknown = [v for v in row_blocks if v not in ROW_BLOCKS]
    if unknown:
        raise DimensionError(f"row_blocks must be among {ROW_BLOCKS}, got {unknown}")
    sides = _interface(assembly)
    places = [_places(assembly, sides, labels, axis)
              for labels, axis in ((outputs, "output"), (inputs, "input"), (inputs, "output"))]
    bushing = assembly.bushing_receptance()
    batch = blocks[0].shape[:-2]
    n_lines, k = batch[-1], len(sides[0])
    results = tuple(np.empty(batch + (len(outputs), len(inputs)), dtype=np.complex128)
                    for _ in row_blocks)
    per_line = int(np.prod(batch[:-1], dtype=np.int64)) * (
        len(outputs) * (k + len(inputs) * (1 + len(row_blocks))) + 2 * k * len(inputs))
    step = int(max(1, min(n_lines, memory_budget_mb * 1e6 // (32 * per_line))))
    for start in range(0, n_lines, step):
        lines = slice(start, min(start + step, n_lines))
        chunk = [block[..., lines, :, :] for block in blocks]
        solved = np.linalg.solve(_interface_matrix(chunk, sides, bushing, lines),
                                 np.concatenate([_row_block(chunk, sides, places, v)
                                                 for v in row_blocks], axis=-1))
        uncoupled, columns = _uncoupled_and_columns(chunk, sides, places)
        for v, result in enumerate(results):
            part = solved[..., v * len(inputs):(v + 1) * len(inputs)]
            result[..., lines, :, :] = uncoupled - columns @ part
    return results



def _places(assembly: Assembly, sides: Sides, labels: Sequence[str], axis: str) -> Places:
    """Per substructure: positions among ``labels`` and inside the substructure block."""
    found = [assembly.locate(label, axis) for label in labels]
    return [(np.array([i for i, (t, _) in enumerate(found) if t == s], dtype=np.intp),
             np.array([p for t, p in found if t == s], dtype=np.intp)) for s in range(2)]


def _interface_matrix(chunk: Sequence[np.ndarray], sides: Sides, bushing: np.ndarray | None,
                      lines: slice) -> np.ndarray:
    """``G = Y_A[c_A, c_A] + Y_B[c_B, c_B] (+ Y_bush)``, shape (..., n_lines, k, k)."""
    g = sum(block[..., [o for o, _ in side], :][..., [i for _, i in side]]
            for block, side in zip(chunk, sides))
    if bushing is not None:
        k = len(sides[0])
        g[..., np.arange(k), np.arange(k)] += bushing[lines]
    return g


def _row_block(chunk: Sequence[np.ndarray], sides: Sides, places: list[Places],
               variant: str) -> np.ndarray:
    """The row block ``R`` of eq. 10, shape (..., n_lines, k, n_inputs)."""
    n_inputs = sum(where.size for where, _ in places[1])
    rows = np.empty(chunk[0].shape[:-2] + (len(sides[0]), n_inputs), dtype=np.complex128)
    for s, (block, side) in enumerate(zip(chunk, sides)):
        if variant == "measured":
            where, local = places[1][s]
            part = block[..., [o for o, _ in side], :][..., local]
        else:  # the transpose of the measured rows Y[input, c]
            where, local = places[2][s]
            part = np.swapaxes(block[..., local, :][..., [i for _, i in side]], -1, -2)
        rows[..., where] = _SIGN[s] * part
    return rows


def _uncoupled_and_columns(chunk: Sequence[np.ndarray], sides: Sides, places: list[Places]
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``blockdiag(Y_A, Y_B)`` restricted to the requested DoFs and the column block."""
    n_out = sum(where.size for where, _ in places[0])
    n_in = sum(where.size for where, _ in places[1])
    batch = chunk[0].shape[:-2]
    uncoupled = np.zeros(batch + (n_out, n_in), dtype=np.complex128)
    columns = np.empty(batch + (n_out, len(sides[0])), dtype=np.complex128)
    for s, (block, side) in enumerate(zip(chunk, sides)):
        out_where, out_local = places[0][s]
        in_where, in_local = places[1][s]
        rows = block[..., out_local, :]
        uncoupled[..., out_where[:, None], in_where[None, :]] = rows[..., in_local]
        columns[..., out_where, :] = _SIGN[s] * rows[..., [i for _, i in side]]
    return uncoupled, columns

"""Coupling and decoupling of labelled FRFs: LM-FBS and Jetmundsen's formula.

References
----------
de Klerk, Rixen & Voormeeren, "General framework for dynamic substructuring:
history, review and classification of techniques", AIAA J. 46(5), 2008.
Jetmundsen, Bielawa & Flannelly, "Generalized frequency domain substructure
synthesis", J. American Helicopter Society 33(1), 1988.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from pipeline.coupling.assembly import Assembly, Bushing, Pair
from pipeline.coupling.kernels import SignedSelection, condition_number, gather
from pipeline.errors import (DimensionError, IllConditionedInterfaceWarning,
                             SingularInterfaceError)
from pipeline.frf import FRF

METHODS = ("lm-fbs", "jetmundsen")
#: Interface condition number above which a warning is issued.
ILL_CONDITIONED = 1e8
#: Above this the interface matrix is numerically singular (fewer than ~3 digits left).
SINGULAR = 1e-3 / np.finfo(np.float64).eps
DEFAULT_MEMORY_BUDGET_MB = 512.0


def couple(
    frfs: Sequence[FRF],
    interfaces: Sequence[Sequence[str]],
    *,
    method: str = "lm-fbs",
    outputs: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    interface_compliance: Mapping[Pair, Bushing] | None = None,
    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> FRF:
    """Couple free substructure receptances at interface DoF pairs.

    Parameters
    ----------
    frfs : sequence of FRF
        Receptances (m/N) of the substructures, on one frequency axis, with
        disjoint DoF labels.  Each must measure and excite its interface DoFs.
    interfaces : sequence of (dof_a, dof_b)
        Pairs made compatible (``u_a = u_b``, or joined by a bushing).
    method : {"lm-fbs", "jetmundsen"}
        ``"lm-fbs"``: ``Y - (Y B^T) (B Y B^T + Y_bush)^-1 (B Y)`` with the measured
        rows ``B Y`` and columns ``Y B^T``, any number of substructures.
        ``"jetmundsen"``: eq. 10 of the paper for two substructures, more by
        successive coupling; its row block is the transpose of the column block,
        so it assumes reciprocity (identical to LM-FBS on reciprocal data).
    outputs, inputs : sequence of str, optional
        Requested response and excitation DoFs; only these are computed.
        Default: every DoF once, an interface pair under its first label
        (with a bushing both DoFs of the pair remain, as distinct points).
    interface_compliance : mapping of (dof_a, dof_b) to Bushing, optional
        Flexible interfaces; pairs not listed are rigid.
    memory_budget_mb : float
        Bound on the working arrays per frequency chunk, in MB.

    Returns
    -------
    FRF
        Coupled receptance, shape (n_freq, n_outputs, n_inputs).  Its metadata
        holds ``interface_condition_number``, shape (n_freq,).
    """
    if method not in METHODS:
        raise DimensionError(f"unknown coupling method {method!r}; choose one of {METHODS}")
    assembly = Assembly.of(frfs, interfaces, interface_compliance)
    outputs = assembly.default_labels("output") if outputs is None else tuple(outputs)
    inputs = assembly.default_labels("input") if inputs is None else tuple(inputs)
    if method == "jetmundsen":
        return _jetmundsen_successive(assembly, outputs, inputs, memory_budget_mb)
    return _coupled(assembly, outputs, inputs, transpose_rows=False,
                    memory_budget_mb=memory_budget_mb)


def decouple(
    assembled: FRF, removed: FRF, interfaces: Sequence[Sequence[str]], *,
    outputs: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
) -> FRF:
    """Remove a substructure from an assembly (LM-FBS with ``-Y_removed``).

    Parameters
    ----------
    assembled : FRF
        Receptance of the assembly that contains ``removed``.
    removed : FRF
        Receptance of the part to subtract, e.g. a dummy point mass.
    interfaces : sequence of (dof_in_assembled, dof_in_removed)
        Where the removed part is attached.
    outputs, inputs : sequence of str, optional
        Default: the DoFs of ``assembled``.

    Returns
    -------
    FRF
        Receptance of the assembly without ``removed``.
    """
    negative = replace(-removed, name=f"-{removed.name}")
    result = couple([assembled, negative], interfaces,
                    outputs=assembled.outputs if outputs is None else outputs,
                    inputs=assembled.inputs if inputs is None else inputs)
    return replace(result, name=f"{assembled.name} - {removed.name}")


def point_masses(frequency: np.ndarray, masses: Mapping[str, float], name: str = "masses"
                 ) -> FRF:
    """Receptance ``-1 / (m w^2)`` of unconnected point masses (kg) on the given DoFs."""
    omega = 2.0 * np.pi * np.asarray(frequency, dtype=np.float64)
    labels = tuple(masses)
    values = np.zeros((omega.size, len(labels), len(labels)), dtype=np.complex128)
    for i, label in enumerate(labels):
        values[:, i, i] = -1.0 / (masses[label] * omega**2)
    return FRF(frequency, values, labels, labels, name=name)


# ----------------------------------------------------------------- internals
def _chunk_lines(n_lines: int, n_out: int, n_in: int, k: int, budget_mb: float) -> int:
    """Frequency lines per chunk so that the working arrays fit the budget."""
    per_line = 16 * (n_out * n_in + n_out * k + k * n_in + 2 * k * k) * 2
    return int(max(1, min(n_lines, budget_mb * 1e6 // per_line)))


def coupled_values(
    assembly: Assembly, blocks: Sequence[np.ndarray], outputs: Sequence[str],
    inputs: Sequence[str], *, transpose_rows: bool = False,
    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> tuple[np.ndarray, np.ndarray]:
    """Array-level coupling of ``assembly`` with substituted substructure values.

    Parameters
    ----------
    assembly : Assembly
        Labels, interface pairs and bushings (its FRFs give the labels only).
    blocks : sequence of ndarray, each shape (..., n_freq, n_out_s, n_in_s)
        Values of each substructure, in the order of ``assembly.frfs``; leading
        batch axes (e.g. Monte Carlo trials) are coupled independently.
    outputs, inputs : sequence of str
        Requested DoFs.
    transpose_rows : bool
        Use ``(Y B^T)^T`` in place of the measured rows ``B Y`` (eq. 10 as printed).
    memory_budget_mb : float
        Bound on the working arrays per frequency chunk, in MB.

    Returns
    -------
    values : ndarray, shape (..., n_freq, n_outputs, n_inputs)
    condition : ndarray, shape (..., n_freq)
        Condition number of the interface matrix at each line.
    """
    rows, cols = assembly.dofs(outputs, "output"), assembly.dofs(inputs, "input")
    con_rows, con_cols = assembly.constraints("output"), assembly.constraints("input")
    input_rows = assembly.dofs(inputs, "output") if transpose_rows else None
    bushing = assembly.bushing_receptance()
    batch = blocks[0].shape[:-2]
    n_lines = batch[-1]
    values = np.empty(batch + (len(outputs), len(inputs)), dtype=np.complex128)
    condition = np.empty(batch)
    batch_size = int(np.prod(batch[:-1], dtype=np.int64))
    step = _chunk_lines(n_lines, len(outputs) * batch_size, len(inputs), len(assembly.pairs),
                        memory_budget_mb)
    for start in range(0, n_lines, step):
        lines = slice(start, min(start + step, n_lines))
        condition[..., lines] = _update_chunk(blocks, rows, cols, con_rows, con_cols,
                                              input_rows, bushing, lines,
                                              values[..., lines, :, :])
    return values, condition


def _coupled(assembly: Assembly, outputs: tuple[str, ...], inputs: tuple[str, ...], *,
             transpose_rows: bool, memory_budget_mb: float) -> FRF:
    frequency = assembly.frfs[0].frequency
    values, condition = coupled_values(assembly, [frf.values for frf in assembly.frfs],
                                       outputs, inputs, transpose_rows=transpose_rows,
                                       memory_budget_mb=memory_budget_mb)
    _check_condition(condition, frequency, assembly.pairs)
    return FRF(frequency, values, outputs, inputs, name="+".join(f.name for f in assembly.frfs),
               metadata={"interface_condition_number": condition})


def _update_chunk(blocks: list[np.ndarray], rows: SignedSelection, cols: SignedSelection,
                  con_rows: SignedSelection, con_cols: SignedSelection,
                  input_rows: SignedSelection | None, bushing: np.ndarray | None,
                  lines: slice, out: np.ndarray) -> np.ndarray:
    """Write ``Y_oi - U G^-1 V`` for one chunk of lines into ``out``; return cond(G)."""
    interface = gather(blocks, con_rows, con_cols, lines)
    if bushing is not None:
        interface[..., np.arange(con_rows.size), np.arange(con_rows.size)] += bushing[lines, :]
    column_block = gather(blocks, rows, con_cols, lines)
    if input_rows is None:
        row_block = gather(blocks, con_rows, cols, lines)
    else:
        row_block = np.swapaxes(gather(blocks, input_rows, con_cols, lines), -1, -2)
    condition = condition_number(interface)
    gather(blocks, rows, cols, lines, out=out)
    solvable = condition < SINGULAR
    if np.all(solvable):
        out -= column_block @ np.linalg.solve(interface, row_block)
    else:  # leave the unsolvable lines uncoupled; the caller reports them
        out[solvable] -= column_block[solvable] @ np.linalg.solve(interface[solvable],
                                                                   row_block[solvable])
    return condition


def _check_condition(condition: np.ndarray, frequency: np.ndarray, pairs: tuple[Pair, ...]
                     ) -> None:
    bad = ~(condition < SINGULAR)
    if np.any(bad):
        where = ", ".join(f"{f:g}" for f in frequency[bad][:5])
        raise SingularInterfaceError(
            f"the interface matrix B Y B^T of pairs {list(pairs)} is singular at "
            f"{int(bad.sum())} lines ({where} Hz ...); check for redundant pairs (a loop of "
            "constraints), interface DoFs without flexibility, or NaN in the FRFs"
        )
    worst = int(np.argmax(condition))
    if condition[worst] > ILL_CONDITIONED:
        warnings.warn(
            f"interface matrix of pairs {list(pairs)} is ill-conditioned (cond = "
            f"{condition[worst]:.3g} at {frequency[worst]:g} Hz); noise in the interface "
            "FRFs will be amplified",
            IllConditionedInterfaceWarning, stacklevel=3,
        )


def _jetmundsen_successive(assembly: Assembly, outputs: tuple[str, ...],
                           inputs: tuple[str, ...], memory_budget_mb: float) -> FRF:
    """Eq. 10 on two substructures at a time, in the order of the FRFs."""
    alias: dict[str, str] = {}
    current, rest = assembly.frfs[0], list(assembly.frfs[1:])
    pending = list(zip(assembly.pairs, assembly.bushings))
    while rest:
        partner = next((frf for frf in rest if any(_joins(current, frf, p, alias)
                                                   for p, _ in pending)), None)
        if partner is None:
            raise DimensionError(
                f"substructures {[f.name for f in rest]} are not connected to "
                f"{current.name!r} by any interface pair"
            )
        rest.remove(partner)
        step = [(p, b) for p, b in pending if _joins(current, partner, p, alias)]
        pending = [item for item in pending if item not in step]
        pairs = [_oriented(p, current, alias) for p, _ in step]
        pair_assembly = Assembly.of(
            [current, partner], pairs,
            {pair: b for pair, (_, b) in zip(pairs, step) if b is not None},
        )
        last = not rest
        current = _coupled(
            pair_assembly,
            tuple(alias.get(o, o) for o in outputs) if last else pair_assembly.default_labels("output"),
            tuple(alias.get(i, i) for i in inputs) if last else pair_assembly.default_labels("input"),
            transpose_rows=True, memory_budget_mb=memory_budget_mb,
        )
        alias.update({b: alias.get(a, a) for (a, b), bush in zip(pairs, [b for _, b in step])
                      if bush is None})
    if pending:
        raise DimensionError(
            f"interface pairs {[p for p, _ in pending]} close a loop or join a substructure "
            "to itself; Jetmundsen's two-substructure formula cannot apply them: use "
            "method='lm-fbs'"
        )
    return replace(current.select(tuple(alias.get(o, o) for o in outputs),
                                  tuple(alias.get(i, i) for i in inputs)),
                   outputs=outputs, inputs=inputs,
                   name="+".join(f.name for f in assembly.frfs))


def _has(frf: FRF, label: str, alias: Mapping[str, str]) -> bool:
    return alias.get(label, label) in frf.outputs


def _joins(a: FRF, b: FRF, pair: Pair, alias: Mapping[str, str]) -> bool:
    x, y = pair
    return (_has(a, x, alias) and _has(b, y, alias)) or (_has(a, y, alias) and _has(b, x, alias))


def _oriented(pair: Pair, current: FRF, alias: Mapping[str, str]) -> Pair:
    x, y = (alias.get(label, label) for label in pair)
    return (x, y) if x in current.outputs else (y, x)

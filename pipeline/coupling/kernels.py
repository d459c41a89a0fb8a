"""Array kernels of frequency-based substructuring (no labels, no validation).

Substructures are kept as separate blocks ``Y_s`` of shape (n_lines, n_out_s, n_in_s);
the block-diagonal matrix of all substructures is never formed.  A *signed
selection* is a pair of index arrays per side of a constraint: every row (or
column) of a gathered matrix is ``sum(sign * Y[label])`` over at most two terms,
which expresses plain DoFs (one term, sign +1) and compatibility constraints
``u_a - u_b`` (two terms, +1 and -1) alike.  So ``B Y B^T``, ``Y B^T``, ``B Y``
and the uncoupled ``Y`` restricted to the requested outputs and inputs are all
one operation, :func:`gather`, that touches only the entries it needs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SignedSelection:
    """Rows or columns as signed sums of substructure DoFs.

    Parameters
    ----------
    block : ndarray of int, shape (n_terms, n)
        Substructure index of each term (``-1`` where the term is absent).
    local : ndarray of int, shape (n_terms, n)
        Row/column position of the DoF inside its substructure block.
    sign : ndarray of float, shape (n_terms, n)
        +1, -1, or 0 where the term is absent.
    """

    block: np.ndarray
    local: np.ndarray
    sign: np.ndarray

    @property
    def size(self) -> int:
        """Number of selected rows or columns."""
        return self.block.shape[1]

    @classmethod
    def from_terms(cls, terms: Sequence[Sequence[tuple[int, int, float]]]) -> SignedSelection:
        """From one list of ``(block, local, sign)`` terms per row or column."""
        n_terms = max((len(t) for t in terms), default=1)
        block = np.full((n_terms, len(terms)), -1, dtype=np.intp)
        local = np.zeros((n_terms, len(terms)), dtype=np.intp)
        sign = np.zeros((n_terms, len(terms)))
        for column, entry in enumerate(terms):
            for term, (b, i, s) in enumerate(entry):
                block[term, column], local[term, column], sign[term, column] = b, i, s
        return cls(block, local, sign)


def gather(
    blocks: Sequence[np.ndarray], rows: SignedSelection, cols: SignedSelection,
    lines: slice = slice(None), out: np.ndarray | None = None,
) -> np.ndarray:
    """Signed rows x signed columns of the block-diagonal receptance.

    Parameters
    ----------
    blocks : sequence of ndarray, each shape (..., n_lines, n_out_s, n_in_s)
        Substructure FRF blocks (leading batch axes allowed, e.g. Monte Carlo trials).
    rows, cols : SignedSelection
        Which signed combinations of outputs and inputs to form.
    lines : slice
        Frequency lines to use (the second-to-last-but-one axis).
    out : ndarray, shape (..., n_sel_lines, rows.size, cols.size), optional
        Array to write into (overwritten).

    Returns
    -------
    ndarray, shape (..., n_sel_lines, rows.size, cols.size), complex
        ``sum_ij sign_i sign_j Y[row_i, col_j]`` with zero between different blocks.
    """
    batch = blocks[0][..., lines, :, :].shape[:-2]
    if out is None:
        out = np.zeros(batch + (rows.size, cols.size), dtype=np.complex128)
    else:
        out[...] = 0.0
    for s, block in enumerate(blocks):
        for r_term in range(rows.block.shape[0]):
            r = np.flatnonzero(rows.block[r_term] == s)
            if r.size == 0:
                continue
            for c_term in range(cols.block.shape[0]):
                c = np.flatnonzero(cols.block[c_term] == s)
                if c.size == 0:
                    continue
                sign = rows.sign[r_term, r][:, None] * cols.sign[c_term, c][None, :]
                values = block[..., lines, rows.local[r_term, r][:, None],
                               cols.local[c_term, c][None, :]]
                if np.all(sign == 1.0):
                    out[..., r[:, None], c[None, :]] += values
                else:
                    out[..., r[:, None], c[None, :]] += sign * values
    return out


def interface_solve(interface: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``interface @ x = rhs`` line by line (batched ``numpy.linalg.solve``).

    Parameters
    ----------
    interface : ndarray, shape (..., k, k)
    rhs : ndarray, shape (..., k, m)
    """
    return np.linalg.solve(interface, rhs)


def condition_number(interface: np.ndarray) -> np.ndarray:
    """2-norm condition number of each interface matrix, shape (...,)."""
    singular = np.linalg.svd(interface, compute_uv=False)
    with np.errstate(divide="ignore"):
        return singular[..., 0] / singular[..., -1]

"""Which measurement to repeat: the share of a result's variance from each measured entry.

With independent entry errors, the first-order variance of a coupled entry is the
sum of one term ``|J|^2 E|dY|^2`` per measured entry (substructure, output,
input) (:func:`pipeline.uncertainty.propagate.contributions`).  Dividing by the
total gives the shares (they sum to 1 per coupled entry and line); averaged over
the requested coupled entries and a frequency band, they rank the measurements
to repeat.  Repeating a measurement with ``a`` times the averages divides its
variance by about ``a``, so the top-ranked entry is the one whose repetition
reduces the coupled variance most (first order).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, cast

import numpy as np
import pandas as pd

from pipeline.choices import RANKING_UNITS
from pipeline.errors import InvalidOptionError, UnknownDofError
from pipeline.frf import FRF
from pipeline.uncertainty.estimate import MeasuredFRF
from pipeline.uncertainty.propagate import Sensitivity, contributions


def variance_shares(sensitivity: Sensitivity, measured: Sequence[MeasuredFRF]) -> list[np.ndarray]:
    """Share of every measured entry in the variance of every result entry and line.

    Returns
    -------
    list of ndarray, each shape (n_freq, n_out_c, n_in_c, n_out_s, n_in_s)
        One per measured FRF; summed over all measured FRFs and entries, 1 for every
        result entry and line with a non-zero variance (0 where it is zero).
    """
    parts = contributions(sensitivity, [m.uncertainty for m in measured])
    total = cast(np.ndarray, sum(p.sum(axis=(-2, -1)) for p in parts))[..., None, None]
    return [np.divide(p, total, out=np.zeros(p.shape), where=total > 0) for p in parts]


def repeat_ranking(
    result: FRF,
    measured: Sequence[MeasuredFRF],
    sensitivity: Sensitivity,
    *,
    entries: Sequence[tuple[str, str]] | None = None,
    band: tuple[float, float] | None = None,
    by: Literal["entry", "run"] = "entry",
) -> pd.DataFrame:
    """Measurements to repeat, ranked by their share of the result's variance.

    Parameters
    ----------
    result : FRF
        The coupled (decoupled, transformed) FRF the sensitivity belongs to.
    measured : sequence of MeasuredFRF
        The measured FRFs, in the sensitivity's order.
    sensitivity : Sensitivity
    entries : sequence of (output, input), optional
        Result entries of interest (default: all).
    band : (f_min, f_max), optional
        Frequency band in Hz (default: every line).
    by : {"entry", "run"}
        Rank single entries, or runs (one excitation: every output of one input of one
        substructure, measured together; its share is the sum of its entries').

    Returns
    -------
    pandas.DataFrame
        One row per measured entry (or run): ``rank`` (1 = repeat first),
        ``substructure``, ``output`` (not for runs), ``input``, ``share`` (mean share
        over the band's lines and the requested entries; the column sums to 1) and
        ``cumulative``.
    """
    if by not in RANKING_UNITS:
        raise InvalidOptionError(
            f"repeat_ranking: by must be one of {list(RANKING_UNITS)}, got {by!r}"
        )
    rows, cols = _entry_positions(result, entries)
    lines = _band_lines(result.frequency, band)
    records = []
    for m, share in zip(measured, variance_shares(sensitivity, measured)):
        mean = share[lines][:, rows, cols].mean(axis=(0, 1))  # (n_out_s, n_in_s)
        records += [
            (m.frf.name, output, input_, float(mean[k, j]))
            for k, output in enumerate(m.frf.outputs)
            for j, input_ in enumerate(m.frf.inputs)
        ]
    table = pd.DataFrame(records, columns=["substructure", "output", "input", "share"])
    if by == "run":
        grouped = table.groupby(["substructure", "input"], sort=False, as_index=False)
        table = cast(pd.DataFrame, grouped["share"].sum())  # as_index=False: a DataFrame
    table = table.sort_values("share", ascending=False, kind="stable").reset_index(drop=True)
    table.insert(0, "rank", np.arange(1, len(table) + 1))
    table["cumulative"] = table["share"].cumsum()
    return table


def _entry_positions(
    result: FRF, entries: Sequence[tuple[str, str]] | None
) -> tuple[np.ndarray, np.ndarray]:
    if entries is None:
        rows, cols = np.meshgrid(
            np.arange(len(result.outputs)), np.arange(len(result.inputs)), indexing="ij"
        )
        return rows.ravel(), cols.ravel()
    missing = [e for e in entries if e[0] not in result.outputs or e[1] not in result.inputs]
    if missing or not entries:
        raise UnknownDofError(
            f"repeat_ranking: entries {missing or '[]'} are not (output, input) "
            f"pairs of {result.name!r}: outputs {result.outputs}, inputs "
            f"{result.inputs}"
        )
    return (
        np.array([result.outputs.index(o) for o, _ in entries]),
        np.array([result.inputs.index(i) for _, i in entries]),
    )


def _band_lines(frequency: np.ndarray, band: tuple[float, float] | None) -> np.ndarray:
    if band is None:
        return np.arange(frequency.size)
    lines = np.flatnonzero((frequency >= band[0]) & (frequency <= band[1]))
    if lines.size == 0:
        raise InvalidOptionError(
            f"repeat_ranking: band {band} Hz holds no line of "
            f"{frequency[0]:g}..{frequency[-1]:g} Hz"
        )
    return lines

"""Substructures from FRF files (test-rig measurements), next to analytic ones.

A ``[[substructures]]`` entry with ``file = "..."`` is read with
:func:`pipeline.io.read_frf`, relabelled with its ``rename`` mapping into the
study's labels, put on the study's frequency axis (the axes must agree, or
``resample = true`` interpolates) and converted to receptance for coupling.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import StudyConfig, Substructure
from pipeline.errors import PipelineError
from pipeline.frf import FRF
from pipeline.io import file_format, read_frf
from pipeline.io.common import AXIS_RTOL


@dataclass(frozen=True, eq=False)
class MeasuredSubstructure:
    """A substructure read from a file: its receptance on the study's axis.

    Parameters
    ----------
    name : str
        The substructure's name in the study.
    receptance : FRF
        Shape (n_freq, n_out, n_in), m/N, study labels, the study's frequency axis.
    source : Path
        The file it was read from.
    """

    name: str
    receptance: FRF
    source: Path

    @property
    def dofs(self) -> tuple[str, ...]:
        """Every DoF label of the substructure (outputs, then inputs not among them)."""
        return tuple(dict.fromkeys(self.receptance.outputs + self.receptance.inputs))

    def frf(self, frequency: np.ndarray) -> FRF:
        """The receptance; ``frequency`` must be the study's axis it was prepared on."""
        self.receptance.require_same_axis(
            FRF(frequency, np.zeros((len(frequency), 0, 0)), (), (), name="study axis"),
            rtol=AXIS_RTOL)
        return self.receptance


def _read_options(substructure: Substructure, path: Path) -> dict[str, Any]:
    options: dict[str, Any] = {}
    if substructure.kind is not None:
        options["kind"] = substructure.kind
    if substructure.units is not None:
        if file_format(path) != "csv":
            raise PipelineError(f"units = {substructure.units!r} applies to CSV files only; "
                                "UFF and Parquet files carry their units")
        options["units"] = substructure.units
    return options


def _on_axis(frf: FRF, frequency: np.ndarray, resample: bool) -> FRF:
    same = frf.frequency.size == frequency.size and np.allclose(
        frf.frequency, frequency, rtol=AXIS_RTOL, atol=0.0)
    if same:
        return FRF(frequency, frf.values, frf.outputs, frf.inputs, kind=frf.kind,
                   name=frf.name, coherence=frf.coherence, metadata=frf.metadata)
    if resample:
        return frf.resample(frequency)
    raise PipelineError(
        f"the file has {frf.frequency.size} lines, {frf.frequency[0]:g}-{frf.frequency[-1]:g} "
        f"Hz, the study's [frequency] has {frequency.size} lines, {frequency[0]:g}-"
        f"{frequency[-1]:g} Hz; set [frequency] to the file's axis or resample = true"
    )


def load_measured(index: int, substructure: Substructure, config: StudyConfig,
                  frequency: np.ndarray, problems: list[str]) -> MeasuredSubstructure | None:
    """Read, relabel, place on ``frequency`` and convert a file substructure.

    Parameters
    ----------
    index : int
        Position in ``config.substructures`` (named in messages).
    substructure : Substructure
        The config entry; its ``file`` is relative to the config.
    config : StudyConfig
        The study.
    frequency : ndarray, shape (n_freq,)
        The study's axis in Hz.
    problems : list of str
        Receives every problem, prefixed with the key path.

    Returns
    -------
    MeasuredSubstructure or None
        None when there were problems.
    """
    where = f"substructures[{index}]"
    path = config.resolve(str(substructure.file))
    try:
        frf = read_frf(path, **_read_options(substructure, path))
    except PipelineError as err:
        problems.append(f"{where}.file: {err}")
        return None
    unknown = sorted(set(substructure.rename) - set(frf.outputs + frf.inputs))
    if unknown:
        problems.append(f"{where}.rename: {path.name} has no DoF {unknown}; its DoFs are "
                        f"{sorted(set(frf.outputs + frf.inputs))}")
        return None
    try:
        placed = _on_axis(frf.relabel(substructure.rename), frequency, substructure.resample)
        receptance = placed.to_kind("receptance")
    except PipelineError as err:
        problems.append(f"{where}.file: {path}: {err}")
        return None
    named = FRF(receptance.frequency, receptance.values, receptance.outputs,
                receptance.inputs, kind="receptance", name=substructure.name,
                metadata={**frf.metadata, "converted_from": frf.kind})
    return MeasuredSubstructure(substructure.name, named, path)

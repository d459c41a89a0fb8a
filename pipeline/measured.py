"""FRFs from files in a study: file substructures and measured reference assemblies.

A ``[[substructures]]`` entry (or the ``[reference]``) with ``file = "..."`` is read
with :func:`pipeline.io.read_frf`, one with ``files = {...}`` (one file per FRF)
with :func:`pipeline.io.csv.read_csv_files`.  Its ``read`` table passes the
reader's own options (checked against the reader's signature, with key paths);
``rename`` relabels into the study's labels; the FRF is put on the study's
frequency axis (the file must have the study's lines, or ``resample = true`` interpolates) and
converted to receptance for coupling.
"""

from __future__ import annotations

import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import FileSource, StudyConfig
from pipeline.config_parse import parse
from pipeline.errors import PipelineError
from pipeline.estimation import estimate_columns, estimate_frf
from pipeline.estimation.impact import ImpactOptions
from pipeline.frf import FRF
from pipeline.io import csv, read_time
from pipeline.io.commands import option_names, toml_option
from pipeline.io.common import AXIS_RTOL
from pipeline.io.formats import format_of
from pipeline.problems import Problems

_SIMPLE = (str, int, float, bool, type(None))


@dataclass(frozen=True, eq=False)
class MeasuredSubstructure:
    """FRFs read from files: their receptance on the study's axis.

    Parameters
    ----------
    name : str
        The substructure's name in the study (``"measured"`` for a reference).
    receptance : FRF
        Shape (n_freq, n_out, n_in), m/N, study labels, the study's frequency axis.
    source : Path
        The (first) file it was read from.
    sources : tuple of Path
        Every file it was read from.
    """

    name: str
    receptance: FRF
    source: Path
    sources: tuple[Path, ...] = ()

    @property
    def dofs(self) -> tuple[str, ...]:
        """Every DoF label of the substructure (outputs, then inputs not among them)."""
        return tuple(dict.fromkeys(self.receptance.outputs + self.receptance.inputs))

    def frf(self, frequency: np.ndarray) -> FRF:
        """The receptance; ``frequency`` must be the study's axis it was prepared on."""
        self.receptance.require_same_axis(
            FRF(frequency, np.zeros((len(frequency), 0, 0)), (), (), name="study axis"),
            rtol=AXIS_RTOL,
        )
        return self.receptance


def _is_simple(hint: Any) -> bool:
    if typing.get_origin(hint) is typing.Literal:
        return True
    args = typing.get_args(hint)
    return hint in _SIMPLE or (bool(args) and all(_is_simple(a) for a in args))


def reader_options(
    reader: Callable[..., FRF],
    given: Mapping[str, Any],
    where: str,
    problems: Problems,
    *,
    exclude: tuple[str, ...] = (),
) -> dict[str, Any]:
    """``given`` checked against ``reader``'s keyword options, problems with key paths.

    Names must be the reader's own; values of options of plain type (str, int,
    float, bool, a fixed set of words) are type-checked here, the others by the
    reader when it runs.
    """
    hints = typing.get_type_hints(reader)
    allowed = option_names(reader, exclude)
    options = {}
    for key, value in given.items():
        if key not in allowed:
            problems.add(
                f"{where}.{key}",
                f"{reader.__name__} has no option {key!r}; its options are {allowed}",
            )
            continue
        if _is_simple(hints[key]):
            parse(hints[key], value, f"{where}.{key}", problems)
        options[key] = toml_option(key, value)
    return options


def _options(
    source: FileSource,
    reader: Callable[..., FRF],
    where: str,
    problems: Problems,
    exclude: tuple[str, ...] = (),
) -> dict[str, Any]:
    given = dict(source.read)
    for key in ("kind", "units"):
        value = getattr(source, key)
        if value is None:
            continue
        if key in given:
            problems.add(f"{where}.read.{key}", f"also given as {where}.{key}; give it once")
        elif key == "units" and reader is not csv.read_csv:
            problems.add(
                f"{where}.units",
                f"units = {value!r} applies to CSV files only; UFF "
                "and Parquet files carry their units",
            )
            continue
        given[key] = value
    return reader_options(reader, given, f"{where}.read", problems, exclude=exclude)


def read_source(
    source: FileSource, config: StudyConfig, where: str, problems: Problems
) -> tuple[FRF, tuple[Path, ...]] | None:
    """Read the FRF a ``file`` or ``files`` entry names (or estimate the one a ``time``
    entry's time data gives), relabelled into study labels.

    Returns None when there were problems (appended to ``problems`` with key paths).
    """
    if source.time is not None:
        estimated = _estimated(source, config, f"{where}.time", problems)
        return None if estimated is None else _relabelled(source, *estimated, where, problems)
    with problems.scoped() as found:
        if source.files:
            paths = tuple(config.resolve(name) for name in source.files)
            options = _options(source, csv.read_csv, where, found, exclude=("dofs",))
            key = f"{where}.files"
        else:
            paths = (config.resolve(str(source.file)),)
            try:
                reader = format_of(paths[0]).read
            except PipelineError as err:
                found.add(f"{where}.file", str(err))
                return None
            options = _options(source, reader, where, found)
            key = f"{where}.file"
    if found:
        return None
    try:
        if source.files:
            frf = csv.read_csv_files(
                {path: (pair[0], pair[1]) for path, pair in zip(paths, source.files.values())},
                **options,
            )
        else:
            frf = format_of(paths[0]).read(paths[0], **options)
    except (PipelineError, TypeError) as err:
        problems.add(key, str(err))
        return None
    return _relabelled(source, frf, paths, where, problems)


def source_key(source: FileSource) -> str:
    """The key that names a measured source: ``time``, ``files`` or ``file``."""
    return "time" if source.time is not None else "files" if source.files else "file"


def _estimated(
    source: FileSource, config: StudyConfig, key: str, problems: Problems
) -> tuple[FRF, tuple[Path, ...]] | None:
    """The FRF a ``time`` entry estimates from its time-data file(s)."""
    spec = source.time
    assert spec is not None  # called for a ``time`` entry
    if (spec.file is None) == (not spec.files):
        problems.add(
            key, "give file (one test) or files (one test per excitation), not both and not neither"
        )
        return None
    paths = tuple(config.resolve(name) for name in ((spec.file,) if spec.file else spec.files))
    options: dict[str, Any] = {
        "estimator": spec.estimator,
        "window": spec.window,
        "test": spec.test,
        "nperseg": spec.nperseg or None,
        "overlap": spec.overlap,
    }
    excitation = spec.excitation or None
    try:
        if spec.impact:
            options["impact"] = ImpactOptions(**spec.impact)
        tests = [read_time(path, **spec.read) for path in paths]
        frf = (
            estimate_frf(tests[0], excitation, **options)
            if spec.file
            else estimate_columns(tests, excitation, **options)
        )
    except (PipelineError, TypeError) as err:
        problems.add(key, str(err))
        return None
    return frf, paths


def _relabelled(
    source: FileSource, frf: FRF, paths: tuple[Path, ...], where: str, problems: Problems
) -> tuple[FRF, tuple[Path, ...]] | None:
    labels = sorted(set(frf.outputs + frf.inputs))
    unknown = sorted(set(source.rename) - set(labels))
    if unknown:
        problems.add(
            f"{where}.rename", f"{paths[0].name} has no DoF {unknown}; its DoFs are {labels}"
        )
        return None
    return frf.relabel(source.rename), paths


def on_axis(frf: FRF, frequency: np.ndarray, resample: bool) -> FRF:
    """``frf`` on ``frequency``: its lines that are ``frequency``'s (to :data:`AXIS_RTOL`;
    an estimate from time data covers 0 Hz to Nyquist), or resampled.

    Raises
    ------
    PipelineError
        When the axes differ and ``resample`` is false, naming both axes and the fix.
    """
    lines = np.clip(np.searchsorted(frf.frequency, frequency), 0, frf.frequency.size - 1)
    nearer = np.abs(frf.frequency[np.maximum(lines - 1, 0)] - frequency) < np.abs(
        frf.frequency[lines] - frequency
    )
    lines = np.where(nearer, np.maximum(lines - 1, 0), lines)
    if np.allclose(frf.frequency[lines], frequency, rtol=AXIS_RTOL, atol=0.0):
        return FRF(
            frequency,
            frf.values[lines],
            frf.outputs,
            frf.inputs,
            kind=frf.kind,
            name=frf.name,
            metadata=frf.metadata,
            coherence=None if frf.coherence is None else frf.coherence[lines],
        )
    if resample:
        return frf.resample(frequency)
    raise PipelineError(
        f"the file has {frf.frequency.size} lines, {frf.frequency[0]:g}-{frf.frequency[-1]:g} "
        f"Hz, the study's axis has {frequency.size} lines, {frequency[0]:g}-"
        f"{frequency[-1]:g} Hz; set [frequency] to the file's axis or resample = true"
    )


def measured(
    name: str,
    frf: FRF,
    paths: tuple[Path, ...],
    frequency: np.ndarray,
    resample: bool,
    where: str,
    problems: Problems,
) -> MeasuredSubstructure | None:
    """A read FRF placed on ``frequency`` and converted to receptance.

    Returns None when there were problems (appended with the key path ``where``).
    """
    try:
        receptance = on_axis(frf, frequency, resample).to_kind("receptance")
    except PipelineError as err:
        problems.add(where, f"{paths[0]}: {err}")
        return None
    named = FRF(
        receptance.frequency,
        receptance.values,
        receptance.outputs,
        receptance.inputs,
        kind="receptance",
        name=name,
        coherence=receptance.coherence,
        metadata={**frf.metadata, "converted_from": frf.kind},
    )
    return MeasuredSubstructure(name, named, paths[0], paths)


def on_common_dofs(
    reference: MeasuredSubstructure, dofs: Sequence[str], problems: Problems
) -> MeasuredSubstructure | None:
    """The measured reference on its outputs and inputs among the coupled ``dofs``."""
    frf = reference.receptance
    outputs = [d for d in frf.outputs if d in dofs]
    inputs = [d for d in frf.inputs if d in dofs]
    if not outputs or not inputs:
        problems.add(
            "reference.common_dofs",
            "the measured assembly shares no output or no "
            f"input with the coupled result {list(dofs)}; map its DoFs with "
            "reference.rename",
        )
        return None
    return replace(reference, receptance=frf.select(outputs, inputs))

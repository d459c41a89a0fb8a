"""SEMM in a study: a ``model = "semm"`` substructure, a model mixed with its measurement.

``numerical = { model = "lumped" | "matrices" | "modal", ... }`` is built as any
analytic substructure is (its keys, its key paths ``substructures[0].numerical.*``);
``experimental = { file = ..., ... }`` is read as a file substructure is (``files``,
``time``, ``read``, ``kind``, ``units``, ``resample``, ``rename``, ``vpt``), put on the
study's axis and converted to receptance. :func:`pipeline.semm.semm` then gives the
hybrid on the numerical model's DoFs, which couples like any substructure, and
:func:`pipeline.semm.channel_consistency` checks every measured channel against the
hybrid of the others. The measurement's uncertainty, for the automatic truncation,
comes from its coherence when it has one and its averages are known (``semm.averages``,
or the estimate's own segments for time data); otherwise ``auto`` falls back to the
rule :mod:`pipeline.semm.truncation` states for an unknown noise level.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict, cast

import numpy as np

from pipeline.config import FileSource, SemmModelOptions, SemmOptions, StudyConfig, Substructure
from pipeline.config_parse import parse
from pipeline.errors import PipelineError, SemmConsistencyWarning
from pipeline.frf import FRF
from pipeline.measured import MeasuredSubstructure, measured, read_source, source_key
from pipeline.models.half_car import HalfCarParameters
from pipeline.modules import (
    BuildContext,
    Module,
    build_module,
    check_keys,
    module_files,
    source_kind,
)
from pipeline.problems import Problems
from pipeline.semm.consistency import MIN_CHANNELS, ConsistencyResult, channel_consistency
from pipeline.semm.mixing import Variant, semm
from pipeline.semm.truncation import Truncation, TruncationRule
from pipeline.uncertainty.estimate import MeasuredFRF, from_coherence
from pipeline.vpt.substructure import to_virtual_points

#: Module kinds a numerical model may be.
NUMERICAL_KINDS = ("lumped", "matrices", "modal")


class _MixOptions(TypedDict):
    """The options :func:`semm` and :func:`channel_consistency` share."""

    variant: Variant
    extra: Sequence[str]
    truncation: Truncation


class _Threshold(TypedDict, total=False):
    threshold: float


@dataclass(frozen=True, eq=False)
class SemmSubstructure(MeasuredSubstructure):
    """The hybrid of a numerical model and its measurement, on the study's axis.

    Parameters
    ----------
    numerical : FRF
        The numerical model's receptance, shape (n_freq, n_out, n_in), m/N.
    experimental : FRF
        The measurement's receptance on the study's axis (after ``vpt``), m/N.
    consistency : ConsistencyResult or None
        Each measured channel against the hybrid of the others (None with fewer
        channels than the check needs).
    """

    numerical: FRF | None = None
    experimental: FRF | None = None
    consistency: ConsistencyResult | None = None

    def summary(self) -> dict[str, Any]:
        """``summary.json["semm"][name]``: the variant, truncation, kept ranks and
        condition numbers over the lines, the measured DoFs and the channel check."""
        meta = self.receptance.metadata
        blocks = {
            block: {
                "min": int(np.min(kept)),
                "median": float(np.median(kept)),
                "max": int(np.max(kept)),
                "condition_max": float(np.max(meta["condition_number"][block])),
            }
            for block, kept in meta["kept_rank"].items()
        }
        return {
            "variant": meta["semm_variant"],
            "truncation": meta["truncation"],
            "uncertainty": meta["uncertainty"],
            "blocks": blocks,
            "measured_outputs": list(meta["measured_outputs"]),
            "measured_inputs": list(meta["measured_inputs"]),
            "flagged_channels": [] if self.consistency is None else list(self.consistency.flagged),
            "consistency": None if self.consistency is None else self.consistency.summary(),
        }


@dataclass(frozen=True, eq=False)
class SemmParts:
    """What a SEMM entry names, before the study's axis is known."""

    module: Module
    experimental: FRF
    paths: tuple[Path, ...]
    source: FileSource


def _numerical(
    s: Substructure,
    config: StudyConfig,
    parameters: HalfCarParameters | None,
    where: str,
    problems: Problems,
) -> tuple[Module, tuple[Path, ...]] | None:
    entry = parse(
        Substructure,
        {"name": f"{s.name} numerical", **(s.options.numerical or {})},
        where,
        problems,
    )
    if entry is None:
        return None
    if source_kind(entry) not in NUMERICAL_KINDS:
        problems.add(
            f"{where}.model",
            f"a numerical model is one of {list(NUMERICAL_KINDS)}, got {entry.model!r}",
        )
        return None
    with problems.scoped() as found:
        check_keys(entry, where, found)
    if found:
        return None
    module = build_module(entry, BuildContext(config, parameters), where, problems)
    files = module_files(entry, config)
    return None if module is None else (module, files)


def semm_parts(
    s: Substructure,
    config: StudyConfig,
    parameters: HalfCarParameters | None,
    where: str,
    problems: Problems,
) -> SemmParts | None:
    """Build the numerical module and read the measurement of a SEMM entry.

    Returns None when there were problems (appended with key paths).
    """
    o: SemmModelOptions = s.options
    missing = [key for key in ("numerical", "experimental") if getattr(o, key) is None]
    if missing:
        problems.add(
            where,
            f"model = 'semm' needs {' and '.join(missing)} (numerical = "
            "{model = ..., ...}, experimental = {file = ..., ...})",
        )
        return None
    assert o.experimental is not None  # missing is empty
    numerical = _numerical(s, config, parameters, f"{where}.numerical", problems)
    source = parse(FileSource, dict(o.experimental), f"{where}.experimental", problems)
    found = (
        None if source is None else read_source(source, config, f"{where}.experimental", problems)
    )
    if numerical is None or found is None:
        return None
    frf, paths = found
    return SemmParts(numerical[0], frf, paths + numerical[1], source)


def _measurement(frf: FRF, options: SemmOptions) -> FRF | MeasuredFRF:
    """The measurement with its coherence-based uncertainty where it can be had."""
    estimation = frf.metadata.get("estimation", {})
    averages = options.averages or estimation.get("segments")
    if frf.coherence is None or averages is None or not np.all(frf.coherence > 0):
        return frf
    return from_coherence(
        frf,
        averages,
        overlap=estimation.get("overlap", 0.0),
        window=estimation.get("window", "boxcar"),
    )


def _truncation(options: SemmOptions) -> Truncation:
    rule = cast(TruncationRule, options.truncation)  # one of SEMM_TRUNCATIONS
    return Truncation(rule, rank=options.rank, alpha=options.alpha)


def semm_substructure(
    s: Substructure,
    parts: SemmParts,
    frequency: np.ndarray,
    config: StudyConfig,
    where: str,
    problems: Problems,
) -> SemmSubstructure | None:
    """The hybrid of a SEMM entry on ``frequency``, with its channel consistency.

    Returns None when there were problems (appended with key paths).
    """
    key = f"{where}.experimental"
    placed = measured(
        s.name,
        parts.experimental,
        parts.paths,
        frequency,
        parts.source.resample,
        f"{key}.{source_key(parts.source)}",
        problems,
    )
    if placed is not None and parts.source.vpt is not None:
        placed = (
            to_virtual_points(placed, parts.source.vpt, config, f"{key}.vpt", problems) or (None,)
        )[0]
    if placed is None:
        return None
    try:
        truncation = _truncation(s.options.semm)
    except PipelineError as err:
        problems.add(f"{where}.semm", str(err))
        return None
    try:
        numerical = parts.module.frf(frequency)
        experimental = _measurement(placed.receptance, s.options.semm)
        options: _MixOptions = {
            "variant": cast(Variant, s.options.semm.variant),  # one of SEMM_VARIANTS
            "extra": s.options.semm.extra,
            "truncation": truncation,
        }
        hybrid = semm(numerical, experimental, name=s.name, **options)
        consistency = (
            channel_consistency(numerical, experimental, **options, **_threshold(s.options.semm))
            if len(placed.receptance.outputs) >= MIN_CHANNELS
            else None
        )
    except PipelineError as err:
        problems.add(where, str(err))
        return None
    if consistency is not None and consistency.flagged:
        warnings.warn(
            SemmConsistencyWarning(
                f"{where} ({s.name!r}): measured channel(s) {list(consistency.flagged)} disagree "
                "with the hybrid of the others ("
                + "; ".join(f"{c.channel}: {c.reason}" for c in consistency.channels if c.flagged)
                + "): check their sensitivity, sign and direction, or leave them out"
            ),
            stacklevel=2,
        )
    return SemmSubstructure(
        s.name,
        hybrid,
        placed.source,
        placed.sources,
        numerical=numerical,
        experimental=placed.receptance,
        consistency=consistency,
    )


def _threshold(options: SemmOptions) -> _Threshold:
    return {} if options.threshold is None else {"threshold": options.threshold}

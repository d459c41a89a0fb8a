"""Study configuration: TOML -> frozen dataclasses, validated as a whole.

The schema's sections live in :mod:`pipeline.config_sections`,
:mod:`pipeline.config_sources` and :mod:`pipeline.config_models` (a substructure's
model types) and are re-exported here; this module holds the whole
file (:class:`StudyConfig`) and its loading.

Every section is a frozen dataclass; :func:`parse` walks the dataclass fields and
their type hints, so adding a key means adding a field.  All problems of a file
are collected and raised together as one :class:`ConfigError`, each with its key
path (``coupling.methods[2]``), what was expected and what arrived.
"""

from __future__ import annotations

import tomllib
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from pipeline.config_models import (
    MODEL_TYPES,
    Damping,
    HalfCarOptions,
    LumpedOptions,
    MatrixOptions,
    ModalOptions,
    RigidBar,
    SemmModelOptions,
    SemmOptions,
    SemmTruncation,
    SemmVariant,
    TorsionalSpring,
)
from pipeline.config_parse import documented, parse, sections_of
from pipeline.config_sections import (
    ANALYSIS_SECTIONS,
    Compliance,
    ComputeSection,
    CouplingMethod,
    CouplingSection,
    CoverageSection,
    Estimator,
    FrequencySection,
    JointSection,
    LayoutCheck,
    NoiseCase,
    NoiseComparison,
    NoiseMethod,
    NoiseModelName,
    NoisePlacement,
    NoiseSection,
    NoiseVariant,
    RankingSection,
    ReferenceMethod,
    ReferenceModel,
    Regularisation,
    RegularisationMethod,
    ReportSection,
    StudySection,
    SweepSection,
    TestKind,
    TestRigSection,
    TpaRegularisation,
    TpaSection,
    UncertaintySection,
    analysis_sections,
)
from pipeline.config_sources import (
    FileSource,
    FrfKind,
    ModelName,
    ReferenceSection,
    Substructure,
    SubstructureUncertainty,
    TimeSource,
    UncertaintySource,
    VirtualPoints,
)
from pipeline.errors import ConfigError
from pipeline.problems import Problems

#: The schema: this module's names and the sections it re-exports.
__all__ = [
    "CouplingMethod",
    "ReferenceMethod",
    "ModelName",
    "ReferenceModel",
    "Estimator",
    "TestKind",
    "StudySection",
    "FrequencySection",
    "ReportSection",
    "NoiseModelName",
    "NoisePlacement",
    "NoiseMethod",
    "RegularisationMethod",
    "TestRigSection",
    "LayoutCheck",
    "NoiseCase",
    "Regularisation",
    "NoiseVariant",
    "NoiseComparison",
    "NoiseSection",
    "RankingSection",
    "CoverageSection",
    "UncertaintySection",
    "ComputeSection",
    "SweepSection",
    "Compliance",
    "CouplingSection",
    "TpaRegularisation",
    "TpaSection",
    "JointSection",
    "ANALYSIS_SECTIONS",
    "FrfKind",
    "VirtualPoints",
    "TimeSource",
    "FileSource",
    "RigidBar",
    "TorsionalSpring",
    "UncertaintySource",
    "SubstructureUncertainty",
    "SemmVariant",
    "SemmTruncation",
    "SemmOptions",
    "MODEL_TYPES",
    "HalfCarOptions",
    "Damping",
    "LumpedOptions",
    "MatrixOptions",
    "ModalOptions",
    "SemmModelOptions",
    "Substructure",
    "ReferenceSection",
    "StudyConfig",
    "load_config",
    "config_from_document",
    "describe",
    "documented",
]


@dataclass(frozen=True, kw_only=True)
class StudyConfig:
    """A whole study file."""

    study: StudySection = documented("study name and parameter set")
    frequency: FrequencySection | None = documented(
        "frequency axis (optional when every substructure comes from files: their axis)", None
    )
    substructures: tuple[Substructure, ...] = documented("subsystems")
    coupling: CouplingSection = documented("interfaces and coupling methods")
    reference: ReferenceSection | None = documented(
        "what validates the coupled results (optional: without it nothing does)", None
    )
    report: ReportSection = documented("report contents", ReportSection())
    noise: NoiseSection | None = documented("noise-injection study (optional)", None)
    compute: ComputeSection = documented("execution backend of the noise study", ComputeSection())
    sweep: SweepSection | None = documented("parameter sweep (optional)", None)
    uncertainty: UncertaintySection | None = documented(
        "ranking and coverage of the measurement uncertainty (optional; needs a "
        "substructure with uncertainty)",
        None,
    )
    analyses: Mapping[str, Any] = sections_of(
        analysis_sections,
        "the optional analyses after coupling, each its own section (config_sections."
        "ANALYSIS_SECTIONS: [tpa], [[joints]])",
    )
    source: Path = field(default=Path("."), metadata={"internal": True})
    document: Mapping[str, Any] = field(
        default_factory=dict, compare=False, repr=False, metadata={"internal": True}
    )

    def resolve(self, path: str) -> Path:
        """A path from the config, relative to the config file's folder."""
        candidate = Path(path)
        return candidate if candidate.is_absolute() else self.source.parent / candidate


def _check_study_name(name: str, problems: Problems) -> None:
    """``study.name`` names the folder reports/<name>/: one path component."""
    if name.strip() in ("", ".", "..") or any(c in name for c in "/\\\0"):
        problems.add(
            "study.name",
            "must be a single folder name (the default output folder is "
            f"reports/<name>/), without '/', '\\' or '..', not empty; got {name!r}",
        )


def load_config(path: Path | str) -> StudyConfig:
    """Read and validate a study config.

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax error, or every schema problem found.
    """
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the study config: {err.strerror}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    return config_from_document(document, path)


def config_from_document(document: Mapping[str, Any], path: Path) -> StudyConfig:
    """Validate a parsed TOML document read from ``path``.

    Raises
    ------
    ConfigError
        Every schema problem found, each with its key path.
    """
    problems = Problems()
    config = parse(StudyConfig, document, "", problems)
    if config is not None:
        _check_study_name(config.study.name, problems)
    if problems:
        raise ConfigError(problems.text(f"{path}: invalid study config:"), problems)
    object.__setattr__(config, "source", Path(path).resolve())
    object.__setattr__(config, "document", document)
    return typing.cast(StudyConfig, config)


def describe(config: StudyConfig) -> Mapping[str, Any]:
    """The config as plain data (for provenance in reports and summaries)."""

    def plain(value: Any) -> Any:
        if is_dataclass(value):
            table: dict[str, Any] = {}
            for f in fields(value):
                item = getattr(value, f.name)
                if "keys_of" in f.metadata:  # the model type's keys, in the entry itself
                    table.update(plain(item) if item is not None else {})
                elif "sections_of" in f.metadata:  # every optional section, None if not given
                    sections = f.metadata["sections_of"].types()
                    table.update({key: plain(item.get(key)) for key in sections})
                elif not f.metadata.get("internal"):
                    table[f.name] = plain(item)
            return table
        if isinstance(value, tuple | list):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value

    return plain(config)

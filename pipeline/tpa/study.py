"""TPA and joints in a study: ``[tpa]`` and ``[[joints]]`` read, checked and computed.

``[tpa]`` reads the source's in-situ FRF (``assembly``, a source table as for a
substructure) and its operational responses (``responses``, a spectra file), checks
the channels before anything is computed, and, once the study has coupled, solves the
blocked forces, validates them on board and predicts the ``targets`` on the study's
coupled assembly (its ``lm-fbs`` result, else the first method's). Each ``[[joints]]``
entry reads its measured assembly and identifies the joint on ``pair`` from the
study's substructures (the ``[coupling]`` pairs rigid), then fits K, C (and M).

Tables: ``tpa.parquet`` (``quantity``: ``blocked_force``, ``predicted``,
``validation_predicted``, ``validation_measured``; ``case``, ``frequency_hz``, ``dof``,
``real``, ``imag``) and ``joints.parquet`` (``pair``, ``frequency_hz``, ``real``,
``imag`` of the identified dynamic stiffness, N/m).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from pipeline.config import FileSource, JointSection, StudyConfig, TpaSection
from pipeline.config_parse import parse
from pipeline.errors import PipelineError
from pipeline.frf import FRF
from pipeline.io.spectra_files import read_spectra
from pipeline.measured import measured, read_source, source_key
from pipeline.operational import Spectra
from pipeline.problems import Problems
from pipeline.tpa.blocked import BlockedForces, blocked_forces
from pipeline.tpa.joint_fit import JointFit, fit_joint
from pipeline.tpa.joints import JointEstimate, identify_joint
from pipeline.tpa.predict import predict
from pipeline.tpa.solve import check_options
from pipeline.tpa.validation import Validation, validate


@dataclass(frozen=True, eq=False)
class TpaPlan:
    """``[tpa]`` read and checked: the in-situ FRF and responses on the study's axis."""

    section: TpaSection
    assembly: FRF
    responses: Spectra
    sources: tuple[Path, ...]


@dataclass(frozen=True, eq=False)
class JointPlan:
    """A ``[[joints]]`` entry read: its measured assembly (receptance) on the axis."""

    section: JointSection
    assembly: FRF
    sources: tuple[Path, ...]


def _source(
    table: dict[str, Any],
    config: StudyConfig,
    frequency: np.ndarray,
    where: str,
    problems: Problems,
) -> tuple[FRF, tuple[Path, ...]] | None:
    """A source table's FRF as receptance on ``frequency``."""
    source = parse(FileSource, dict(table), where, problems)
    found = None if source is None else read_source(source, config, where, problems)
    if found is None:
        return None
    placed = measured(
        "measured", *found, frequency, source.resample, f"{where}.{source_key(source)}", problems
    )
    return None if placed is None else (placed.receptance, placed.sources)


def _missing(labels: Sequence[str], among: Sequence[str]) -> list[str]:
    return [label for label in labels if label not in among]


def _channel_problems(
    section: TpaSection, assembly: FRF, responses: Spectra, coupled_dofs: Sequence[str]
) -> Problems:
    problems = Problems()
    if len(section.indicators) < len(section.interface):
        problems.add(
            "tpa.indicators",
            f"{len(section.indicators)} indicator(s) for "
            f"{len(section.interface)} interface DoFs; give at least as many "
            "indicators as interface DoFs (more: a least-squares solve)",
        )
    shared = sorted(set(section.indicators) & set(section.validation))
    if shared:
        problems.add(
            "tpa.validation",
            f"{shared} are indicators too; a validation channel is left out of the solve",
        )
    channels = section.indicators + section.validation
    for key, labels, among, what in (
        ("indicators", channels, assembly.outputs, "outputs of tpa.assembly"),
        ("interface", section.interface, assembly.inputs, "inputs of tpa.assembly"),
        ("indicators", channels, responses.channels, "channels of tpa.responses"),
        ("targets", section.targets, coupled_dofs, "DoFs of the coupled result"),
        (
            "interface",
            section.interface if section.targets else (),
            coupled_dofs,
            "DoFs of the coupled result",
        ),
    ):
        missing = _missing(labels, among)
        if missing:
            problems.add(f"tpa.{key}", f"{missing} are not among the {what} {list(among)}")
    return problems


def _responses(
    section: TpaSection, config: StudyConfig, frequency: np.ndarray, problems: Problems
) -> tuple[Spectra, Path] | None:
    path = config.resolve(section.responses)
    try:
        spectra = read_spectra(path, **section.responses_read)
    except (PipelineError, TypeError) as err:
        problems.add("tpa.responses", str(err))
        return None
    lines = np.searchsorted(spectra.frequency, frequency).clip(0, spectra.frequency.size - 1)
    if not np.allclose(spectra.frequency[lines], frequency, rtol=1e-9, atol=0.0):
        problems.add(
            "tpa.responses",
            f"{path.name} has {spectra.frequency.size} lines, "
            f"{spectra.frequency[0]:g}-{spectra.frequency[-1]:g} Hz, without the "
            f"study's {frequency.size} lines {frequency[0]:g}-{frequency[-1]:g} "
            "Hz; set [frequency] to the spectra's lines",
        )
        return None
    stacked = spectra.stacked[:, lines]
    # stacked_std is not None where std is given
    std = None if spectra.std is None else cast(np.ndarray, spectra.stacked_std)[:, lines]
    values, std = (
        (stacked, std)
        if spectra.cases is not None
        else (stacked[0], None if std is None else std[0])
    )
    return Spectra(
        frequency,
        values,
        spectra.channels,
        cases=spectra.cases,
        kind=spectra.kind,
        name=spectra.name,
        std=std,
        metadata=spectra.metadata,
    ), path


def plan_tpa(
    section: TpaSection,
    config: StudyConfig,
    frequency: np.ndarray,
    coupled_dofs: Sequence[str],
    problems: Problems,
) -> TpaPlan | None:
    """``[tpa]`` read and checked (None with problems, appended)."""
    assembly = _source(section.assembly, config, frequency, "tpa.assembly", problems)
    responses = _responses(section, config, frequency, problems)
    if assembly is None or responses is None:
        return None
    found = Problems()
    try:
        check_options(
            section.regularisation,
            section.rank,
            section.alpha,
            "upre",
            1.0,
            len(section.interface),
            responses[0].std is not None,
        )
    except PipelineError as err:
        found.add("tpa.regularisation", str(err))
    found += _channel_problems(section, assembly[0], responses[0], coupled_dofs)
    problems += found
    if found:
        return None
    return TpaPlan(section, assembly[0], responses[0], (*assembly[1], responses[1]))


def plan_joints(
    sections: Sequence[JointSection],
    config: StudyConfig,
    frequency: np.ndarray,
    labels: Sequence[str],
    problems: Problems,
) -> tuple[JointPlan, ...]:
    """Every ``[[joints]]`` entry read and its pair checked against the substructures'
    DoF ``labels``."""
    plans = []
    for i, section in enumerate(sections):
        where = f"joints[{i}]"
        missing = _missing(section.pair, sorted(labels))
        if missing:
            problems.add(f"{where}.pair", f"{missing} are no DoF of a substructure")
        found = _source(section.assembly, config, frequency, f"{where}.assembly", problems)
        if found is not None and not missing:
            absent = _missing(section.pair, found[0].outputs) + _missing(
                section.pair, found[0].inputs
            )
            if absent:
                problems.add(
                    f"{where}.assembly",
                    "the measured assembly lacks the joint's "
                    f"DoFs {sorted(set(absent))} as outputs and inputs",
                )
            else:
                plans.append(JointPlan(section, found[0], found[1]))
    return tuple(plans)


@dataclass(frozen=True, eq=False)
class TpaResult:
    """Blocked forces, their on-board validation and the predicted targets."""

    forces: BlockedForces
    validation: Validation | None
    predicted: Spectra | None

    def summary(self) -> dict[str, Any]:
        """``summary.json["tpa"]``."""
        document: dict[str, Any] = {"blocked_forces": self.forces.summary()}
        if self.validation is not None:
            document["validation"] = self.validation.summary()
        if self.predicted is not None:
            document["targets"] = list(self.predicted.channels)
        return document

    def table(self) -> pd.DataFrame:
        """``tpa.parquet``: one row per quantity, case, line and DoF."""
        parts = [("blocked_force", self.forces.forces)]
        if self.validation is not None:
            parts += [
                ("validation_predicted", self.validation.predicted),
                ("validation_measured", self.validation.measured),
            ]
        if self.predicted is not None:
            parts.append(("predicted", self.predicted))
        frames = [_tidy(quantity, spectra) for quantity, spectra in parts]
        return pd.concat(frames, ignore_index=True)


def _tidy(quantity: str, spectra: Spectra) -> pd.DataFrame:
    frame = spectra.to_frame().rename(columns={"output": "dof"})
    if "case" not in frame:
        frame.insert(0, "case", "")
    frame.insert(0, "quantity", quantity)
    return frame[["quantity", "case", "frequency_hz", "dof", "real", "imag"]]


def run_tpa(plan: TpaPlan, coupled: FRF) -> TpaResult:
    """Blocked forces, validation and predicted targets (``coupled``: the study's result)."""
    section = plan.section
    forces = blocked_forces(
        plan.assembly,
        plan.responses,
        section.interface,
        section.indicators,
        regularisation=section.regularisation,
        rank=section.rank,
        alpha=section.alpha,
    )
    validation = (
        validate(forces, plan.assembly, plan.responses, section.validation)
        if section.validation
        else None
    )
    predicted = predict(forces, coupled, section.targets) if section.targets else None
    return TpaResult(forces, validation, predicted)


@dataclass(frozen=True, eq=False)
class JointResult:
    """One joint's dynamic stiffness per line and its fit."""

    estimate: JointEstimate
    fit: JointFit

    def summary(self) -> dict[str, Any]:
        """An entry of ``summary.json["joints"]``."""
        fit = self.fit
        return {
            "pair": list(fit.pair),
            "stiffness_n_per_m": fit.stiffness_n_per_m,
            "damping_ns_per_m": fit.damping_ns_per_m,
            "mass_kg": fit.mass_kg,
            "stiffness_se": fit.stiffness_se,
            "damping_se": fit.damping_se,
            "mass_se": fit.mass_se,
            "band_hz": list(fit.band_hz),
            "lines": fit.lines,
            "compliance": fit.compliance(),
        }

    def table(self) -> pd.DataFrame:
        """Rows of ``joints.parquet``."""
        k = self.estimate.stiffness
        return pd.DataFrame(
            {
                "pair": "-".join(self.fit.pair),
                "frequency_hz": self.estimate.frequency,
                "real": k.real,
                "imag": k.imag,
            }
        )


def run_joints(
    plans: Sequence[JointPlan], parts: Sequence[FRF], rigid: Sequence[tuple[str, str]]
) -> tuple[JointResult, ...]:
    """Each joint identified from the parts (receptance) and its measured assembly."""
    results = []
    for plan in plans:
        section = plan.section
        estimate = identify_joint(
            parts,
            plan.assembly,
            section.pair,
            [p for p in rigid if tuple(p) != tuple(section.pair)],
        )
        results.append(
            JointResult(estimate, fit_joint(estimate, section.band_hz, mass=section.mass))
        )
    return tuple(results)

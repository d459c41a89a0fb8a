"""A study's measurement uncertainty, checked before anything is computed.

Each substructure's ``uncertainty = {source = ...}`` becomes an *estimate*:

``coherence``
    The file's coherence (UFF coherence records, CSV coherence columns) and the
    configured number of averages: :func:`~pipeline.uncertainty.estimate.from_coherence`.
``repeats``
    The mean of the substructure's file and ``uncertainty.files`` (read with the same
    options): :func:`~pipeline.uncertainty.estimate.from_repeats`.
``std``
    The ``std`` column of a tidy CSV or Parquet file (in the file's kind, SI):
    :func:`~pipeline.uncertainty.tables.measured_from_table`.
``test-rig``
    An analytic model measured inside the study by the simulated test rig
    (:class:`pipeline.noise.models.TestRig`, seeded), its uncertainty from the
    simulated coherence.  The study needs no measurement files, and the coverage
    check can repeat exactly the measurement the study made.

A substructure without ``uncertainty`` is exact (an analytic model).  The
``[uncertainty]`` section (ranking, coverage) is checked against the coupled DoFs and
the axis.  Every problem is appended with its key path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, cast

import numpy as np
import pandas as pd

from pipeline import registry
from pipeline.config import StudyConfig, Substructure, SubstructureUncertainty, UncertaintySection
from pipeline.errors import PipelineError
from pipeline.frf import FRF
from pipeline.io import file_format
from pipeline.measured import MeasuredSubstructure, measured, read_source
from pipeline.noise.models import TestRig
from pipeline.problems import Problems
from pipeline.uncertainty.estimate import MeasuredFRF, from_coherence, from_repeats, from_std
from pipeline.uncertainty.propagate import transform_measured
from pipeline.uncertainty.tables import measured_from_table
from pipeline.vpt.substructure import VirtualPointSubstructure

#: The keys of ``uncertainty`` each source uses, besides ``source``.
SOURCE_KEYS = {
    "coherence": ("averages", "overlap", "window"),
    "repeats": ("files",),
    "std": (),
    "test-rig": ("averages", "overlap", "window", "level", "seed", "quantity"),
}
#: Fewest simulated tests of a coverage check.
MIN_TRIALS = 100


@dataclass(frozen=True)
class RigSource:
    """An analytic substructure measured by the simulated test rig, with its seed."""

    rig: TestRig
    seed: int


#: Per substructure: a file's receptance with its uncertainty, a rig measurement, or
#: None (an exact model).
Estimate = MeasuredFRF | RigSource | None


@dataclass(frozen=True)
class UncertaintyPlan:
    """The checked uncertainty settings of a study.

    Attributes
    ----------
    estimates : tuple of Estimate
        One per substructure, in config order.
    section : UncertaintySection
        ``[uncertainty]`` (its defaults when the section is absent).
    ranking_components : tuple of (str, str)
        Coupled entries the ranking splits.
    """

    estimates: tuple[Estimate, ...]
    section: UncertaintySection
    ranking_components: tuple[tuple[str, str], ...]


def _check_coupling(config: StudyConfig, dummy_mass: bool, problems: Problems) -> None:
    """The uncertainty is propagated through plain lm-fbs coupling of the substructures."""
    coupling = config.coupling
    if registry.LM_FBS not in coupling.methods:
        problems.add(
            "coupling.methods",
            "the uncertainty is propagated through "
            f"{registry.LM_FBS!r}; add it to {list(coupling.methods)}",
        )
    if coupling.regularisation is not None:
        problems.add(
            "coupling.regularisation",
            "the propagated uncertainty is that of the "
            "unregularised interface solve; remove regularisation or the "
            "substructures' uncertainty",
        )
    if dummy_mass:
        problems.add(
            "coupling.remove_dummy_mass",
            "the uncertainty is not propagated "
            "through the dummy-mass removal; set remove_dummy_mass = false or "
            "m_d = 0",
        )


def _check_keys(given: SubstructureUncertainty, where: str, problems: Problems) -> None:
    allowed = SOURCE_KEYS[given.source]
    default = SubstructureUncertainty(given.source)
    for f in dataclasses.fields(given):
        if f.name not in ("source", *allowed) and getattr(given, f.name) != getattr(
            default, f.name
        ):
            users = [s for s, keys in SOURCE_KEYS.items() if f.name in keys]
            problems.add(
                f"{where}.{f.name}",
                f"applies to source {' and '.join(users)}, not to {given.source!r}; remove it",
            )


def _rig(
    given: SubstructureUncertainty,
    model: object,
    frequency: np.ndarray,
    where: str,
    problems: Problems,
) -> RigSource | None:
    if isinstance(model, MeasuredSubstructure):
        problems.add(
            f"{where}.source",
            "'test-rig' measures an analytic model; this "
            "substructure comes from files: use coherence, repeats or std",
        )
        return None
    missing = [key for key in ("level", "seed") if getattr(given, key) is None]
    if missing:
        problems.add(
            where,
            f"source 'test-rig' needs {missing} (sensor noise RMS / "
            "response RMS, e.g. level = 0.05, and the seed of the measurement)",
        )
        return None
    assert given.level is not None and given.seed is not None  # missing is empty
    if (
        not given.level > 0
        or given.averages is not None
        and given.averages < 2
        or not 0 <= given.overlap < 1
    ):
        problems.add(
            where,
            "need level > 0, averages >= 2 and 0 <= overlap < 1; got "
            f"level={given.level}, averages={given.averages}, "
            f"overlap={given.overlap}",
        )
        return None
    rig = TestRig(
        given.level,
        given.averages or TestRig.averages,
        given.overlap,
        given.window,
        cast(Literal["accelerance", "receptance"], given.quantity),  # one of SENSOR_QUANTITIES
    )
    try:
        rig.grid(frequency)
    except PipelineError as err:
        problems.add(where, str(err))
        return None
    return RigSource(rig, given.seed)


def _repeats(
    substructure: Substructure,
    first: MeasuredSubstructure,
    config: StudyConfig,
    where: str,
    problems: Problems,
) -> MeasuredFRF | None:
    assert substructure.uncertainty is not None  # _estimate: source 'repeats' given
    runs = [first.receptance]
    for k, name in enumerate(substructure.uncertainty.files):
        key = f"{where}.files[{k}]"
        source = dataclasses.replace(substructure, file=name, files={})
        found = read_source(source, config, key, problems)
        run = (
            None
            if found is None
            else measured(
                first.name, *found, first.receptance.frequency, substructure.resample, key, problems
            )
        )
        if run is not None:
            runs.append(run.receptance)
    if len(runs) != len(substructure.uncertainty.files) + 1:
        return None
    if len(runs) < 2:
        problems.add(
            f"{where}.files", "source 'repeats' needs at least one further file of the same entries"
        )
        return None
    try:
        return from_repeats(runs)
    except PipelineError as err:
        problems.add(f"{where}.files", str(err))
        return None


def _table(path: Path) -> pd.DataFrame:
    if file_format(path) == "parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path, comment="#")


def _given_std(
    substructure: Substructure, model: MeasuredSubstructure, where: str, problems: Problems
) -> MeasuredFRF | None:
    """The ``std`` column of a tidy table, relabelled and converted like the FRF."""
    if substructure.files or substructure.units or "units" in substructure.read:
        problems.add(
            f"{where}.source",
            "'std' reads the std column of one tidy CSV or "
            "Parquet file in SI units (file = ..., no units)",
        )
        return None
    try:
        table = _table(model.source)
        table = table.assign(
            output=table["output"].replace(substructure.rename),
            input=table["input"].replace(substructure.rename),
        )
        receptance = model.receptance
        kind = receptance.metadata.get("converted_from", "receptance")
        in_file = FRF(
            receptance.frequency,
            receptance.values,
            receptance.outputs,
            receptance.inputs,
            kind=kind,
            name=receptance.name,
        )
        std = measured_from_table(in_file, table, model.source).uncertainty.std
    except (PipelineError, KeyError, ValueError) as err:
        problems.add(f"{where}.source", f"{model.source}: {err}")
        return None
    # receptance = file quantity / (j omega)^n: the std scales by |(j omega)^-n|
    in_receptance = np.abs(
        in_file.with_values(std.astype(np.complex128)).to_kind("receptance").values
    )
    return from_std(receptance, in_receptance)


def estimate_source(
    substructure: Substructure,
    model: object,
    config: StudyConfig,
    frequency: np.ndarray,
    where: str,
    problems: Problems,
) -> Estimate:
    """One substructure's uncertainty by its entry's ``uncertainty`` (at ``where``): a
    file's estimate, or the test rig that will measure an analytic model.  A VP
    substructure's was estimated on its channels and impacts when they were read
    (``model.measured``); it is mapped to the VPs.

    Returns None when there were problems (added with key paths) or no uncertainty.
    """
    given = substructure.uncertainty
    if given is None:
        return None
    if isinstance(model, VirtualPointSubstructure):
        return None if model.measured is None else through_virtual_points(model.measured, model)
    with problems.scoped() as found:
        _check_keys(given, where, found)
    if found:
        return None
    if given.source == "test-rig":
        return _rig(given, model, frequency, where, problems)
    return _measured(substructure, model, config, where, problems)


def _measured(
    substructure: Substructure,
    model: object,
    config: StudyConfig,
    where: str,
    problems: Problems,
) -> MeasuredFRF | None:
    """The uncertainty of a measured file by the entry's source (not the test rig)."""
    given = substructure.uncertainty
    assert given is not None  # called for an entry with an uncertainty
    if not isinstance(model, MeasuredSubstructure):
        problems.add(
            f"{where}.source",
            f"{given.source!r} estimates the uncertainty of a "
            "measured file; an analytic model is exact, or measured by "
            "source = 'test-rig'",
        )
        return None
    if given.source == "repeats":
        return _repeats(substructure, model, config, where, problems)
    if given.source == "std":
        return _given_std(substructure, model, where, problems)
    averages, overlap, window = given.averages, given.overlap, given.window
    estimation = model.receptance.metadata.get("estimation")
    if averages is None and estimation is not None:  # estimated from time data here
        averages, overlap = estimation["segments"], estimation.get("overlap", 0.0)
        window = estimation.get("window", "boxcar")
    if averages is None:
        problems.add(
            f"{where}.averages",
            "missing; source 'coherence' needs the number of "
            "Welch averages of the measurement (the files do not carry it)",
        )
        return None
    try:
        return from_coherence(model.receptance, averages, overlap=overlap, window=window)
    except (PipelineError, ValueError) as err:
        problems.add(where, f"{model.source.name}: {err}")
        return None


def through_virtual_points(channels: MeasuredFRF, model: VirtualPointSubstructure) -> MeasuredFRF:
    """The uncertainty of a VP substructure: its channels' and impacts' (``channels``, as
    measured) mapped through ``t_u Y t_f^T``, exact to first order for a linear map."""
    transform = model.transformation
    assert transform is not None  # a study's VP substructure keeps its transformation
    frf = channels.frf
    left = _acting_on(transform.t_u, transform.source_outputs, frf.outputs)
    right = _acting_on(transform.t_f, transform.source_inputs, frf.inputs).T
    mapped, _ = transform_measured(
        channels, left, right, outputs=model.receptance.outputs, inputs=model.receptance.inputs
    )
    return MeasuredFRF(model.receptance, mapped.uncertainty)


def _acting_on(t: np.ndarray, order: Sequence[str], labels: Sequence[str]) -> np.ndarray:
    """``t`` (its columns in ``order``) with one column per label, in ``labels``' order."""
    full = np.zeros((t.shape[0], len(labels)), dtype=t.dtype)
    full[:, [list(labels).index(label) for label in order]] = t
    return full


def _check_section(
    section: UncertaintySection,
    estimates: Sequence[Estimate],
    frequency: np.ndarray,
    dofs: tuple[str, ...],
    problems: Problems,
) -> None:
    for i, pair in enumerate(section.ranking.components):
        unknown = [dof for dof in pair if dof not in dofs]
        if unknown:
            problems.add(
                f"uncertainty.ranking.components[{i}]",
                f"unknown DoF(s) {unknown}; the coupled result's DoFs are {list(dofs)}",
            )
    band = section.ranking.band_hz
    if band is not None and not np.any((frequency >= band[0]) & (frequency <= band[1])):
        problems.add(
            "uncertainty.ranking.band_hz",
            f"{list(band)} holds no line of the "
            f"axis {frequency[0]:g}-{frequency[-1]:g} Hz; give [low, high] Hz",
        )
    if not section.max_relative_std > 0:
        problems.add("uncertainty.max_relative_std", f"must be > 0, got {section.max_relative_std}")
    coverage = section.coverage
    if coverage is None:
        return
    if coverage.trials < MIN_TRIALS:
        problems.add(
            "uncertainty.coverage.trials",
            f"need >= {MIN_TRIALS} simulated tests for a coverage figure, got {coverage.trials}",
        )
    others = [i for i, e in enumerate(estimates) if isinstance(e, MeasuredFRF)]
    if others:
        problems.add(
            "uncertainty.coverage",
            "the check re-measures the exact substructures "
            f"with the simulated test rig; substructures {others} come from "
            "files, whose exact FRF is unknown: remove [uncertainty.coverage]",
        )


def plan_uncertainty(
    config: StudyConfig,
    built: Sequence[object],
    frequency: np.ndarray,
    dofs: tuple[str, ...],
    components: tuple[tuple[str, str], ...],
    dummy_mass: bool,
    problems: Problems,
) -> UncertaintyPlan | None:
    """The study's uncertainty settings, or None when it has none (or has problems).

    Parameters
    ----------
    config : StudyConfig
    built : sequence of Module or MeasuredSubstructure
        The substructures, in config order.
    frequency : ndarray, shape (n_freq,)
        The study's axis, Hz.
    dofs, components
        The coupled DoFs and the report's components (the ranking's default).
    dummy_mass : bool
        Whether the coupled results get a dummy-mass removal.
    problems : Problems
        Appended to, with key paths.
    """
    if all(s.uncertainty is None for s in config.substructures):
        if config.uncertainty is not None:
            problems.add(
                "uncertainty",
                "no substructure has an uncertainty; give "
                "substructures[i].uncertainty = { source = ... } or remove "
                "[uncertainty]",
            )
        return None
    with problems.scoped() as found:
        _check_coupling(config, dummy_mass, found)
        estimates = tuple(
            estimate_source(s, model, config, frequency, f"substructures[{i}].uncertainty", found)
            for i, (s, model) in enumerate(zip(config.substructures, built))
        )
        rigs = [i for i, e in enumerate(estimates) if isinstance(e, RigSource)]
        if rigs and config.noise is not None:
            found.add(
                "noise",
                "the noise study injects its noise into exact substructures; "
                f"substructures {rigs} are measured by the simulated test rig "
                "(source = 'test-rig'): run the noise study in a study of its own",
            )
        section = config.uncertainty or UncertaintySection()
        _check_section(section, estimates, frequency, dofs, found)
    if found:
        return None
    return UncertaintyPlan(estimates, section, section.ranking.components or components)

"""A study's sources: the parameter set, every substructure built (a module), read
(files, time data) or mixed (SEMM), and the frequency axis they are put on.

The first step of :func:`pipeline.plan.prepare`; problems are appended with their key
paths, and a substructure that failed is left out (nothing is computed for it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.choices import HALF_CAR_MODULES
from pipeline.config import StudyConfig
from pipeline.errors import ConfigError, SingularMatrixError
from pipeline.frf import FRF
from pipeline.measured import MeasuredSubstructure, measured, read_source, source_key
from pipeline.models.half_car import WHOLE_CAR, HalfCarParameters
from pipeline.models.matrices import DENSE_MAX_DOFS, MatrixModel
from pipeline.models.modal import ModalModel
from pipeline.models.sparse_solve import Factor
from pipeline.modules import (
    BuildContext,
    Module,
    build_module,
    check_keys,
    parameter_file,
    source_kind,
)
from pipeline.problems import Problems
from pipeline.semm.substructure import SemmParts, semm_parts, semm_substructure
from pipeline.uncertainty.estimate import MeasuredFRF
from pipeline.uncertainty.setup import estimate_source
from pipeline.vpt import PointConsistency
from pipeline.vpt.substructure import to_virtual_points

Source = Module | MeasuredSubstructure


def study_parameters(
    config: StudyConfig, problems: Problems
) -> tuple[HalfCarParameters | None, Path | None]:
    """The half-car parameter set the study names, when a half-car module uses it."""
    users = [
        f"substructures[{i}]"
        for i, s in enumerate(config.substructures)
        if s.model in HALF_CAR_MODULES
    ]
    if config.reference is not None and config.reference.model == WHOLE_CAR:
        users.append("reference.model")
    if not users:
        return None, None
    if config.study.parameters is None:
        problems.add(
            "study.parameters",
            f"missing; {', '.join(users)} use half-car modules, "
            'which need a parameter set (e.g. parameters = "paper")',
        )
        return None, None
    path = parameter_file(config)
    try:
        return HalfCarParameters.from_toml(path, overrides=config.study.overrides), path
    except ConfigError as err:
        problems.add("study.parameters", str(err))
        return None, None


def _singular_stiffness(model: Module) -> bool:
    """Whether a module's stiffness matrix is singular (free-free: rigid-body modes)."""
    if isinstance(model, MatrixModel) and model.n_dof > DENSE_MAX_DOFS:
        try:
            Factor(model.stiffness, f"{model.name}: K").solve(np.ones((model.n_dof, 1)))
        except SingularMatrixError:
            return True
        return False
    lumped = (
        model.generalised()
        if isinstance(model, ModalModel)
        else (model.dense() if isinstance(model, MatrixModel) else model)
    )
    return bool(np.linalg.matrix_rank(lumped.stiffness) < len(lumped.dofs))


def _axis(config: StudyConfig, models: list[Module], problems: Problems) -> np.ndarray:
    axis = config.frequency
    assert axis is not None  # called when the config gives [frequency]
    if axis.lines < 2 or not 0 <= axis.start_hz < axis.stop_hz:
        problems.add(
            "frequency",
            "need 0 <= start_hz < stop_hz and lines >= 2, got "
            f"start_hz={axis.start_hz}, stop_hz={axis.stop_hz}, lines={axis.lines}",
        )
        return np.empty(0)
    if axis.start_hz == 0:
        for model in models:
            if _singular_stiffness(model):
                problems.add(
                    "frequency.start_hz",
                    "0 Hz is not allowed because substructure "
                    f"{model.name!r} is free-free (its stiffness matrix is singular: rigid-body "
                    "modes), so its receptance is infinite at 0 Hz; start above 0, e.g. 0.05",
                )
    return np.linspace(axis.start_hz, axis.stop_hz, axis.lines)


def _file_axis(read: dict[int, FRF], problems: Problems) -> np.ndarray:
    """The common axis of every file substructure (no ``[frequency]``)."""
    first, axis = next(iter(read.items()), (None, None))
    if axis is None:  # every file failed to read: its problem says why, the axis follows
        return np.empty(0)
    for i, frf in read.items():
        same = frf.frequency.size == axis.frequency.size and np.allclose(
            frf.frequency, axis.frequency, rtol=1e-9, atol=0.0
        )
        if not same:
            problems.add(
                f"substructures[{i}]",
                f"its axis ({frf.frequency.size} lines, "
                f"{frf.frequency[0]:g}-{frf.frequency[-1]:g} Hz) differs from substructures"
                f"[{first}]'s ({axis.frequency.size} lines, {axis.frequency[0]:g}-"
                f"{axis.frequency[-1]:g} Hz); give [frequency] and resample = true",
            )
    return axis.frequency


def study_sources(
    config: StudyConfig, parameters: HalfCarParameters | None, problems: Problems
) -> tuple[list[Source], np.ndarray, dict[str, tuple[PointConsistency, ...]]]:
    """Every substructure's model (analytic) or receptance (files, transformed to their
    virtual points where they have ``vpt``), the axis and each VP's consistency."""
    models: dict[int, Module] = {}
    read: dict[int, tuple[FRF, tuple[Path, ...]]] = {}
    mixed: dict[int, SemmParts] = {}
    for i, s in enumerate(config.substructures):
        where = f"substructures[{i}]"
        with problems.scoped() as keys:
            check_keys(s, where, keys)
        if keys:
            continue
        if source_kind(s) == "file":
            found = read_source(s, config, where, problems)
            if found is not None:
                read[i] = found
        elif source_kind(s) == "semm":
            parts = semm_parts(s, config, parameters, where, problems)
            if parts is not None:
                mixed[i] = parts
        else:
            model = build_module(s, BuildContext(config, parameters), where, problems)
            if model is not None:
                models[i] = model
    analytic = any(source_kind(s) != "file" for s in config.substructures)
    if config.frequency is not None:
        frequency = _axis(config, [*models.values(), *(p.module for p in mixed.values())], problems)
    elif analytic:
        problems.add(
            "frequency",
            "missing; give [frequency] (start_hz, stop_hz, lines): the "
            "study has analytic substructures",
        )
        frequency = np.empty(0)
    else:
        frequency = _file_axis({i: frf for i, (frf, _) in read.items()}, problems)
    placed: dict[int, Source] = dict(models)
    consistency: dict[str, tuple[PointConsistency, ...]] = {}
    if frequency.size:
        for i, (frf, paths) in read.items():
            s = config.substructures[i]
            sub = measured(
                s.name,
                frf,
                paths,
                frequency,
                s.resample,
                f"substructures[{i}].{source_key(s)}",
                problems,
            )
            if sub is not None and s.vpt is not None:
                channels = estimate_source(
                    s, sub, config, frequency, f"substructures[{i}].uncertainty", problems
                )
                sub, consistency[s.name] = to_virtual_points(
                    sub,
                    s.vpt,
                    config,
                    f"substructures[{i}].vpt",
                    problems,
                    channels if isinstance(channels, MeasuredFRF) else None,
                ) or (None, ())
            if sub is not None:
                placed[i] = sub
        for i, parts in mixed.items():
            hybrid = semm_substructure(
                config.substructures[i], parts, frequency, config, f"substructures[{i}]", problems
            )
            if hybrid is not None:
                placed[i] = hybrid
    return [placed[i] for i in sorted(placed)], frequency, consistency

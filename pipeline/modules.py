"""Analytic modules of a study config: a ``[[substructures]]`` entry -> its model.

Each model type (:data:`pipeline.config_models.MODEL_TYPES`, the entry's keys) has its
builder in :data:`BUILDERS`: ``model = "lumped"`` builds a
:class:`~pipeline.models.lumped.LumpedModel` from masses, springs, dampers, rigid bars
and torsional springs; ``"matrices"`` reads M, K (C) into a
:class:`~pipeline.models.matrices.MatrixModel`; ``"modal"`` makes a
:class:`~pipeline.models.modal.ModalModel` from the config's table or a CSV; each
half-car module is built from the study's parameter set by
:mod:`pipeline.models.half_car`.  Every problem is added with its key path
(``substructures[1].springs[0]``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import MISSING, Field, dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import scipy.sparse

from pipeline.config import (
    Damping,
    HalfCarOptions,
    LumpedOptions,
    MatrixOptions,
    ModalOptions,
    StudyConfig,
    Substructure,
)
from pipeline.errors import PipelineError
from pipeline.models.half_car import MODULES, HalfCarParameters
from pipeline.models.lumped import GROUND, LumpedBuilder, LumpedModel
from pipeline.models.matrices import Evaluation, MatrixModel
from pipeline.models.matrix_files import read_dof_table, read_matrices
from pipeline.models.modal import ModalModel, read_modes_csv
from pipeline.problems import Problem, Problems
from pipeline.resources import data_path

Module = LumpedModel | MatrixModel | ModalModel
#: Dense or sparse, the same kind for every matrix of one model.
MatrixT = TypeVar("MatrixT", np.ndarray, scipy.sparse.csr_array)
#: ``evaluation = "auto"``: the largest matrix model solved by the direct path.
AUTO_DIRECT_MAX_DOFS = 20_000
#: ``evaluation = "auto"`` (or "modal" without modes): keep the modes below this
#: multiple of the axis' last line, so its error bound holds over the band.
AUTO_CUTOFF_FACTOR = 5.0


@dataclass(frozen=True)
class BuildContext:
    """What a model type's builder sees besides its entry.

    Attributes
    ----------
    config : StudyConfig
        The study: paths resolve against its file; its ``[frequency]`` axis.
    parameters : HalfCarParameters or None
        The study's parameter set (``[study] parameters``), which the half-car modules
        take their values from; None when the study names none (or it has a problem,
        reported under ``study.parameters``).
    """

    config: StudyConfig
    parameters: HalfCarParameters | None = None


#: ``builder(name, options, context, where, problems) -> module or None`` (None: its
#: problems were added).
Builder = Callable[[str, Any, BuildContext, str, Problems], Module | None]

#: The keys only a file source takes (a model entry refuses them).
FILE_KEYS = ("file", "files", "time", "read", "kind", "units", "resample", "vpt")


def source_kind(substructure: Substructure) -> str:
    """The entry's model type, or ``"file"`` (files or time data)."""
    return substructure.model or "file"


def given_keys(entry: Any) -> list[str]:
    """The keys of a config entry that differ from their defaults (i.e. were given)."""
    return [
        f.name
        for f in fields(entry)
        if not f.metadata.get("internal") and getattr(entry, f.name) != _default(f)
    ]


def _default(f: Field) -> object:
    return f.default if f.default_factory is MISSING else f.default_factory()


def check_keys(substructure: Substructure, where: str, problems: Problems) -> None:
    """Exactly one source; a model entry takes no file keys (the parser already refused
    any other model type's keys)."""
    sources = [key for key in ("model", "file", "files", "time") if getattr(substructure, key)]
    if len(sources) != 1:
        problems.add(
            where, f"give exactly one of model, file, files and time, got {sources or 'none'}"
        )
        return
    if substructure.model is None:
        return
    for key in given_keys(substructure):
        if key in FILE_KEYS:
            problems.add(
                f"{where}.{key}",
                f"applies to file substructures, not to model = {substructure.model!r}; remove it",
            )


def _relabelled(
    model: Module, rename: Mapping[str, str], where: str, problems: Problems
) -> Module | None:
    unknown = sorted(set(rename) - set(model.dofs))
    if unknown:
        problems.add(
            f"{where}.rename", f"the module has no DoF {unknown}; its DoFs are {list(model.dofs)}"
        )
        return None
    if isinstance(model, MatrixModel):
        return model.relabelled(tuple(rename.get(d, d) for d in model.labels))
    labels = tuple(rename.get(d, d) for d in model.dofs)
    if isinstance(model, ModalModel):
        return ModalModel(
            model.name,
            labels,
            model.frequencies_hz,
            model.damping_ratios,
            model.shapes,
            model.residual_flexibility,
            model.residual_inertia,
        )
    return LumpedModel(
        labels,
        model.mass,
        model.damping,
        model.stiffness,
        name=model.name,
        structural=model.structural,
    )


def _damping_problems(o: Damping, where: str, problems: Problems) -> None:
    if o.rayleigh is not None and min(o.rayleigh) < 0:
        problems.add(f"{where}.rayleigh", f"alpha and beta must be >= 0, got {list(o.rayleigh)}")
    if o.loss_factor < 0:
        problems.add(f"{where}.loss_factor", f"must be >= 0, got {o.loss_factor}")


def _with_damping(
    o: Damping,
    mass: MatrixT,
    damping: MatrixT,
    stiffness: MatrixT,
    structural: MatrixT | None,
) -> tuple[MatrixT, MatrixT | None]:
    """Viscous and structural damping with the entry's Rayleigh (``C += alpha M + beta
    K``) and loss factor (``D = eta K``), for dense and sparse matrices alike."""
    if o.rayleigh is not None:
        alpha, beta = o.rayleigh
        damping = damping + alpha * mass + beta * stiffness
    return damping, o.loss_factor * stiffness if o.loss_factor else structural


def _damped(model: LumpedModel, o: LumpedOptions, where: str, problems: Problems) -> LumpedModel:
    """The lumped model with the entry's Rayleigh and structural damping."""
    _damping_problems(o, where, problems)
    damping, structural = _with_damping(
        o, model.mass, model.damping, model.stiffness, model.structural
    )
    return LumpedModel(
        model.dofs, model.mass, damping, model.stiffness, name=model.name, structural=structural
    )


def _lumped_dofs(o: LumpedOptions) -> list[str]:
    named = list(o.masses)
    for a, b, _ in (*o.springs, *o.dampers):
        named += [a, b]
    for bar in o.rigid_bars:
        named += [bar.front, bar.rear]
    for spring in o.torsional_springs:
        named += [spring.front, spring.rear]
    return [dof for dof in dict.fromkeys(named) if dof != GROUND]


def build_lumped(
    name: str, o: LumpedOptions, context: BuildContext, where: str, problems: Problems
) -> LumpedModel | None:
    """The lumped module of a ``model = "lumped"`` entry."""
    builder = LumpedBuilder(_lumped_dofs(o), name=name)
    if not o.masses and not o.rigid_bars:
        problems.add(f"{where}.masses", "a lumped module needs masses (or rigid_bars)")
    with problems.scoped() as found:
        _add_elements(builder, o, where, found)
    if found:
        return None
    return _damped(builder.build(), o, where, problems)


def _add_elements(builder: LumpedBuilder, o: LumpedOptions, where: str, problems: Problems) -> None:
    """Every mass, spring, damper, rigid bar and torsional spring of the entry."""
    for dof, mass in o.masses.items():
        if mass < 0:
            problems.add(f"{where}.masses.{dof}", f"must be >= 0 kg, got {mass}")
        builder.mass(dof, mass)
    for key, add in (("springs", builder.spring), ("dampers", builder.damper)):
        for i, (a, b, value) in enumerate(getattr(o, key)):
            if a == GROUND or value < 0 or a == b:
                problems.add(
                    f"{where}.{key}[{i}]",
                    "need [dof, dof or 'ground', value >= 0] "
                    f"with two different DoFs, got {[a, b, value]}",
                )
                continue
            add(a, None if b == GROUND else b, value)
    for i, bar in enumerate(o.rigid_bars):
        if bar.length_front + bar.length_rear <= 0:
            problems.add(f"{where}.rigid_bars[{i}]", "length_front + length_rear must be > 0")
            continue
        builder.rigid_bar(
            bar.front,
            bar.rear,
            mass=bar.mass,
            inertia=bar.inertia,
            length_front=bar.length_front,
            length_rear=bar.length_rear,
        )
    for i, spring in enumerate(o.torsional_springs):
        if spring.length <= 0:
            problems.add(f"{where}.torsional_springs[{i}].length", "must be > 0")
            continue
        builder.torsional_spring(
            spring.front, spring.rear, stiffness=spring.stiffness, length=spring.length
        )


def _matrix_source(o: MatrixOptions, config: StudyConfig) -> Path | dict[str, Path]:
    assert o.matrices is not None  # the callers check
    return (
        config.resolve(o.matrices)
        if isinstance(o.matrices, str)
        else {name: config.resolve(path) for name, path in o.matrices.items()}
    )


def module_files(s: Substructure, config: StudyConfig) -> tuple[Path, ...]:
    """The files an analytic entry reads (matrices and their DoF table, a modal entry's
    modes file), for provenance."""
    o = s.options
    if isinstance(o, ModalOptions) and o.modes_file:
        return (config.resolve(o.modes_file),)
    if not isinstance(o, MatrixOptions) or o.matrices is None:
        return ()
    source = _matrix_source(o, config)
    found = (source,) if isinstance(source, Path) else tuple(source.values())
    return found + ((config.resolve(o.dofs_file),) if o.dofs_file else ())


def _matrix_labels(
    o: MatrixOptions, config: StudyConfig, stored: tuple[str, ...], where: str, problems: Problems
) -> tuple[str, ...]:
    """The row labels: ``dofs``, else ``dofs_file``, else those the source holds."""
    if o.dofs and o.dofs_file is not None:
        problems.add(
            f"{where}.dofs_file", "give the DoF labels either as dofs or in dofs_file, not both"
        )
        return ()
    if o.dofs_file is None:
        return tuple(o.dofs) or stored
    try:
        return read_dof_table(config.resolve(o.dofs_file))
    except PipelineError as err:
        problems.add(f"{where}.dofs_file", str(err))
        return ()


def _evaluation(
    o: MatrixOptions, config: StudyConfig, n: int, where: str, problems: Problems
) -> Evaluation | None:
    method = o.evaluation
    if method == "auto":
        modal = o.modes or o.modes_below_hz is not None or n > AUTO_DIRECT_MAX_DOFS
        method = "modal" if modal else "direct"
    below = o.modes_below_hz
    if method == "modal" and not o.modes and below is None and config.frequency is not None:
        below = AUTO_CUTOFF_FACTOR * config.frequency.stop_hz
    if method == "direct" and (o.modes or o.modes_below_hz is not None):
        problems.add(
            f"{where}.evaluation",
            "'direct' keeps every mode; remove modes and "
            "modes_below_hz, or use evaluation = 'modal' or 'craig-bampton'",
        )
        return None
    if method != "direct" and not 0 <= o.modes < n:
        problems.add(
            f"{where}.modes",
            f"must be 0 (the exact direct path) or 1..{n - 1} "
            f"(modal synthesis needs fewer modes than DoFs), got {o.modes}",
        )
        return None
    if method != "direct" and not o.modes and (below is None or below <= 0):
        problems.add(f"{where}.modes", f"{method} needs modes (a count) or modes_below_hz > 0")
        return None
    return Evaluation(method, o.modes, below, o.residual)


def _asymmetric(matrices: Mapping[str, scipy.sparse.csr_array]) -> list[str]:
    bad = []
    for name, m in matrices.items():
        difference = abs(m - m.T).max() if m.nnz else 0.0
        if difference > 1e-8 * max(abs(m).max() if m.nnz else 0.0, 1e-300):
            bad.append(name)
    return bad


def build_matrices(
    name: str, o: MatrixOptions, context: BuildContext, where: str, problems: Problems
) -> MatrixModel | None:
    """The matrix module of a ``model = "matrices"`` entry (matrices kept sparse)."""
    config = context.config
    if o.matrices is None:
        problems.add(
            f"{where}.matrices", "missing; give an .npz file or {M = 'M.mtx', K = 'K.mtx'}"
        )
        return None
    try:
        matrices, stored, responses = read_matrices(_matrix_source(o, config))
    except PipelineError as err:
        problems.add(f"{where}.matrices", str(err))
        return None
    with problems.scoped() as found:
        dofs = _matrix_labels(o, config, stored, where, found)
    if found:
        return None
    shapes = {name: m.shape for name, m in matrices.items()}
    n = len(dofs)
    if not dofs or any(shape != (n, n) for shape in shapes.values()):
        problems.add(
            f"{where}.dofs",
            f"need one label per matrix row ({n} given, matrices "
            f"{shapes}); give dofs = [...] or dofs_file (or store 'dofs' in the "
            ".npz)",
        )
        return None
    if len(set(dofs)) != n:
        twice = sorted({d for d in dofs if dofs.count(d) > 1})[:5] if n < 5000 else "some"
        problems.add(f"{where}.dofs", f"labels must be unique, {twice} repeat")
        return None
    asymmetric = _asymmetric(matrices)
    if asymmetric:
        problems.add(f"{where}.matrices", f"{asymmetric} are not symmetric")
        return None
    with problems.scoped() as found:
        evaluation = _evaluation(o, config, n, where, found)
        _damping_problems(o, where, found)
    if evaluation is None or found:
        return None
    mass, stiffness = matrices["M"], matrices["K"]
    damping, structural = _with_damping(
        o, mass, matrices.get("C", scipy.sparse.csr_array((n, n))), stiffness, matrices.get("D")
    )
    return MatrixModel(
        name,
        dofs,
        mass,
        scipy.sparse.csr_array(damping),
        stiffness,
        structural,
        evaluation,
        responses or None,
    )


def _square(
    rows: tuple[tuple[float, ...], ...], n: int, key: str, problems: Problems
) -> np.ndarray | None:
    if not rows:
        return None
    matrix = np.array(rows, dtype=object)
    if matrix.shape != (n, n):
        problems.add(
            key,
            f"must be a {n} x {n} table (DoFs in shapes order), got "
            f"{[len(r) for r in rows]} row lengths",
        )
        return None
    return matrix.astype(float)


def build_modal(
    name: str, o: ModalOptions, context: BuildContext, where: str, problems: Problems
) -> ModalModel | None:
    """The modal module of a ``model = "modal"`` entry."""
    config = context.config
    if o.modes_file is not None:
        if o.frequencies_hz or o.damping_ratios or o.shapes:
            problems.add(
                f"{where}.modes_file",
                "give the modes either in modes_file or as "
                "frequencies_hz, damping_ratios and shapes, not both",
            )
            return None
        try:
            dofs, frequencies, ratios, shapes = read_modes_csv(config.resolve(o.modes_file))
        except PipelineError as err:
            problems.add(f"{where}.modes_file", str(err))
            return None
    else:
        dofs = tuple(o.shapes)
        frequencies, ratios = np.array(o.frequencies_hz), np.array(o.damping_ratios)
        n_modes = frequencies.size
        bad = [
            Problem(f"{where}.shapes.{dof}", f"{len(v)} values, expected one per mode ({n_modes})")
            for dof, v in o.shapes.items()
            if len(v) != n_modes
        ]
        if not n_modes or not dofs or ratios.size != n_modes or bad:
            problems.add(
                where,
                "a modal module needs frequencies_hz, damping_ratios "
                f"(one per mode) and shapes = {{dof = [one value per mode]}}; got "
                f"{n_modes} frequencies, {ratios.size} damping ratios, "
                f"{len(dofs)} DoFs",
            )
            problems += bad
            return None
        shapes = np.array([o.shapes[dof] for dof in dofs], dtype=float)
    if (frequencies < 0).any() or (ratios < 0).any():
        problems.add(where, "natural frequencies and damping ratios must be >= 0")
        return None
    with problems.scoped() as found:
        flexibility = _square(
            o.residual_flexibility, len(dofs), f"{where}.residual_flexibility", found
        )
        inertia = _square(o.residual_inertia, len(dofs), f"{where}.residual_inertia", found)
    if found:
        return None
    return ModalModel(name, dofs, frequencies, ratios, shapes, flexibility, inertia)


def _half_car(module: str) -> Builder:
    """The builder of one of the paper's modules, from the study's parameter set."""

    def build(
        name: str, _: HalfCarOptions, context: BuildContext, where: str, problems: Problems
    ) -> LumpedModel | None:
        if context.parameters is None:  # a problem of study.parameters, reported there
            return None
        car = MODULES[module](context.parameters)
        return LumpedModel(car.dofs, car.mass, car.damping, car.stiffness, name=name)

    return build


#: How each model type of :data:`pipeline.config_models.MODEL_TYPES` builds its module
#: (a SEMM entry is mixed with its measurement instead, :mod:`pipeline.semm.substructure`).
BUILDERS: dict[str, Builder] = {
    **{module: _half_car(module) for module in MODULES},
    "lumped": build_lumped,
    "matrices": build_matrices,
    "modal": build_modal,
}


def build_module(
    s: Substructure, context: BuildContext, where: str, problems: Problems
) -> Module | None:
    """The module of an entry with a model type, relabelled by its ``rename``."""
    assert s.model is not None  # an analytic entry names its model type
    model = BUILDERS[s.model](s.name, s.options, context, where, problems)
    return None if model is None else _relabelled(model, s.rename, where, problems)


def parameter_file(config: StudyConfig) -> Path:
    """The parameter set a config names: a TOML path (relative to the config), or a name:
    the shipped ``data/parameters/<name>.toml`` first, else ``parameters/<name>.toml``
    beside the config."""
    name = str(config.study.parameters)
    if Path(name).suffix:
        return config.resolve(name)
    shipped = data_path("parameters", f"{name}.toml")
    return shipped if shipped.is_file() else config.resolve(f"parameters/{name}.toml")

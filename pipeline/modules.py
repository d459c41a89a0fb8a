"""Analytic modules of a study config: a ``[[substructures]]`` entry -> its model.

``model = "lumped"`` builds a :class:`~pipeline.models.lumped.LumpedModel` from masses,
springs, dampers, rigid bars and torsional springs; ``"matrices"`` reads M, K (C)
into a :class:`~pipeline.models.matrices.MatrixModel`; ``"modal"`` makes a
:class:`~pipeline.models.modal.ModalModel` from the config's table or a CSV; the
half-car modules come from :mod:`pipeline.models.half_car`.  Every problem is
appended with its key path (``substructures[1].springs[0]``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, Field, fields
from pathlib import Path

import numpy as np

from pipeline.config import HALF_CAR_MODELS, StudyConfig, Substructure
from pipeline.errors import PipelineError
from pipeline.models.half_car import MODULES, HalfCarParameters
from pipeline.models.lumped import GROUND, LumpedBuilder, LumpedModel
from pipeline.models.matrices import MatrixModel, read_matrices
from pipeline.resources import data_path
from pipeline.models.modal import ModalModel, read_modes_csv

Module = LumpedModel | MatrixModel | ModalModel

#: The keys each kind of source uses, besides name, model, rename, uncertainty and remove.
SOURCE_KEYS: Mapping[str, tuple[str, ...]] = {
    "half-car": (),
    "lumped": ("masses", "springs", "dampers", "rigid_bars", "torsional_springs", "rayleigh",
               "loss_factor"),
    "matrices": ("matrices", "dofs", "modes", "rayleigh", "loss_factor"),
    "modal": ("frequencies_hz", "damping_ratios", "shapes", "modes_file",
              "residual_flexibility", "residual_inertia"),
    "file": ("file", "files", "read", "kind", "units", "resample", "vpt"),
}
_ALWAYS = ("name", "model", "rename", "uncertainty", "remove")


def source_kind(substructure: Substructure) -> str:
    """``"half-car"``, ``"lumped"``, ``"matrices"``, ``"modal"`` or ``"file"``."""
    if substructure.model in HALF_CAR_MODELS:
        return "half-car"
    return substructure.model or "file"


def given_keys(entry: object) -> list[str]:
    """The keys of a config entry that differ from their defaults (i.e. were given)."""
    return [f.name for f in fields(entry) if not f.metadata.get("internal")
            and getattr(entry, f.name) != _default(f)]


def _default(f: Field) -> object:
    return f.default if f.default_factory is MISSING else f.default_factory()


def check_keys(substructure: Substructure, where: str, problems: list[str]) -> None:
    """Each key given belongs to the entry's kind of source; exactly one source."""
    sources = [key for key in ("model", "file", "files") if getattr(substructure, key)]
    if len(sources) != 1:
        problems.append(f"{where}: give exactly one of model, file and files, got "
                        f"{sources or 'none'}")
        return
    kind = source_kind(substructure)
    allowed = set(SOURCE_KEYS[kind]) | set(_ALWAYS)
    for key in given_keys(substructure):
        if key not in allowed:
            users = [k for k, keys in SOURCE_KEYS.items() if key in keys]
            problems.append(f"{where}.{key}: applies to {' and '.join(users)} substructures, "
                            f"not to {kind!r}; remove it")


def _relabelled(model: Module, rename: Mapping[str, str], where: str, problems: list[str]
                ) -> Module | None:
    unknown = sorted(set(rename) - set(model.dofs))
    if unknown:
        problems.append(f"{where}.rename: the module has no DoF {unknown}; its DoFs are "
                        f"{list(model.dofs)}")
        return None
    labels = tuple(rename.get(d, d) for d in model.dofs)
    if isinstance(model, ModalModel):
        return ModalModel(model.name, labels, model.frequencies_hz, model.damping_ratios,
                          model.shapes, model.residual_flexibility, model.residual_inertia)
    lumped = model.model if isinstance(model, MatrixModel) else model
    relabelled = LumpedModel(labels, lumped.mass, lumped.damping, lumped.stiffness,
                             name=lumped.name, structural=lumped.structural)
    return MatrixModel(relabelled, model.modes) if isinstance(model, MatrixModel) else relabelled


def _damped(model: LumpedModel, s: Substructure, where: str, problems: list[str]
            ) -> LumpedModel:
    """Rayleigh (``C += alpha M + beta K``) and structural (``j eta K``) damping."""
    damping = model.damping
    if s.rayleigh is not None:
        alpha, beta = s.rayleigh
        if alpha < 0 or beta < 0:
            problems.append(f"{where}.rayleigh: alpha and beta must be >= 0, got {[alpha, beta]}")
        damping = damping + alpha * model.mass + beta * model.stiffness
    if s.loss_factor < 0:
        problems.append(f"{where}.loss_factor: must be >= 0, got {s.loss_factor}")
    structural = s.loss_factor * model.stiffness if s.loss_factor else model.structural
    return LumpedModel(model.dofs, model.mass, damping, model.stiffness, name=model.name,
                       structural=structural)


def _lumped_dofs(s: Substructure) -> list[str]:
    named = list(s.masses)
    for a, b, _ in (*s.springs, *s.dampers):
        named += [a, b]
    for element in (*s.rigid_bars, *s.torsional_springs):
        named += [element.front, element.rear]
    return [dof for dof in dict.fromkeys(named) if dof != GROUND]


def build_lumped(s: Substructure, where: str, problems: list[str]) -> LumpedModel | None:
    """The lumped module of a ``model = "lumped"`` entry."""
    builder = LumpedBuilder(_lumped_dofs(s), name=s.name)
    if not s.masses and not s.rigid_bars:
        problems.append(f"{where}.masses: a lumped module needs masses (or rigid_bars)")
    before = len(problems)
    for dof, mass in s.masses.items():
        if mass < 0:
            problems.append(f"{where}.masses.{dof}: must be >= 0 kg, got {mass}")
        builder.mass(dof, mass)
    for key, add in (("springs", builder.spring), ("dampers", builder.damper)):
        for i, (a, b, value) in enumerate(getattr(s, key)):
            if a == GROUND or value < 0 or a == b:
                problems.append(f"{where}.{key}[{i}]: need [dof, dof or 'ground', value >= 0] "
                                f"with two different DoFs, got {[a, b, value]}")
                continue
            add(a, None if b == GROUND else b, value)
    for i, bar in enumerate(s.rigid_bars):
        if bar.length_front + bar.length_rear <= 0:
            problems.append(f"{where}.rigid_bars[{i}]: length_front + length_rear must be > 0")
            continue
        builder.rigid_bar(bar.front, bar.rear, mass=bar.mass, inertia=bar.inertia,
                          length_front=bar.length_front, length_rear=bar.length_rear)
    for i, spring in enumerate(s.torsional_springs):
        if spring.length <= 0:
            problems.append(f"{where}.torsional_springs[{i}].length: must be > 0")
            continue
        builder.torsional_spring(spring.front, spring.rear, stiffness=spring.stiffness,
                                 length=spring.length)
    if len(problems) > before:
        return None
    return _damped(builder.build(), s, where, problems)


def build_matrices(s: Substructure, config: StudyConfig, where: str, problems: list[str]
                   ) -> MatrixModel | None:
    """The matrix module of a ``model = "matrices"`` entry."""
    if s.matrices is None:
        problems.append(f"{where}.matrices: missing; give an .npz file or "
                        "{M = 'M.mtx', K = 'K.mtx'}")
        return None
    source = (config.resolve(s.matrices) if isinstance(s.matrices, str)
              else {name: config.resolve(path) for name, path in s.matrices.items()})
    try:
        matrices, stored = read_matrices(source)
    except PipelineError as err:
        problems.append(f"{where}.matrices: {err}")
        return None
    dofs = tuple(s.dofs) or stored
    shapes = {name: m.shape for name, m in matrices.items()}
    n = len(dofs)
    if not dofs or any(shape != (n, n) for shape in shapes.values()):
        problems.append(f"{where}.dofs: need one label per matrix row ({n} given, matrices "
                        f"{shapes}); give dofs = [...] (or store 'dofs' in the .npz)")
        return None
    asymmetric = [name for name, m in matrices.items() if not np.allclose(m, m.T)]
    if asymmetric:
        problems.append(f"{where}.matrices: {asymmetric} are not symmetric")
        return None
    if s.modes < 0 or s.modes >= n:
        problems.append(f"{where}.modes: must be 0 (dense solve) or 1..{n - 1} (modal "
                        f"synthesis needs fewer modes than DoFs), got {s.modes}")
        return None
    model = LumpedModel(dofs, matrices["M"], matrices.get("C", np.zeros((n, n))), matrices["K"],
                        name=s.name)
    return MatrixModel(_damped(model, s, where, problems), s.modes)


def _square(rows: tuple[tuple[float, ...], ...], n: int, key: str, problems: list[str]
            ) -> np.ndarray | None:
    if not rows:
        return None
    matrix = np.array(rows, dtype=object)
    if matrix.shape != (n, n):
        problems.append(f"{key}: must be a {n} x {n} table (DoFs in shapes order), got "
                        f"{[len(r) for r in rows]} row lengths")
        return None
    return matrix.astype(float)


def build_modal(s: Substructure, config: StudyConfig, where: str, problems: list[str]
                ) -> ModalModel | None:
    """The modal module of a ``model = "modal"`` entry."""
    if s.modes_file is not None:
        if s.frequencies_hz or s.damping_ratios or s.shapes:
            problems.append(f"{where}.modes_file: give the modes either in modes_file or as "
                            "frequencies_hz, damping_ratios and shapes, not both")
            return None
        try:
            dofs, frequencies, ratios, shapes = read_modes_csv(config.resolve(s.modes_file))
        except PipelineError as err:
            problems.append(f"{where}.modes_file: {err}")
            return None
    else:
        dofs = tuple(s.shapes)
        frequencies, ratios = np.array(s.frequencies_hz), np.array(s.damping_ratios)
        n_modes = frequencies.size
        bad = [f"{where}.shapes.{dof}: {len(v)} values, expected one per mode ({n_modes})"
               for dof, v in s.shapes.items() if len(v) != n_modes]
        if not n_modes or not dofs or ratios.size != n_modes or bad:
            problems.append(f"{where}: a modal module needs frequencies_hz, damping_ratios "
                            f"(one per mode) and shapes = {{dof = [one value per mode]}}; got "
                            f"{n_modes} frequencies, {ratios.size} damping ratios, "
                            f"{len(dofs)} DoFs")
            problems.extend(bad)
            return None
        shapes = np.array([s.shapes[dof] for dof in dofs], dtype=float)
    if (frequencies < 0).any() or (ratios < 0).any():
        problems.append(f"{where}: natural frequencies and damping ratios must be >= 0")
        return None
    before = len(problems)
    flexibility = _square(s.residual_flexibility, len(dofs), f"{where}.residual_flexibility",
                          problems)
    inertia = _square(s.residual_inertia, len(dofs), f"{where}.residual_inertia", problems)
    if len(problems) > before:
        return None
    return ModalModel(s.name, dofs, frequencies, ratios, shapes, flexibility, inertia)


def build_module(s: Substructure, config: StudyConfig, parameters: HalfCarParameters | None,
                 where: str, problems: list[str]) -> Module | None:
    """The analytic module of a substructure entry, relabelled by its ``rename``."""
    kind = source_kind(s)
    if kind == "half-car":
        if parameters is None:
            return None
        model = MODULES[s.model](parameters)
        model = LumpedModel(model.dofs, model.mass, model.damping, model.stiffness, name=s.name)
    elif kind == "lumped":
        model = build_lumped(s, where, problems)
    elif kind == "matrices":
        model = build_matrices(s, config, where, problems)
    else:
        model = build_modal(s, config, where, problems)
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

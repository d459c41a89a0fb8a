"""Virtual points in a study: a file substructure's ``vpt`` table, applied to its FRF.

A ``[[substructures]]`` entry read from files (or a measured ``[reference]``) may carry
``vpt = { channels = ..., impacts = ..., points = ... }``: once its FRF is on the
study's axis and in receptance, it is transformed to its virtual points
(:func:`pipeline.vpt.transform_substructure`), so the interfaces name VP DoFs
(``"<vp>:+X"`` ... ``"<vp>:+RZ"``) and the consistency of every VP is kept for
the summary and the report.  The tables are paths relative to the config; they
become inputs of the run (hashed in ``summary.json["inputs"]``).  ``node_offset``
moves the VP labels (``100``: VP 1 is ``"101:+X"``), ``rename`` then maps VP DoF
labels to study labels (``"1:+Z" = "u1"``), and ``layout_check`` compares the
layout with a minimal one under simulated test-rig noise
(:mod:`pipeline.vpt.layout`) when the study runs.  Two substructures whose VPs
get the same labels (both numbered 1-3, as pyFBS users do) are refused with the
``node_offset`` that separates them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd

from pipeline.config import CouplingSection, LayoutCheck, StudyConfig, VirtualPoints
from pipeline.coupling import Bushing
from pipeline.errors import PipelineError
from pipeline.frf import FRF
from pipeline.measured import MeasuredSubstructure
from pipeline.noise.checks import check_test_rig
from pipeline.problems import Problems
from pipeline.registry import LM_FBS
from pipeline.uncertainty.estimate import MeasuredFRF
from pipeline.vpt import (
    Geometry,
    PointConsistency,
    Transformation,
    check_consistency,
    consistency,
    load_geometry,
    transformation,
)
from pipeline.vpt.layout import (
    MAX_SUBSETS,
    LayoutPlan,
    LayoutResult,
    run_layout_check,
    subset_count,
)
from pipeline.vpt.points import vp_label
from pipeline.vpt.tables import read_table


@dataclass(frozen=True, eq=False)
class VirtualPointSubstructure(MeasuredSubstructure):
    """A file substructure transformed to its virtual points.

    Parameters
    ----------
    layout : LayoutPlan or None
        Its ``vpt.layout_check``, None without one.
    transformation : Transformation or None
        ``receptance = t_u Y t_f^T`` of the channels and impacts as measured, ``Y``.
    measured : MeasuredFRF or None
        ``Y`` with its measured uncertainty, when the entry has one (the outlier test
        judged each row against it; :mod:`pipeline.uncertainty.setup` maps it to the VPs).
    """

    layout: LayoutPlan | None = None
    transformation: Transformation | None = None
    measured: MeasuredFRF | None = None


def _table(name: str, config: StudyConfig, key: str, problems: Problems) -> Path:
    """A table's path; a missing file is a problem at ``key``."""
    path = config.resolve(name)
    if not path.is_file():
        problems.add(key, f"no such file {path} (paths are relative to the config)")
    return path


def to_virtual_points(
    substructure: MeasuredSubstructure,
    section: VirtualPoints,
    config: StudyConfig,
    where: str,
    problems: Problems,
    measured: MeasuredFRF | None = None,
) -> tuple[MeasuredSubstructure, tuple[PointConsistency, ...]] | None:
    """A measured substructure transformed to its virtual points, with their consistency.

    Parameters
    ----------
    substructure : MeasuredSubstructure
        Its receptance on the study's axis, shape (n_freq, n_channels, n_impacts), m/N.
    section : VirtualPoints
        The entry's ``vpt`` table.
    config : StudyConfig
        The study (tables are relative to its file).
    where : str
        Key path of ``section`` (``substructures[0].vpt``).
    problems : Problems
        Appended to, each with its key path.
    measured : MeasuredFRF, optional
        ``substructure``'s receptance with its measured uncertainty: the outlier test
        judges each row against it, and the result keeps it.

    Returns
    -------
    (VirtualPointSubstructure, tuple of PointConsistency) or None
        The substructure with receptance ``T_u Y T_f^T`` (VP DoFs, renamed by
        ``section.rename``, then pass-through channels and impacts), the tables
        among its sources and its layout check's plan; one consistency per VP.
        None when there were problems.
    """
    with problems.scoped() as found:
        channels = _table(section.channels, config, f"{where}.channels", found)
        impacts = _table(section.impacts, config, f"{where}.impacts", found)
        if isinstance(section.points, tuple):
            points: Path | list[Path] = [
                _table(name, config, f"{where}.points[{i}]", found)
                for i, name in enumerate(section.points)
            ]
        else:
            points = _table(section.points, config, f"{where}.points", found)
        _check_numbers(section, where, found)
        if section.layout_check is not None:
            _check_options(section.layout_check, f"{where}.layout_check", found)
    if found:
        return None
    try:
        geometry = load_geometry(
            channels,
            impacts,
            points if isinstance(points, Path) else [*points],
            label_column=section.label_column,
            extra_columns=section.extra_columns,
            node_offset=section.node_offset,
        )
        transform = transformation(
            substructure.receptance,
            geometry,
            weights=section.weights,
            pass_through=section.pass_through,
        )
        rated = consistency(
            substructure.receptance,
            transform,
            limit=section.outlier_limit,
            floor=section.misfit_floor,
            variance=None if measured is None else measured.uncertainty.variance,
        )
        check_consistency(
            rated, threshold=section.threshold or None, source=substructure.receptance.name
        )
        frf = transform.apply(substructure.receptance)
    except PipelineError as err:
        problems.add(where, str(err))
        return None
    with problems.scoped() as found:
        _clashes(geometry, section, config, where, found)
        renamed = _renamed(frf, section.rename, f"{where}.rename", found)
        layout = None
        if section.layout_check is not None and renamed is not None:
            layout = _layout(substructure.receptance, geometry, section, where, found)
    if renamed is None or found:
        return None
    sources = (
        *substructure.sources,
        channels,
        impacts,
        *(points if isinstance(points, list) else [points]),
    )
    return VirtualPointSubstructure(
        substructure.name, renamed, substructure.source, sources, layout, transform, measured
    ), rated


def _check_numbers(section: VirtualPoints, where: str, problems: Problems) -> None:
    """The numeric keys: threshold, outlier_limit, misfit_floor and node_offset."""
    if not 0.0 <= section.threshold <= 1.0:
        problems.add(
            f"{where}.threshold", f"must be in [0, 1] (0: never warn), got {section.threshold}"
        )
    if not (section.outlier_limit == 0.0 or section.outlier_limit > 1.0) or not np.isfinite(
        section.outlier_limit
    ):
        problems.add(
            f"{where}.outlier_limit",
            "must be > 1 (times the noise level of the "
            f"other rows; default 3) or 0 (never flag), got {section.outlier_limit}",
        )
    if not (np.isfinite(section.misfit_floor) and section.misfit_floor >= 0.0):
        problems.add(
            f"{where}.misfit_floor",
            f"must be a finite number >= 0 (default 1e-10), got {section.misfit_floor}",
        )
    if section.node_offset < 0:
        problems.add(
            f"{where}.node_offset",
            f"must be >= 0 (VP n gets node n + node_offset), got {section.node_offset}",
        )


def vp_labels(section: VirtualPoints, config: StudyConfig) -> set[str]:
    """The DoF labels a ``vpt`` section gives its VPs (after ``node_offset`` and
    ``rename``), read from its VP tables; unreadable tables give none (their own
    entry reports them)."""
    names = section.points if isinstance(section.points, tuple) else (section.points,)
    labels: set[str] = set()
    for name in names:
        try:
            table = read_table(config.resolve(name))
            rows = zip(table["Grouping"], table["Description"])
            found = {
                vp_label(int(g) + section.node_offset, d)
                for g, d in rows
                if pd.notna(g) and float(g).is_integer() and float(g) >= 1
            }
        except (PipelineError, KeyError, TypeError, ValueError, OSError):
            continue
        labels |= {section.rename.get(label, label) for label in found if label is not None}
    return labels


def _clashes(
    geometry: Geometry, section: VirtualPoints, config: StudyConfig, where: str, problems: Problems
) -> None:
    """VP labels of ``section`` that an earlier substructure's VPs have too, with the key
    that separates them."""
    index = next((i for i, s in enumerate(config.substructures) if s.vpt is section), None)
    if index is None:
        return  # a reference or a SEMM part: not coupled beside the other substructures
    mine = {
        section.rename.get(label, label): p.grouping
        for p in geometry.points
        for label in p.all_labels()
    }
    for j, other in enumerate(config.substructures[:index]):
        theirs = vp_labels(other.vpt, config) if other.vpt is not None else set()
        shared = [label for label in mine if label in theirs]  # in VP order
        if shared:
            offset = _free_offset(geometry, section, theirs)
            first = mine[shared[0]]
            problems.add(
                where,
                f"its virtual points {sorted({mine[label] for label in shared})} have "
                f"the DoF labels {shared[:3]}{' ...' if len(shared) > 3 else ''} of "
                f"substructures[{j}] ({other.name!r}) too (both number their VPs alike): "
                f"set {where}.node_offset = {offset} (VP {first} becomes "
                f"'{first + offset}:+X', ...) and name those labels in coupling.interfaces",
            )
            return


def _free_offset(geometry: Geometry, section: VirtualPoints, theirs: set[str]) -> int:
    """The smallest multiple of 100 above ``node_offset`` giving labels clear of ``theirs``."""
    offset = (section.node_offset // 100 + 1) * 100
    while any(
        f"{p.grouping + offset}:{label.split(':', 1)[1]}" in theirs
        for p in geometry.points
        for label in p.all_labels()
    ):
        offset += 100
    return offset


def _renamed(frf: FRF, rename: Mapping[str, str], where: str, problems: Problems) -> FRF | None:
    """``frf`` with ``rename`` applied; unknown keys and clashing labels are problems."""
    labels = tuple(dict.fromkeys(frf.outputs + frf.inputs))
    unknown = sorted(set(rename) - set(labels))
    if unknown:
        problems.add(
            where, f"{unknown} are not DoFs of the transformed FRF; its DoFs are {list(labels)}"
        )
        return None
    for side in (frf.outputs, frf.inputs):
        new = [rename.get(label, label) for label in side]
        repeated = sorted({label for label in new if new.count(label) > 1})
        if repeated:
            problems.add(
                where, f"gives {repeated} to more than one DoF; each new label must be unused"
            )
            return None
    return frf.relabel(rename)


def _check_options(options: LayoutCheck, where: str, problems: Problems) -> None:
    if where.startswith("reference"):
        problems.add(where, "applies to substructures (a reference is not coupled); remove it")
    if not options.level > 0:
        problems.add(f"{where}.level", f"the test-rig noise level must be > 0, got {options.level}")
    if options.trials < 1:
        problems.add(f"{where}.trials", f"need >= 1 simulated test, got {options.trials}")
    check_test_rig(options.test_rig, f"{where}.test_rig", problems)


def _layout(
    measured: FRF, geometry: Geometry, section: VirtualPoints, where: str, problems: Problems
) -> LayoutPlan | None:
    """The layout check's plan; None (with problems) when there is nothing to compare,
    too much to try or an axis the test rig cannot simulate."""
    counts = subset_count(geometry, section.weights)
    refused = Problems()
    if all(n == 1 for n in counts.values()):
        refused.add(
            f"{where}.layout_check",
            "every VP has exactly as many channels and "
            "impacts as DoFs, so it is its own minimal layout; add channels or "
            "impacts, or remove layout_check",
        )
    many = {side: n for side, n in counts.items() if n > MAX_SUBSETS}
    if many:
        refused.add(
            f"{where}.layout_check",
            "the minimal layout tries every subset, and "
            f"{many} exceed {MAX_SUBSETS}; give fewer rows weight > 0 or remove "
            "layout_check",
        )
    step = np.diff(measured.frequency)
    if step.size == 0 or not np.allclose(step, step[0], rtol=1e-9, atol=0.0):
        refused.add(
            f"{where}.layout_check",
            "the test rig simulates a Welch estimate, "
            "which needs a uniformly spaced frequency axis",
        )
    problems += refused
    check = section.layout_check
    assert check is not None  # called only for a table with a layout check
    return (
        None
        if refused
        else LayoutPlan.build(
            check,
            measured,
            geometry,
            section.weights,
            section.rename,
            section.pass_through,
        )
    )


def layout_plans(substructures: Sequence[object]) -> dict[int, LayoutPlan]:
    """The layout check of each substructure that has one, by position."""
    return {
        i: s.layout
        for i, s in enumerate(substructures)
        if isinstance(s, VirtualPointSubstructure) and s.layout is not None
    }


def layout_checks(
    substructures: Sequence[MeasuredSubstructure | object],
    frfs: Sequence[FRF],
    coupling: CouplingSection,
    sides: tuple[Sequence[str], Sequence[str]],
    bushings: Mapping[tuple[str, str], Bushing] | None,
) -> dict[str, LayoutResult]:
    """Run every substructure's layout check, by substructure name.

    Parameters
    ----------
    substructures : sequence
        The study's substructures (those with a layout check are
        :class:`VirtualPointSubstructure`).
    frfs : sequence of FRF
        Their noise-free receptances on the study's axis.
    coupling : CouplingSection
        Interfaces, methods (lm-fbs when listed, else the first) and regularisation.
    sides : (outputs, inputs)
        The coupled DoFs compared.
    bushings : mapping, optional
        The study's interface bushings.
    """
    method = LM_FBS if LM_FBS in coupling.methods else coupling.methods[0]
    regularisation = None if coupling.regularisation is None else coupling.regularisation.options()
    return {
        cast(VirtualPointSubstructure, substructures[i]).name: run_layout_check(
            plan,
            i,
            frfs,
            coupling.interfaces,
            *sides,
            method=method,
            bushings=bushings,
            regularisation=regularisation,
        )
        for i, plan in layout_plans(substructures).items()
    }

"""Report tables of a study's substructures: each one's source and its parameters."""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np

from pipeline.config import Damping, LumpedOptions
from pipeline.measured import MeasuredSubstructure
from pipeline.models.matrices import MatrixModel
from pipeline.models.modal import ModalModel
from pipeline.modules import source_kind
from pipeline.plan import Plan
from pipeline.report.builder import Report

Row = tuple[object, ...]


def _damping_rows(s: Damping) -> list[Row]:
    rows: list[Row] = []
    if s.rayleigh is not None:
        rows.append(
            ("rayleigh", "all", f"alpha = {s.rayleigh[0]:g}, beta = {s.rayleigh[1]:g}", "1/s, s")
        )
    if s.loss_factor:
        rows.append(("loss factor", "all", s.loss_factor, "-"))
    return rows


def lumped_rows(s: LumpedOptions) -> list[Row]:
    """(element, DoFs, value, unit) of a lumped module."""
    rows: list[Row] = [("mass", dof, value, "kg") for dof, value in s.masses.items()]
    rows += [("spring", f"{a} - {b}", value, "N/m") for a, b, value in s.springs]
    rows += [("damper", f"{a} - {b}", value, "N s/m") for a, b, value in s.dampers]
    rows += [
        (
            "rigid bar",
            f"{bar.front} - {bar.rear}",
            f"m = {bar.mass:g}, I = {bar.inertia:g}, L_f = {bar.length_front:g}, "
            f"L_r = {bar.length_rear:g}",
            "kg, kg m^2, m",
        )
        for bar in s.rigid_bars
    ]
    rows += [
        (
            "torsional spring",
            f"{t.front} - {t.rear}",
            f"{t.stiffness:g} over {t.length:g} m",
            "N m/rad",
        )
        for t in s.torsional_springs
    ]
    return rows + _damping_rows(s)


def modal_rows(
    frequencies: Sequence[float] | np.ndarray, ratios: Sequence[float] | np.ndarray
) -> list[Row]:
    """(mode, frequency, damping ratio) of a modal module."""
    return [(r + 1, float(f), float(z)) for r, (f, z) in enumerate(zip(frequencies, ratios))]


def add_substructures(report: Report, plan: Plan) -> None:
    """The Substructures section: a source table, then each analytic module's parameters."""
    config = plan.config
    report.section("Substructures")
    rows = []
    for s, model in zip(config.substructures, plan.substructures):
        source = (
            ", ".join(p.name for p in model.sources)
            if isinstance(model, MeasuredSubstructure)
            else f"model = {s.model}"
        )
        rows.append(
            (
                s.name,
                source + (" (removed: enters with -Y)" if s.remove else ""),
                ", ".join(model.dofs),
            )
        )
    report.add_table(["substructure", "source", "DoFs"], rows, caption="study labels after rename")
    for s, model in zip(config.substructures, plan.substructures):
        kind = source_kind(s)
        if kind == "lumped":
            report.add_table(
                ["element", "DoFs", "value", "unit"],
                lumped_rows(s.options),
                caption=f"{s.name}: lumped module",
            )
        elif kind == "matrices":
            matrix = cast(MatrixModel, model)  # a matrices module builds a MatrixModel
            solve = (
                f"modal synthesis of the lowest {matrix.modes} of {len(model.dofs)} modes "
                "(truncated: the errors include the truncation)"
                if matrix.modes
                else "dense solve per line"
            )
            report.add_table(
                ["key", "value"],
                [
                    ("matrices", str(s.options.matrices)),
                    ("DoFs", len(model.dofs)),
                    ("FRF", solve),
                    *[(r[0], r[2]) for r in _damping_rows(s.options)],
                ],
                caption=f"{s.name}: matrix module",
            )
        elif kind == "modal":
            modal = cast(ModalModel, model)  # a modal module builds a ModalModel
            report.add_table(
                ["mode", "frequency [Hz]", "damping ratio [-]"],
                modal_rows(modal.frequencies_hz, modal.damping_ratios),
                caption=f"{s.name}: modal module, mass-normalised shapes at "
                f"{', '.join(model.dofs)}"
                + ("; with residual terms" if modal.has_residuals else ""),
            )

"""Decoupling in a study: substructures marked ``remove = true``.

A removed substructure (e.g. a fixture measured together with the assembly, or
the frame under an engine measured through virtual points) enters the coupling
with its receptance negated: every method then subtracts it (LM-FBS
``Y - (Y B^T) (B Y B^T)^-1 (B Y)`` with the block ``-Y_removed``, primal coupling
with ``Z = (-Y_removed)^-1 = -Z_removed``).  Its interface pairs name the
assembly's DoF first and the removed part's second, so the result keeps the
assembly's labels; the removed part's own DoFs are not in the result.

The analytic truth of such a study (``[reference] model = "assembled"``) is the
primal assembly with the removed substructures' M, C, K (and structural damping)
subtracted: at the remaining DoFs it is the remaining part's receptance whenever
the removed part is exactly a substructure of the assembly (the removed part's
own coordinates then cancel against the assembly's by condensation).
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.config import StudyConfig
from pipeline.frf import FRF
from pipeline.measured import MeasuredSubstructure
from pipeline.models.lumped import LumpedModel
from pipeline.models.matrices import MatrixModel
from pipeline.models.modal import ModalModel
from pipeline.modules import Module
from pipeline.problems import Problems

Source = Module | MeasuredSubstructure


def removed_names(config: StudyConfig) -> tuple[str, ...]:
    """Names of the substructures with ``remove = true``."""
    return tuple(s.name for s in config.substructures if s.remove)


def signed(frfs: Sequence[FRF], config: StudyConfig) -> list[FRF]:
    """The substructure receptances as coupled: ``-Y`` for each removed one.

    Parameters
    ----------
    frfs : sequence of FRF
        Receptances (m/N), one per ``config.substructures`` entry, in order, each
        shape (n_freq, n_out_s, n_in_s).
    """
    return [-frf if s.remove else frf for frf, s in zip(frfs, config.substructures)]


def check_removal(config: StudyConfig, built: Sequence[Source], problems: Problems) -> None:
    """The removed substructures' problems, each with its key path.

    Something must remain; each removed part is attached by a pair that names the
    assembly's DoF first; no bushing joins a removed part (its receptance would be
    added, not subtracted); not the whole half-car as reference; no noise or
    uncertainty study and no VP layout check (they perturb and propagate coupled
    substructures only).

    Parameters
    ----------
    built : sequence of Module or MeasuredSubstructure
        One per ``config.substructures`` entry, in order.
    """
    removed = [i for i, s in enumerate(config.substructures) if s.remove]
    if not removed:
        return
    if len(removed) == len(config.substructures):
        problems.add(
            "substructures",
            "every substructure has remove = true; keep the one "
            "they are removed from (remove = false, the default)",
        )
    interfaces = config.coupling.interfaces
    subtracted_dofs = {d for i in removed for d in built[i].dofs}
    for i in removed:
        where, dofs = f"substructures[{i}]", set(built[i].dofs)
        if not any(dofs & set(pair) for pair in interfaces):
            problems.add(
                f"{where}.remove",
                "no pair of coupling.interfaces names a DoF of "
                f"{config.substructures[i].name!r}; pair the assembly's DoF with "
                f'its DoF, e.g. ["<assembly DoF>", {built[i].dofs[0]!r}]',
            )
        for k, (first, second) in enumerate(interfaces):
            if first in dofs and second not in subtracted_dofs:
                problems.add(
                    f"coupling.interfaces[{k}]",
                    f"{first!r} is a DoF of removed "
                    f"{where}; name the assembly's DoF first: "
                    f"[{second!r}, {first!r}] (the result keeps the first label)",
                )
        for k, bushing in enumerate(config.coupling.compliance):
            if dofs & set(bushing.pair):
                problems.add(
                    f"coupling.compliance[{k}].pair",
                    f"{list(bushing.pair)} joins "
                    f"removed {where}; a bushing is added, not subtracted: model "
                    "it inside the removed substructure, or remove the table",
                )
    for j, s in enumerate(config.substructures):
        if s.uncertainty is not None:
            problems.add(
                f"substructures[{j}].uncertainty",
                "a study that removes "
                f"substructures[{removed[0]}] propagates no uncertainty; leave it "
                "out (pipeline.uncertainty.propagate.decouple_measured propagates "
                "through decoupling)",
            )
    if config.noise is not None:
        problems.add(
            "noise",
            f"a study that removes substructures[{removed[0]}] has no noise "
            "study (its Monte Carlo draws perturb coupled substructures); remove "
            "the [noise] section",
        )
    for j, s in enumerate(config.substructures):
        if s.vpt is not None and s.vpt.layout_check is not None:
            problems.add(
                f"substructures[{j}].vpt.layout_check",
                "a study that removes "
                f"substructures[{removed[0]}] has no layout check (its trials "
                "couple, they do not decouple); remove layout_check",
            )


def subtracted(model: Module, where: str, problems: Problems) -> LumpedModel | MatrixModel | None:
    """A removed analytic substructure as it enters the assembled truth: -M, -C, -K.

    A modal substructure (modal coordinates) is refused, with ``where`` in the message.
    """
    if isinstance(model, ModalModel):
        problems.add(
            "reference.model",
            "'assembled' cannot subtract the modal "
            f"{where}; give reference.file (e.g. the remaining part's FRF)",
        )
        return None
    if isinstance(model, MatrixModel):
        return model.negated()
    return LumpedModel(
        model.dofs,
        -model.mass,
        -model.damping,
        -model.stiffness,
        name=model.name,
        structural=None if model.structural is None else -model.structural,
    )

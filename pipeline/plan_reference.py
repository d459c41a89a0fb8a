"""The ``[reference]`` section checked against the study, into its reference assembly.

Part of :func:`pipeline.plan.check_study`: the section's keys (one source, and keys
of that source only), the analytic reference (the half-car, or the primal assembly
of the analytic substructures, with the reference methods that can solve it) and
the measured one (read, resampled, through virtual points if it is measured through
them, on the coupled result's DoFs).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from pipeline.config import FileSource, ReferenceSection
from pipeline.coupling import Bushing
from pipeline.decoupling import subtracted
from pipeline.measured import (
    MeasuredSubstructure,
    measured,
    on_common_dofs,
    read_source,
    source_key,
)
from pipeline.models.assembled import AssembledModel, assemble
from pipeline.models.half_car import MODULES, WHOLE_CAR, HalfCarParameters
from pipeline.models.matrices import DENSE_MAX_DOFS, MatrixModel
from pipeline.models.modal import ModalModel
from pipeline.modules import given_keys, source_kind
from pipeline.problems import Problems
from pipeline.vpt import PointConsistency
from pipeline.vpt.substructure import to_virtual_points

if TYPE_CHECKING:
    from pipeline.config import StudyConfig
    from pipeline.modules import Module
    from pipeline.sources import Source


#: Largest assembly (coordinates) the determinant reference is computed for (n^5 per line).
DETERMINANT_MAX_DOFS = 12
#: Key of a measured reference's virtual points in :attr:`pipeline.plan.Plan.virtual_points`.
REFERENCE_VPS = "[reference]"


def reference_problems(section: ReferenceSection) -> Problems:
    """The problems of ``[reference]``'s keys: one source, and keys of that source only."""
    problems = Problems()
    sources = [key for key in ("model", "file", "files", "time") if getattr(section, key)]
    if len(sources) != 1:
        problems.add(
            "reference",
            "give exactly one of model, file, files and time, got "
            f"{sources or 'none'} (or leave [reference] out: then nothing "
            "validates the coupled results)",
        )
        return problems
    file_keys = {f.name for f in dataclasses.fields(FileSource)} | {"common_dofs"}
    if section.model is not None:
        for key in sorted(file_keys - {"file", "files"}):
            if getattr(section, key) != getattr(ReferenceSection(), key):
                problems.add(
                    f"reference.{key}",
                    "applies to a measured reference "
                    "(reference.file), not to reference.model; remove it",
                )
    else:
        for key in ("methods", "modal_modes", "evaluation"):
            if getattr(section, key) != getattr(ReferenceSection(), key):
                problems.add(
                    f"reference.{key}",
                    "applies to reference.model (an analytic "
                    "reference), not to a measured file; remove it",
                )
    return problems


def _assembled(
    config: StudyConfig,
    built: list[Source],
    parameters: HalfCarParameters | None,
    dofs: tuple[str, ...],
    problems: Problems,
) -> AssembledModel | None:
    """The primal assembly of the analytic substructures, removed ones subtracted, on
    the coupled result's ``dofs``."""
    section = config.reference
    assert section is not None  # built for a [reference] section
    files = [
        f"substructures[{i}] ({s.name!r})"
        for i, s in enumerate(config.substructures)
        if source_kind(s) in ("file", "semm")
    ]
    if files:
        problems.add(
            "reference.model",
            "'assembled' needs every substructure analytic, but "
            f"{', '.join(files)} come(s) from files (or mix in a measurement); give "
            "reference.file (a measured "
            "assembly) or leave [reference] out",
        )
        return None
    residual = [
        f"substructures[{i}]"
        for i, m in enumerate(built)
        if isinstance(m, ModalModel) and m.has_residuals
    ]
    if residual:
        problems.add(
            "reference.model",
            f"{', '.join(residual)} have residual terms, which have "
            "no exact assembly; remove them or leave [reference] out",
        )
        return None
    modal = [f"substructures[{i}]" for i, m in enumerate(built) if isinstance(m, ModalModel)]
    large = [
        f"substructures[{i}]"
        for i, m in enumerate(built)
        if isinstance(m, MatrixModel) and m.n_dof > DENSE_MAX_DOFS
    ]
    if modal and large:
        problems.add(
            "reference.model",
            f"'assembled' of modal models ({', '.join(modal)}) and matrix "
            f"models over {DENSE_MAX_DOFS} DoFs ({', '.join(large)}) is not supported: the "
            "sparse assembly needs physical matrices; give reference.file (a measured "
            "assembly) or leave [reference] out",
        )
        return None
    flexible = {b.pair: Bushing(b.stiffness, b.damping, b.mass) for b in config.coupling.compliance}
    analytic = cast("list[Module]", built)  # no substructure comes from files
    signed = [
        subtracted(m, f"substructures[{i}]", problems) if s.remove else m
        for i, (s, m) in enumerate(zip(config.substructures, analytic))
    ]
    if None in signed:
        return None
    whole = assemble(
        cast("list[Module]", signed),
        config.coupling.interfaces,
        flexible,
        dofs=dofs,
        evaluation=section.evaluation,
    )
    if whole.sparse or whole.dofs == dofs:
        return whole
    rows = [whole.dofs.index(d) for d in dofs]
    output = np.eye(len(whole.dofs))[rows] if whole.output is None else whole.output[rows]
    return AssembledModel(whole.model, dofs, output)


def refusals(truth: AssembledModel, removes: bool) -> dict[str, str]:
    """Why each reference method cannot solve ``truth``, by method name."""
    if isinstance(truth.model, MatrixModel):  # truth.sparse
        reason = (
            f"needs dense matrices, and the assembly is sparse ({truth.model.n_dof} DoFs, "
            f"a matrix model over {DENSE_MAX_DOFS})"
        )
        return dict.fromkeys(("determinant", "modal-complex", "modal-real"), reason)
    refused = {}
    n = len(truth.model.dofs)
    if n > DETERMINANT_MAX_DOFS:
        refused["determinant"] = (
            f"costs n^5 per line; the assembly has {n} coordinates (limit {DETERMINANT_MAX_DOFS})"
        )
    if removes:
        modal = (
            "needs a positive-definite mass matrix, and a removed substructure enters the "
            "assembly with -M"
        )
    elif truth.model.structural is not None:
        modal = "assumes viscous damping, and a substructure has a loss_factor"
    else:
        return refused
    return {**refused, "modal-complex": modal, "modal-real": modal}


def _check_methods(
    section: ReferenceSection, truth: AssembledModel, removes: bool, problems: Problems
) -> None:
    if "methods" in given_keys(section):
        refused = refusals(truth, removes)
        for m in section.methods:
            if m in refused:
                problems.add(
                    "reference.methods", f"{m} {refused[m]}; remove it (direct always applies)"
                )
    n = len(truth.model.dofs)
    if not 0 <= section.modal_modes <= n:
        problems.add("reference.modal_modes", f"must be 0 (all) .. {n}, got {section.modal_modes}")


def measured_reference(
    config: StudyConfig,
    frequency: np.ndarray,
    problems: Problems,
    virtual_points: dict[str, tuple[PointConsistency, ...]],
) -> MeasuredSubstructure | None:
    """The measured reference (its VP consistency, if it is measured through virtual
    points, into ``virtual_points[REFERENCE_VPS]``)."""
    section = config.reference
    assert section is not None  # check_study plans a reference only when one is given
    found = read_source(section, config, "reference", problems)
    if found is None or not frequency.size:
        return None
    reference = measured(
        "measured",
        *found,
        frequency,
        section.resample,
        f"reference.{source_key(section)}",
        problems,
    )
    if reference is not None and section.vpt is not None:
        reference, virtual_points[REFERENCE_VPS] = to_virtual_points(
            reference, section.vpt, config, "reference.vpt", problems
        ) or (None, ())
    return reference


def _whole_car(
    config: StudyConfig,
    built: list[Source],
    parameters: HalfCarParameters | None,
    dofs: tuple[str, ...],
    problems: Problems,
) -> AssembledModel | None:
    """The paper's whole car from the study's parameter set, without the dummy mass."""
    if parameters is None:  # a problem of study.parameters, reported there
        return None
    car = MODULES[WHOLE_CAR](parameters.with_dummy_mass(0.0))
    return AssembledModel(car, car.dofs)


@dataclass(frozen=True)
class ReferenceModel:
    """An analytic ``[reference] model``: how it is built and what it is.

    Attributes
    ----------
    build : callable
        ``build(config, built, parameters, dofs, problems) -> AssembledModel or None``.
    own_dofs : bool
        The coupled results are compared on its DoFs, which it defines (the whole car's),
        instead of on the coupled result's.
    bushings : bool
        Its exact curve includes the study's bushings (as elements).
    removal : str or None
        Why it cannot validate a study that removes a substructure (None: it subtracts
        the removed ones); ``{removed}`` names the first.
    """

    build: Callable[..., AssembledModel | None]
    own_dofs: bool
    bushings: bool
    removal: str | None = None


#: Every analytic ``[reference] model`` (:data:`pipeline.choices.REFERENCE_MODELS`).
REFERENCE_MODELS: dict[str, ReferenceModel] = {
    WHOLE_CAR: ReferenceModel(
        _whole_car,
        own_dofs=True,
        bushings=False,
        removal="is the whole car, and the study removes {removed} from it; give "
        "reference.file (what remains, measured or modelled)",
    ),
    "assembled": ReferenceModel(_assembled, own_dofs=False, bushings=True),
}


def exact_has_bushings(section: ReferenceSection | None) -> bool:
    """Whether the study's exact curve includes its bushings: the noise-free coupling (no
    analytic reference) or an analytic reference that has them as elements."""
    if section is None or section.model is None:
        return True
    return REFERENCE_MODELS[section.model].bushings


def analytic_reference(
    config: StudyConfig,
    built: list[Source],
    parameters: HalfCarParameters | None,
    dofs: tuple[str, ...],
    problems: Problems,
) -> AssembledModel | None:
    """The analytic reference the section names (:data:`REFERENCE_MODELS`), its methods
    checked."""
    section = config.reference
    assert section is not None and section.model is not None  # an analytic reference
    model = REFERENCE_MODELS[section.model]
    removed = [i for i, s in enumerate(config.substructures) if s.remove]
    if removed and model.removal is not None:
        problems.add(
            "reference.model",
            f"{section.model!r} " + model.removal.format(removed=f"substructures[{removed[0]}]"),
        )
        return None
    truth = model.build(config, built, parameters, dofs, problems)
    if truth is not None:
        _check_methods(section, truth, bool(removed), problems)
    return truth


def reference_on_dofs(
    reference: MeasuredSubstructure,
    section: ReferenceSection,
    dofs: tuple[str, ...],
    problems: Problems,
) -> MeasuredSubstructure | None:
    """The measured reference on the coupled result's ``dofs``: as it is when they hold
    its DoFs, else on the common ones (``common_dofs = true``) or a problem."""
    unknown = sorted(set(reference.dofs) - set(dofs))
    if unknown and section.common_dofs:
        return on_common_dofs(reference, dofs, problems)
    if unknown:
        problems.add(
            "reference.rename",
            f"the measured assembly's DoFs {unknown} are "
            f"not DoFs of the coupled result {list(dofs)}; map them with "
            "reference.rename, or compare on the common DoFs with "
            "reference.common_dofs = true",
        )
    return reference

"""The model types of a ``[[substructures]]`` entry: each one's keys, as one dataclass.

An entry names its type with ``model = "..."``; the entry's other keys (besides the
ones every substructure has, :class:`pipeline.config_sources.Substructure`) are parsed
as that type's dataclass in :data:`MODEL_TYPES` and kept as the entry's ``options``.
So a key of one type given to another is refused when the file is read, with the
types that use it.  The module each type builds is :data:`pipeline.modules.BUILDERS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from pipeline import choices
from pipeline.config_parse import documented

if TYPE_CHECKING:  # Literal[<a tuple>] for the parser at run time, str to mypy
    SemmVariant = str
    SemmTruncation = str
    MatrixEvaluation = str
    MatrixResponses = str
else:
    SemmVariant = Literal[choices.SEMM_VARIANTS]
    SemmTruncation = Literal[choices.SEMM_TRUNCATIONS]
    MatrixEvaluation = Literal[("auto", *choices.MATRIX_EVALUATIONS)]
    MatrixResponses = Literal[choices.MATRIX_RESPONSES]


@dataclass(frozen=True)
class HalfCarOptions:
    """A half-car module (``model = "half-car-body"``, ...): no keys of its own, its values
    come from the study's parameter set (``[study] parameters``)."""


@dataclass(frozen=True)
class RigidBar:
    """``rigid_bars``: a rigid bar in heave and pitch described by two end DoFs."""

    front: str = documented("DoF of the front point")
    rear: str = documented("DoF of the rear point")
    mass: float = documented("mass in kg")
    inertia: float = documented("pitch inertia about the centre of gravity, kg m^2")
    length_front: float = documented("distance front point -> centre of gravity, m")
    length_rear: float = documented("distance centre of gravity -> rear point, m")


@dataclass(frozen=True)
class TorsionalSpring:
    """``torsional_springs``: a spring on the pitch ``(u_front - u_rear) / length``."""

    front: str = documented("DoF of the front point")
    rear: str = documented("DoF of the rear point")
    stiffness: float = documented("N m/rad")
    length: float = documented("distance between the two points, m")


@dataclass(frozen=True)
class Damping:
    """Damping added to a physical model's matrices."""

    rayleigh: tuple[float, float] | None = documented(
        "proportional damping [alpha, beta], C += alpha M + beta K", None
    )
    loss_factor: float = documented("structural damping, K (1 + j eta)", 0.0)


@dataclass(frozen=True)
class LumpedOptions(Damping):
    """``model = "lumped"``: masses, springs, dampers, rigid bars and torsional springs."""

    masses: dict[str, float] = documented("point masses by DoF, kg", {})
    springs: tuple[tuple[str, str, float], ...] = documented("[dof_a, dof_b or 'ground', N/m]", ())
    dampers: tuple[tuple[str, str, float], ...] = documented(
        "[dof_a, dof_b or 'ground', N s/m]", ()
    )
    rigid_bars: tuple[RigidBar, ...] = documented("rigid bars in heave and pitch", ())
    torsional_springs: tuple[TorsionalSpring, ...] = documented("torsional springs", ())


@dataclass(frozen=True)
class MatrixOptions(Damping):
    """``model = "matrices"``: mass, damping and stiffness matrices (an FE model)."""

    matrices: str | dict[str, str] | None = documented(
        "an .npz file with arrays M, K (C, D, dofs optional; dense or CSR parts), an "
        "Ansys .full file (the ansys extra), or a table {M = 'M.mtx', K = 'K.mtx', C = "
        "'C.mtx'} of Matrix Market, scipy sparse .npz or .npy files; kept sparse",
        None,
    )
    dofs: tuple[str, ...] = documented(
        "DoF label of each matrix row (required for .mtx; an .npz may hold them as 'dofs')", ()
    )
    dofs_file: str | None = documented(
        "DoF table, one row per matrix row: CSV with columns node, direction, or "
        "one label per line (instead of dofs)",
        None,
    )
    evaluation: MatrixEvaluation = documented(
        "how the FRF is evaluated: direct (sparse solve per line), modal (lowest "
        "modes + static residual), craig-bampton (needed DoFs + fixed-interface modes); "
        "auto: modal when modes or modes_below_hz is given or above 20,000 DoFs, else direct",
        "auto",
    )
    modes: int = documented(
        "modes kept by the modal path (craig-bampton: fixed-interface modes); 0 = the exact "
        "direct path",
        0,
    )
    modes_below_hz: float | None = documented(
        "keep every mode below this frequency, Hz (modal, craig-bampton)", None
    )
    residual: bool = documented(
        "modal path: add the static residual flexibility of the truncated modes", True
    )
    responses: MatrixResponses | tuple[str, ...] = documented(
        "DoFs the FRF is produced on: needed (interfaces, report components, the "
        "measured reference's DoFs), all, or a list of DoFs (added to the needed ones); auto: "
        "all up to 100 DoFs, else needed",
        "auto",
    )


@dataclass(frozen=True)
class ModalOptions:
    """``model = "modal"``: natural frequencies, damping ratios and mode shapes."""

    frequencies_hz: tuple[float, ...] = documented("undamped natural frequency per mode, Hz", ())
    damping_ratios: tuple[float, ...] = documented("viscous damping ratio per mode", ())
    shapes: dict[str, tuple[float, ...]] = documented(
        "mass-normalised mode shapes, {dof = [one value per mode]}", {}
    )
    modes_file: str | None = documented(
        "CSV with columns frequency_hz, damping_ratio and one per DoF, one row per "
        "mode (instead of frequencies_hz, damping_ratios, shapes)",
        None,
    )
    residual_flexibility: tuple[tuple[float, ...], ...] = documented(
        "upper residual R_f, m/N, added as R_f (n_dof x n_dof, DoFs in shapes order)", ()
    )
    residual_inertia: tuple[tuple[float, ...], ...] = documented(
        "lower residual R_i, 1/kg, added as -R_i / omega^2", ()
    )


@dataclass(frozen=True)
class SemmOptions:
    """``semm = {...}`` of a ``model = "semm"`` substructure (:func:`pipeline.semm.semm`)."""

    variant: SemmVariant = documented(
        "basic, extended or fully-extended (Klaassen et al. 2018)", "fully-extended"
    )
    extra: tuple[str, ...] = documented(
        "extended: numerical DoFs added to the removed model's interface", ()
    )
    truncation: SemmTruncation = documented(
        "pseudo-inverses: auto (per line from the measurement's uncertainty), none, rank "
        "(a fixed rank) or tikhonov (a fixed alpha)",
        "auto",
    )
    rank: int | None = documented("truncation = rank: singular values kept", None)
    alpha: float | None = documented(
        "truncation = tikhonov: alpha relative to the line's largest singular value", None
    )
    averages: int | None = documented(
        "Welch averages of the measurement, for its uncertainty from its coherence (default: "
        "the estimate's, for time data)",
        None,
    )
    threshold: float | None = documented(
        "channel consistency: misfit ratio to the median channel's above which a channel is "
        "flagged (default: pipeline.semm's)",
        None,
    )


@dataclass(frozen=True)
class SemmModelOptions:
    """``model = "semm"``: a numerical model mixed with a measurement (SEMM)."""

    numerical: dict[str, Any] | None = documented(
        "the numerical model, a module table {model = 'lumped' | 'matrices' | 'modal', "
        "with that module's keys}",
        None,
    )
    experimental: dict[str, Any] | None = documented(
        "the measurement at some of the numerical DoFs, a source table {file = ..., or "
        "files, or time; read, kind, units, resample, rename, vpt}",
        None,
    )
    semm: SemmOptions = documented("variant, truncation, consistency", SemmOptions())


#: Each model type (``model = "..."``) and the dataclass of its keys; its module is
#: built by :data:`pipeline.modules.BUILDERS` under the same name.
MODEL_TYPES: dict[str, type] = {
    **dict.fromkeys(choices.HALF_CAR_MODULES, HalfCarOptions),
    "lumped": LumpedOptions,
    "matrices": MatrixOptions,
    "modal": ModalOptions,
    "semm": SemmModelOptions,
}


def model_types() -> Mapping[str, type]:
    """:data:`MODEL_TYPES` as it is now (for the parser, which looks names up when it runs)."""
    return MODEL_TYPES


def model_type_names() -> tuple[str, ...]:
    """The names allowed in a substructure's ``model``."""
    return tuple(MODEL_TYPES)

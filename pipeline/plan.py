"""Validate a parsed study config against what it names, into a :class:`Plan`.

The second half of the config layer (:mod:`pipeline.config` checks the schema):
the parameter set, each substructure's module or files, DoF labels, interfaces,
the frequency axis, the reference, the report components, the noise and compute
sections.  :func:`prepare` raises one :class:`ConfigError` listing every problem,
each with its key path, before anything is computed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from pipeline import registry
from pipeline.analyses import ANALYSES, Setting, plan_analyses
from pipeline.compute import check_compute
from pipeline.config import FrequencySection, MatrixOptions
from pipeline.coupling import Bushing
from pipeline.coupling.regularise import option_problems
from pipeline.decoupling import check_removal, removed_names
from pipeline.errors import ConfigError
from pipeline.measured import MeasuredSubstructure
from pipeline.models.assembled import AssembledModel, retained_labels
from pipeline.models.half_car import DUMMY_MASS_DOFS, HalfCarParameters
from pipeline.models.matrices import MatrixModel
from pipeline.models.memory import memory_problem
from pipeline.modules import given_keys, module_files
from pipeline.noise.checks import check_noise
from pipeline.plan_reference import (
    REFERENCE_MODELS,
    analytic_reference,
    exact_has_bushings,
    measured_reference,
    reference_on_dofs,
    reference_problems,
    refusals,
)
from pipeline.problems import Problems
from pipeline.sources import Source, study_parameters, study_sources
from pipeline.uncertainty.setup import UncertaintyPlan, plan_uncertainty
from pipeline.vpt import PointConsistency

if TYPE_CHECKING:
    from pipeline.config import StudyConfig

#: ``responses = "auto"``: the largest matrix model whose FRF is on every DoF.
AUTO_ALL_MAX_DOFS = 100


@dataclass(frozen=True)
class Plan:
    """A validated study, ready to run.

    Attributes
    ----------
    frequency : ndarray, shape (n_freq,)
        The study's axis, Hz.
    dofs : tuple of str
        DoFs of the coupled results (the second label of each rigid pair merged away).
    components : tuple of (str, str)
        (output, input) pairs the report plots.
    truth : AssembledModel or None
        The analytic reference assembly (``[reference] model``).
    measured : MeasuredSubstructure or None
        The measured reference assembly (``[reference] file``).
    uncertainty : UncertaintyPlan or None
        The substructures' sources of uncertainty and ``[uncertainty]``, when any
        substructure has one.
    virtual_points : mapping of str to tuple of PointConsistency
        Consistency of each VP, by the name of the substructure measured through
        them (``vpt``), the measured reference's under
        :data:`pipeline.plan_reference.REFERENCE_VPS`.
    analyses : mapping of str to object
        The inputs of each optional analysis (``[tpa]``, ``[[joints]]``), read and
        checked, by its section's key (:mod:`pipeline.analyses`).
    """

    config: StudyConfig
    frequency: np.ndarray
    substructures: tuple[Source, ...]
    dofs: tuple[str, ...]
    components: tuple[tuple[str, str], ...]
    truth: AssembledModel | None = None
    measured: MeasuredSubstructure | None = None
    parameters: HalfCarParameters | None = None
    parameter_file: Path | None = None
    dummy_mass_dofs: tuple[str, ...] = ()
    input_files: tuple[Path, ...] = ()
    uncertainty: UncertaintyPlan | None = None
    virtual_points: Mapping[str, tuple[PointConsistency, ...]] = dataclasses.field(
        default_factory=dict
    )
    analyses: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def removed(self) -> tuple[str, ...]:
        """Names of the substructures decoupled (``remove = true``): their receptance
        enters the coupling negated (:mod:`pipeline.decoupling`)."""
        return removed_names(self.config)

    @property
    def reference(self) -> str | None:
        """What errors are measured against: ``"direct"``, ``"measured"`` or None."""
        return (
            "direct"
            if self.truth is not None
            else ("measured" if self.measured is not None else None)
        )

    @property
    def sides(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Outputs and inputs of the coupled results (see :func:`coupled_sides`)."""
        return coupled_sides(self.dofs, self.substructures)

    @property
    def bushings(self) -> dict[tuple[str, str], Bushing]:
        """The flexible interface pairs of ``[[coupling.compliance]]``."""
        return {
            b.pair: Bushing(b.stiffness, b.damping, b.mass) for b in self.config.coupling.compliance
        }


def _check_labels(config: StudyConfig, built: list[Source], problems: Problems) -> None:
    owner: dict[str, str] = {}
    for model in built:
        for dof in model.dofs:
            if dof in owner:
                vp = (
                    "vpt.node_offset (VP labels) or "
                    if any(
                        s.vpt is not None
                        for s in config.substructures
                        if s.name in (owner[dof], model.name)
                    )
                    else ""
                )
                problems.add(
                    "substructures",
                    f"DoF {dof!r} is in both {owner[dof]!r} and "
                    f"{model.name!r}; labels must be disjoint: give one "
                    f"{vp}a rename ([substructures] rename)",
                )
            owner.setdefault(dof, model.name)
    for i, pair in enumerate(config.coupling.interfaces):
        for dof in pair:
            if dof not in owner:
                problems.add(
                    f"coupling.interfaces[{i}]",
                    f"unknown DoF {dof!r}; substructure DoFs are {sorted(owner)}",
                )
    pairs = set(config.coupling.interfaces)
    for i, bushing in enumerate(config.coupling.compliance):
        if bushing.pair not in pairs:
            problems.add(
                f"coupling.compliance[{i}].pair",
                f"{list(bushing.pair)} is not one of coupling.interfaces",
            )


def _check_regularisation(config: StudyConfig, problems: Problems) -> None:
    """``coupling.regularisation``: LM-FBS only, and options the interface solve accepts."""
    options = config.coupling.regularisation
    if options is None:
        return
    for method in config.coupling.methods:
        refused = registry.refusal(method, len(config.substructures), regularisation=True)
        if refused:
            problems.add("coupling.regularisation", str(refused))
    k = len(config.coupling.interfaces)
    found = option_problems(
        options.method, options.rank, options.threshold, options.alpha, options.weights, k, k
    )
    if found:
        problems.add("coupling.regularisation", f"solve_interface: {'; '.join(found)}")


def _kept(config: StudyConfig) -> dict[str, str]:
    """The label each DoF of a rigid interface pair takes in the coupled result."""
    flexible = {b.pair for b in config.coupling.compliance}
    return retained_labels([p for p in config.coupling.interfaces if p not in flexible])


def coupled_dofs(config: StudyConfig, built: list[Source]) -> tuple[str, ...]:
    """The DoFs of the coupled results: every DoF but the second of each rigid pair and
    those of the removed substructures (``built``: one per config entry, in order)."""
    kept = _kept(config)
    return tuple(
        dict.fromkeys(
            kept.get(d, d)
            for s, model in zip(config.substructures, built)
            if not s.remove
            for d in model.dofs
        )
    )


def coupled_sides(
    dofs: tuple[str, ...], built: Sequence[Source]
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Outputs and inputs of the coupled results, in the order of ``dofs``.

    Every DoF is on both sides but those the substructures have on one side only:
    a channel without an impact at its label (or the reverse), e.g. a pass-through
    sensor of a substructure measured through virtual points.
    """
    frfs = [s.receptance for s in built if isinstance(s, MeasuredSubstructure)]
    square = {d for s in built if not isinstance(s, MeasuredSubstructure) for d in s.dofs}
    outputs = square | {d for frf in frfs for d in frf.outputs}
    inputs = square | {d for frf in frfs for d in frf.inputs}
    return (
        tuple(d for d in dofs if d in outputs or d not in inputs),
        tuple(d for d in dofs if d in inputs or d not in outputs),
    )


def _direction(label: str) -> str:
    """The direction of a ``"node:dir"`` label (the label itself otherwise)."""
    return label.split(":")[-1]


def default_components(
    config: StudyConfig, built: list[Source], dofs: tuple[str, ...]
) -> tuple[tuple[str, str], ...]:
    """The driving point of each interface, then one transfer path per substructure pair.

    A transfer path goes from the first DoF of one substructure that is not on an
    interface, preferring one along a direction of its interface DoFs (an FE plate
    coupled in +Z: a +Z DoF, not an in-plane one), else its first DoF, to that of
    the other; removed substructures have none.
    """
    kept = _kept(config)
    on_interface = {d for pair in config.coupling.interfaces for d in pair}
    driving = [(kept.get(a, a),) * 2 for a, _ in config.coupling.interfaces]
    own = []
    for model in (m for s, m in zip(config.substructures, built) if not s.remove):
        labels = [kept.get(d, d) for d in model.dofs]
        directions = {_direction(d) for d in model.dofs if d in on_interface}
        inner = [kept.get(d, d) for d in model.dofs if d not in on_interface]
        aligned = [d for d in inner if _direction(d) in directions]
        own.append((aligned or inner or labels)[0])
    transfer = [(a, b) for a, b in combinations(own, 2)]
    return tuple(c for c in dict.fromkeys(driving + transfer) if set(c) <= set(dofs))


def reference_methods(plan: Plan) -> tuple[str, ...]:
    """The reference methods a study runs: ``[reference] methods`` as given, else those
    of the default list that can solve its assembly."""
    section = plan.config.reference
    assert section is not None and plan.truth is not None  # only for an analytic reference
    if "methods" in given_keys(section):
        return section.methods
    refused = refusals(plan.truth, bool(plan.removed))
    return tuple(m for m in section.methods if m not in refused)


def _responses(
    config: StudyConfig,
    built: list[Source],
    components: tuple[tuple[str, str], ...],
    reference: Sequence[str],
    problems: Problems,
) -> list[Source]:
    """Each matrix model on the DoFs the study needs: its interface DoFs, the report
    components, the measured reference's DoFs and its ``responses`` list."""
    kept = _kept(config)
    needed = {d for pair in config.coupling.interfaces for d in pair} | set(reference)
    reported = {d for pair in components for d in pair}
    restricted = []
    for i, (s, model) in enumerate(zip(config.substructures, built)):
        responses = s.options.responses if isinstance(s.options, MatrixOptions) else "auto"
        listed = responses if isinstance(responses, tuple) else ()
        unknown = sorted(set(listed) - set(getattr(model, "labels", ())))
        if unknown:
            problems.add(
                f"substructures[{i}].responses",
                f"unknown DoF {unknown[:10]}; give DoFs of the matrix model (after its rename)",
            )
        if (
            not isinstance(model, MatrixModel)
            or unknown
            or responses == "all"
            or (responses == "auto" and model.n_dof <= AUTO_ALL_MAX_DOFS)
        ):
            restricted.append(model)
            continue
        wanted = tuple(
            d for d in model.labels if d in needed or d in listed or kept.get(d, d) in reported
        )
        if not wanted:
            problems.add(
                f"substructures[{i}].responses",
                "the study needs none of "
                f"{model.name!r}'s DoFs (no interface or component); list some",
            )
        restricted.append(model.restricted(wanted))
    return restricted


def _check_components(
    components: tuple[tuple[str, str], ...],
    sides: tuple[tuple[str, ...], tuple[str, ...]],
    explicit: bool,
    problems: Problems,
) -> None:
    if not components:
        problems.add("report.components", "none could be chosen; give (output, input) pairs")
    for i, pair in enumerate(components if explicit else ()):
        for dof, side, labels in zip(pair, ("output", "input"), sides):
            if dof not in labels:
                problems.add(
                    f"report.components[{i}]",
                    f"unknown {side} DoF {dof!r}; the coupled result's {side}s are {list(labels)}",
                )


def check_study(config: StudyConfig, problems: Problems) -> Plan | None:
    """The plan of a parsed config, appending every problem found to ``problems``.

    Returns None when the plan cannot be built (the problems say why).
    """
    with problems.scoped() as found:
        plan = _plan(config, found)
    return None if found else plan


def _plan(config: StudyConfig, problems: Problems) -> Plan | None:
    parameters, parameters_path = study_parameters(config, problems)
    built, frequency, virtual_points = study_sources(config, parameters, problems)
    if len(built) != len(config.substructures):
        return None
    _check_labels(config, built, problems)
    _check_regularisation(config, problems)
    check_removal(config, built, problems)
    dofs = coupled_dofs(config, built)
    section, truth, reference = config.reference, None, None
    key_problems = reference_problems(section) if section is not None else []
    problems += key_problems
    keys_ok = section is not None and not key_problems
    if keys_ok and section is not None and section.model is None:
        reference = measured_reference(config, frequency, problems, virtual_points)
    built = _responses(
        config,
        built,
        config.report.components or default_components(config, built, dofs),
        reference.dofs if reference is not None else (),
        problems,
    )
    dofs = coupled_dofs(config, built)
    if keys_ok and section is not None and section.model is not None:
        truth = analytic_reference(config, built, parameters, dofs, problems)
    if truth is not None and section is not None and section.model is not None:
        if REFERENCE_MODELS[section.model].own_dofs:  # the whole car defines its DoFs
            dofs = truth.dofs
    if reference is not None:
        assert section is not None  # a measured reference is a [reference] section's
        reference = reference_on_dofs(reference, section, dofs, problems)
    sized = [(f"substructures[{i}]", m) for i, m in enumerate(built) if isinstance(m, MatrixModel)]
    # A sparse assembly's model is a MatrixModel.
    sized += (
        [("reference", cast(MatrixModel, truth.model))]
        if truth is not None and truth.sparse
        else []
    )
    problems += [
        problem
        for where, model in sized
        if (problem := memory_problem(model, frequency.size, where))
    ]
    components = config.report.components or default_components(config, built, dofs)
    _check_components(
        components, coupled_sides(dofs, built), bool(config.report.components), problems
    )
    m_d = parameters.m_d if parameters is not None else 0.0
    if frequency.size:
        problems += check_noise(
            config.noise,
            substructures=[s.name for s in config.substructures],
            dofs=dofs,
            axis=FrequencySection(float(frequency[0]), float(frequency[-1]), frequency.size),
            components=components,
            dummy_mass=m_d,
            bushings=bool(config.coupling.compliance),
            exact_has_bushings=exact_has_bushings(config.reference),
        )
    problems += check_compute(config.compute)
    dummy = tuple(
        s.rename.get(dof, dof)
        for s in config.substructures
        if not s.remove and s.model is not None  # a file source (no model): no dummy mass
        for dof in DUMMY_MASS_DOFS.get(s.model, ())
    )  # a removed one takes its m_d
    removes_dummy = bool(dummy) and m_d > 0 and config.coupling.remove_dummy_mass
    uncertainty = (
        plan_uncertainty(config, built, frequency, dofs, tuple(components), removes_dummy, problems)
        if frequency.size
        else None
    )
    labels = tuple(d for m in built for d in m.dofs)
    analyses = (
        plan_analyses(Setting(config, frequency, dofs, labels), problems) if frequency.size else {}
    )
    if problems:  # a list of its own (check_study's scope)
        return None
    files = tuple(
        path
        for m in (*built, reference)
        if isinstance(m, MeasuredSubstructure)
        for path in m.sources
    )
    files += tuple(p for key, inputs in analyses.items() for p in ANALYSES[key].sources(inputs))
    files += tuple(
        config.resolve(name)
        for s in config.substructures
        if s.uncertainty is not None
        for name in s.uncertainty.files
    )
    files += tuple(path for s in config.substructures for path in module_files(s, config))
    return Plan(
        config,
        frequency,
        tuple(built),
        dofs,
        tuple(components),
        truth,
        reference,
        parameters,
        parameters_path,
        dummy,
        files,
        uncertainty,
        virtual_points,
        analyses,
    )


def prepare(config: StudyConfig) -> Plan:
    """Validate a parsed config against the models and files it names.

    Raises
    ------
    ConfigError
        Listing every problem: parameter set, modules, files, DoF labels,
        interfaces, axis, reference, components, noise, uncertainty.
    """
    problems = Problems()
    plan = check_study(config, problems)
    if problems or plan is None:
        raise ConfigError(problems.text(f"{config.source}: invalid study:"), problems)
    return plan

"""Checks of the ``[noise]`` config section against the study it runs on.

Every problem is collected with its key path; the coupling methods' limits come
from :func:`pipeline.registry.refusal`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.signal

from pipeline import registry
from pipeline.config import FrequencySection, NoiseCase, NoiseSection, TestRigSection
from pipeline.noise.models import MODEL_CLASSES
from pipeline.noise.variants import check_variants
from pipeline.problems import Problems


def _check_case(
    case: NoiseCase, path: str, substructures: Sequence[str], problems: Problems
) -> None:
    if not case.models:
        problems.add(f"{path}.models", f"give at least one of {list(MODEL_CLASSES)}")
    if not case.levels:
        problems.add(f"{path}.levels", "give at least one level, e.g. [0.01]")
    for i, level in enumerate(case.levels):
        if not 0 < level < np.inf:
            problems.add(
                f"{path}.levels[{i}]", f"must be a positive number (0.01 = 1 %), got {level}"
            )
    if case.trials and case.trials < 2:
        problems.add(
            f"{path}.trials", f"need >= 2 trials (or 0 for noise.trials), got {case.trials}"
        )
    if case.placement == "substructures" and not case.substructures:
        problems.add(
            f"{path}.substructures",
            "placement = 'substructures' needs the names "
            f"of the noisy substructures, from {list(substructures)}",
        )
    if case.substructures and case.placement != "substructures":
        problems.add(
            f"{path}.substructures",
            "only used with placement = 'substructures' "
            f"(placement is {case.placement!r}); remove it or change placement",
        )
    for i, name in enumerate(case.substructures):
        if name not in substructures:
            problems.add(
                f"{path}.substructures[{i}]",
                f"unknown substructure {name!r}; substructures are {list(substructures)}",
            )
    if case.test_rig is not None:
        if "test-rig" not in case.models:
            problems.add(
                f"{path}.test_rig",
                "settings for a case without the 'test-rig' "
                "model; add 'test-rig' to models or remove the table",
            )
        check_test_rig(case.test_rig, f"{path}.test_rig", problems)


def check_test_rig(rig: TestRigSection, path: str, problems: Problems) -> None:
    """Append the problems of a ``test_rig`` table (averages, overlap, window) at ``path``."""
    if rig.averages < 2:
        problems.add(f"{path}.averages", f"H1 needs >= 2 Welch segments, got {rig.averages}")
    if not 0 <= rig.overlap < 1:
        problems.add(f"{path}.overlap", f"must satisfy 0 <= overlap < 1, got {rig.overlap}")
    try:
        scipy.signal.get_window(rig.window, 8)
    except ValueError as err:
        problems.add(
            f"{path}.window",
            f"{rig.window!r} is not a scipy.signal window ({err}); "
            "use e.g. 'hann', 'hamming' or 'boxcar'",
        )


def check_noise(
    section: NoiseSection | None,
    *,
    substructures: Sequence[str],
    dofs: Sequence[str],
    axis: FrequencySection,
    components: Sequence[tuple[str, str]],
    dummy_mass: float = 0.0,
    bushings: bool = False,
    exact_has_bushings: bool = False,
) -> Problems:
    """Every problem of the ``[noise]`` section, each with its key path.

    Parameters
    ----------
    section : NoiseSection or None
        The section (None: no noise study, no problems).
    substructures : sequence of str
        Names of the study's substructures.
    dofs : sequence of str
        DoFs of the reference model.
    axis : FrequencySection
        The study's frequency axis.
    components : sequence of (output, input)
        The report's components (the noise study's default).
    dummy_mass : float
        ``m_d`` of the parameter set, kg.
    bushings : bool
        The study has ``[[coupling.compliance]]`` bushings.
    exact_has_bushings : bool
        The exact curve includes the bushings (an assembled reference with bushings
        as elements, or the noise-free coupling); the half-car model does not.
    """
    problems = Problems()
    if section is None:
        return problems
    if section.seed < 0:
        problems.add("noise.seed", f"must be a non-negative integer, got {section.seed}")
    if section.trials < 2:
        problems.add("noise.trials", f"need >= 2 trials for statistics, got {section.trials}")
    if not section.methods or len(set(section.methods)) != len(section.methods):
        problems.add("noise.methods", f"give each method once, got {list(section.methods)}")
    if section.memory_budget_mb <= 0:
        problems.add("noise.memory_budget_mb", f"must be positive, got {section.memory_budget_mb}")
    if section.batch_trials < 0:
        problems.add(
            "noise.batch_trials",
            f"must be >= 0 (0 = from memory_budget_mb), got {section.batch_trials}",
        )
    for i, method in enumerate(section.methods):
        refused = registry.refusal(method, len(substructures), monte_carlo=True)
        if refused:
            problems.add(f"noise.methods[{i}]", str(refused))
    if dummy_mass > 0:
        problems.add(
            "noise",
            f"the exact reference has no dummy mass but m_d = {dummy_mass} "
            "kg; set study.overrides = {m_d = 0.0} for a noise study",
        )
    if bushings and not exact_has_bushings:
        problems.add(
            "noise",
            "the exact reference (the directly assembled model) has no "
            "bushings, so a noise study cannot use coupling.compliance; remove "
            "the [[coupling.compliance]] tables",
        )
    for i, (out, inp) in enumerate(section.components):
        for dof in (out, inp):
            if dof not in dofs:
                problems.add(
                    f"noise.components[{i}]",
                    f"unknown DoF {dof!r}; the reference model's DoFs are {list(dofs)}",
                )
    if not section.cases:
        problems.add("noise.cases", "give at least one [[noise.cases]] table")
    labels = [case.label for case in section.cases]
    for i, case in enumerate(section.cases):
        if labels.count(case.label) > 1:
            problems.add(
                f"noise.cases[{i}].name",
                f"{case.label!r} names two cases; give each case its own name",
            )
        _check_case(case, f"noise.cases[{i}]", substructures, problems)
    problems += check_variants(section, substructures, axis, section.components or components)
    return problems

"""The problem a noise study perturbs, and every coupling method on its noisy blocks.

:func:`couple_all` asks :func:`pipeline.coupling.by_method.values_by_method` for
every method on the same blocks (the coupling evaluates each as its registry entry
says); the study uses it for systems above the compiled kernel's size.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np

from pipeline.config import NoiseCase, NoiseSection
from pipeline.coupling.assembly import Assembly
from pipeline.coupling.by_method import values_by_method
from pipeline.coupling.regularise import regularised_values
from pipeline.coupling.thresholds import DEFAULT_THRESHOLDS, PathThresholds
from pipeline.frf import FRF
from pipeline.noise.models import MODEL_CLASSES, NoiseModel, TestRig
from pipeline.noise.perturbation import Perturbation, placement_masks
from pipeline.noise.streams import TrialRandom
from pipeline.noise.variants import Variant


@dataclass(frozen=True, eq=False)
class NoiseProblem:
    """The clean subsystems, the assembly and the exact answer a noise study perturbs.

    Parameters
    ----------
    assembly : Assembly
        Substructures (clean FRFs) and interface pairs.
    exact : FRF
        Exact receptance of the assembly (m/N) on the same axis.
    components : tuple of (output, input)
        Components with statistics.
    thresholds : PathThresholds
        Its ``kernel_max_dofs`` chooses between the compiled kernel and the array code
        (:mod:`pipeline.coupling.thresholds`).
    """

    assembly: Assembly
    exact: FRF
    components: tuple[tuple[str, str], ...]
    thresholds: PathThresholds = DEFAULT_THRESHOLDS

    @property
    def frequency(self) -> np.ndarray:
        """Lines in Hz, shape (n_freq,)."""
        return self.exact.frequency

    @property
    def blocks(self) -> list[np.ndarray]:
        """Clean receptances, each shape (n_freq, n_out_s, n_in_s)."""
        return [frf.values for frf in self.assembly.frfs]

    @property
    def outputs(self) -> tuple[str, ...]:
        """Distinct outputs of the components."""
        return tuple(dict.fromkeys(out for out, _ in self.components))

    @property
    def inputs(self) -> tuple[str, ...]:
        """Distinct inputs of the components."""
        return tuple(dict.fromkeys(inp for _, inp in self.components))

    def component_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of each component in the ``outputs x inputs`` result."""
        return (
            np.array([self.outputs.index(o) for o, _ in self.components]),
            np.array([self.inputs.index(i) for _, i in self.components]),
        )

    def exact_components(self) -> np.ndarray:
        """``H_exact`` per line and component, shape (n_freq, n_comp)."""
        return np.stack([self.exact.component(o, i) for o, i in self.components], axis=-1)


def perturbation(
    case: NoiseCase, level: float, frfs: Sequence[FRF], interfaces: Sequence[Sequence[str]]
) -> Perturbation:
    """The :class:`Perturbation` of one case at one level."""
    rig = case.test_rig
    models: list[NoiseModel] = []
    for name in case.models:
        if name == "test-rig" and rig is not None:
            models.append(
                TestRig(
                    level,
                    averages=rig.averages,
                    overlap=rig.overlap,
                    window=rig.window,
                    # SensorQuantity is a str to mypy; the config validated the choice.
                    quantity=cast(Literal["accelerance", "receptance"], rig.quantity),
                )
            )
        else:
            # Each class is a dataclass whose one field is the level (NoiseModel has no __init__).
            model_class = cast(Callable[[float], NoiseModel], MODEL_CLASSES[name])
            models.append(model_class(level))
    masks = placement_masks(frfs, interfaces, case.placement, case.substructures)
    return Perturbation(tuple(models), masks, case.reciprocal)


def draw_trials(
    problem: NoiseProblem,
    noise: Perturbation,
    seed: int,
    key: tuple[int, ...],
    trials: range,
    lines: slice = slice(None),
) -> list[np.ndarray]:
    """Noisy blocks of a batch of trials on ``lines``, each (n_trials, n_lines, n_out_s, n_in_s).

    Trial ``t`` draws from ``TrialRandom(seed, key + (t,))``.
    """
    return noise.draw_trials(
        problem.blocks, problem.frequency, [TrialRandom(seed, (*key, t)) for t in trials], lines
    )


def couple_all(
    problem: NoiseProblem,
    blocks: Sequence[np.ndarray],
    methods: Sequence[str],
    memory_budget_mb: float,
) -> np.ndarray:
    """Every method on the same blocks: shape (n_methods, n_comp, ..., n_freq).

    Each method evaluated as :func:`pipeline.coupling.by_method.values_by_method`
    does (independent implementations: the dual kernel, eq. 10 blockwise, the primal
    assembly); a singular line is NaN.  Components come first so that each is one
    contiguous run over trials x lines.
    """
    found = np.empty(
        (len(methods), len(problem.components)) + blocks[0].shape[:-2], dtype=np.complex128
    )
    coupled = values_by_method(
        problem.assembly,
        blocks,
        problem.outputs,
        problem.inputs,
        methods,
        memory_budget_mb=memory_budget_mb,
    )
    for m, values in enumerate(coupled):
        found[m] = components_first(problem, values)
    return found


def components_first(problem: NoiseProblem, values: np.ndarray) -> np.ndarray:
    """The problem's components of ``values`` (..., n_outputs, n_inputs): (n_comp, ...)."""
    rows, cols = problem.component_index()
    return np.moveaxis(values, (-2, -1), (0, 1))[rows, cols]


def couple_variant(
    problem: NoiseProblem,
    blocks: Sequence[np.ndarray],
    variant: Variant,
    methods: Sequence[str],
    memory_budget_mb: float,
) -> tuple[np.ndarray, Mapping[str, np.ndarray] | None]:
    """The variant's methods on (its filtered) blocks.

    Returns
    -------
    components : ndarray, shape (n_variant_methods, n_comp, ..., n_freq), complex
    info : mapping or None
        Per line, what the regularised interface solve kept (``condition``,
        ``rank``, ``effective_condition``); None without regularisation.
    """
    if variant.regularisation is None:
        with np.errstate(divide="ignore", invalid="ignore"):  # counted as invalid trials
            return couple_all(problem, blocks, variant.methods(methods), memory_budget_mb), None
    values, info = regularised_values(
        problem.assembly, blocks, problem.outputs, problem.inputs, variant.regularisation
    )
    return components_first(problem, values)[None], info


def noise_problem(
    assembly: Assembly,
    exact: FRF,
    section: NoiseSection,
    report_components: Sequence[tuple[str, str]],
) -> NoiseProblem:
    """The problem of a study: its components default to the report's."""
    return NoiseProblem(assembly, exact, tuple(section.components or report_components))

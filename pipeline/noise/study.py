"""A noise-injection study: every case, level and variant, and its ``noise.parquet`` table.

For every noise case and level, ``n_trials`` noisy draws of the subsystem
receptances are coupled by every method on the *same* draws and compared, line by
line, with the exact noise-free assembly ``H_exact``
(:mod:`pipeline.noise.engine`, :mod:`pipeline.noise.statistics`), beside the
first-order propagation of the input variances (:mod:`pipeline.noise.linear`).

Variants (:mod:`pipeline.noise.variants`): every configured filter or interface
regularisation runs on the same draws as unfiltered coupling (variant ``none``):
each variant of each case and level is a trial set of its own, with the spawn key
of its case and level.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pipeline import display, registry
from pipeline.compare import peaks
from pipeline.compute import Backend, LocalBackend
from pipeline.config import NoiseSection
from pipeline.errors import ConfigError, FilterError, InvalidOptionError, InvalidTrialsWarning
from pipeline.frf import FRF
from pipeline.noise.engine import TrialSet, run_trial_sets
from pipeline.noise.linear import linear_rel_std
from pipeline.noise.problem import NoiseProblem, couple_variant, perturbation
from pipeline.noise.statistics import LevelStatistics
from pipeline.noise.variants import NONE, Variant, variants_of
from pipeline.problems import Problems

logger = logging.getLogger(__name__)

#: Columns of ``noise.parquet`` (contract).
NOISE_COLUMNS = (
    "method",
    "variant",
    "noise_model",
    "level",
    "output",
    "input",
    "frequency_hz",
    "n_trials",
    "rel_error_median",
    "rel_error_p95",
    "rel_error_rms",
    "magnitude_ratio_median",
    "linear_rel_error_std",
    "n_invalid_trials",
)
#: Amplification peaks reported per component.
N_AMPLIFICATION_PEAKS = 3


@dataclass(frozen=True)
class Baseline:
    """A variant on the clean subsystems: what it changes without any noise.

    Attributes
    ----------
    coupled : ndarray, shape (n_freq, n_comp), complex
        lm-fbs (regularised if the variant is) on the filtered clean blocks, m/N.
    modes : ndarray of int, shape (n_targets,)
        Poles the modal filter keeps on each clean target (empty otherwise).
    interface : mapping of str to ndarray, or None
        Regularised variants: ``condition``, ``rank`` and ``effective_condition``
        of the clean interface problem per line, each shape (n_freq,).
    """

    coupled: np.ndarray
    modes: np.ndarray
    interface: Mapping[str, np.ndarray] | None


def baseline(problem: NoiseProblem, variant: Variant, memory_budget_mb: float) -> Baseline:
    """``variant`` on the clean subsystems, coupled by lm-fbs."""
    blocks, modes = variant.filtered(problem.assembly.frfs, [b[None] for b in problem.blocks], None)
    coupled, info = couple_variant(problem, blocks, variant, (registry.LM_FBS,), memory_budget_mb)
    interface = (
        None
        if info is None
        else {key: info[key][0] for key in ("condition", "rank", "effective_condition")}
    )
    return Baseline(coupled[0, :, 0].T, modes[0], interface)


def variant_baselines(
    problem: NoiseProblem, variants: Sequence[Variant], memory_budget_mb: float
) -> dict[str, Baseline]:
    """Every variant on the clean subsystems, which also checks its parameter values.

    Raises
    ------
    ConfigError
        Listing every variant whose filter or regularisation refuses its parameters.
    """
    found, problems = {}, Problems()
    for variant in variants:
        try:
            found[variant.name] = baseline(problem, variant, memory_budget_mb)
        except FilterError as err:
            problems.add("", str(err))
        except InvalidOptionError as err:
            problems.add(f"{variant.path}.regularisation", str(err))
    if problems:
        raise ConfigError(
            problems.text("noise.variants: cannot run on the clean subsystems:"), problems
        )
    return found


@dataclass
class NoiseStudyResult:
    """All levels of all cases of a noise study, plus what explains them.

    ``levels`` hold unfiltered coupling (variant ``none``), ``variants`` every
    configured variant at every case and level, on the same draws.
    """

    problem: NoiseProblem
    section: NoiseSection
    levels: list[LevelStatistics]
    subsystem_resonances_hz: dict[str, list[float]]
    assembly_resonances_hz: list[float]
    variants: list[LevelStatistics] = field(default_factory=list)
    baselines: dict[str, Baseline] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)

    def unfiltered(self, stats: LevelStatistics) -> LevelStatistics:
        """The ``none`` statistics of the case and level of ``stats``."""
        return next(s for s in self.levels if (s.case, s.level) == (stats.case, stats.level))

    @property
    def methods(self) -> tuple[str, ...]:
        """Methods in the order of the statistics arrays."""
        return self.levels[0].methods if self.levels else ()

    def _cases(self) -> str:
        return display.shorten(dict.fromkeys(stats.case for stats in self.levels))

    def _variants(self) -> str:
        return display.shorten(dict.fromkeys(s.variant for s in self.variants)) or "none"

    def _trials(self) -> str:
        return display.shorten(sorted({stats.n_trials for stats in self.levels}))

    def __repr__(self) -> str:
        """Three lines: cases, levels and trials; methods and variants; components, band."""
        components = display.shorten(f"{o}/{i}" for o, i in self.problem.components)
        return (
            f"NoiseStudyResult: {len(self.levels)} case levels ({self._cases()}), "
            f"trials {self._trials()}, seed {self.section.seed}\n"
            f"  methods: {display.shorten(self.methods)} | variants: {self._variants()}\n"
            f"  components: {components}; {display.band(self.problem.frequency)}"
        )

    def _repr_html_(self) -> str:
        """Notebook table: cases, levels, trials, methods, variants, components, band."""
        rows = [
            ("cases", self._cases()),
            ("levels", display.shorten(f"{s.case} {s.level:g}" for s in self.levels)),
            ("trials", self._trials()),
            ("seed", str(self.section.seed)),
            ("methods", display.shorten(self.methods) or "-"),
            ("variants", self._variants()),
            ("components", display.shorten(f"{o}/{i}" for o, i in self.problem.components)),
            ("frequency", display.band(self.problem.frequency)),
            (
                "assembly resonances [Hz]",
                display.shorten(f"{f:.3f}" for f in self.assembly_resonances_hz) or "-",
            ),
        ]
        return display.table("NoiseStudyResult", rows)


def _ordered_methods(methods: Sequence[str]) -> tuple[str, ...]:
    """lm-fbs first (differences and linear propagation refer to it)."""
    return (registry.LM_FBS,) + tuple(m for m in methods if m != registry.LM_FBS)


def subsystem_resonances(frfs: Sequence[FRF]) -> dict[str, list[float]]:
    """Peaks (Hz) of the drive-point receptances of each substructure."""
    found = {}
    for frf in frfs:
        shared = [label for label in frf.outputs if label in frf.inputs]
        hz = np.concatenate(
            [peaks(frf.frequency, frf.component(label, label))[0] for label in shared]
            or [np.empty(0)]
        )
        found[frf.name] = sorted({round(float(f), 3) for f in hz})
    return found


def run_noise_study(
    problem: NoiseProblem,
    section: NoiseSection,
    natural_frequencies_hz: Sequence[float] | np.ndarray,
    *,
    backend: Backend | None = None,
    chunk_lines: int = 0,
) -> NoiseStudyResult:
    """Run every case and level of ``section`` on ``problem``.

    Parameters
    ----------
    problem : NoiseProblem
    section : NoiseSection
        The validated ``[noise]`` config.
    natural_frequencies_hz : sequence of float
        Undamped natural frequencies of the assembly (for the amplification table).
    backend : Backend, optional
        Where the tasks run, one per (case, level, line chunk) (default: in this
        process, without a progress bar).
    chunk_lines : int
        Most lines per task (``compute.chunk_lines``; 0: from the memory budget).
    """
    methods = _ordered_methods(section.methods)
    frfs = problem.assembly.frfs
    interfaces = problem.assembly.pairs
    names = [frf.name for frf in frfs]
    variants = variants_of(section, names)
    baselines = variant_baselines(problem, variants, section.memory_budget_mb)
    settings, trial_sets = [], []
    for c, case in enumerate(section.cases):
        n_trials = case.trials or section.trials
        for index, level in enumerate(case.levels):
            noise = perturbation(case, level, frfs, interfaces)
            logger.info(
                "noise case %r, level %g: %d trials x %d methods x %d variants",
                case.label,
                level,
                n_trials,
                len(methods),
                len(variants),
            )
            settings += [(case.label, float(level))] * len(variants)
            trial_sets += [
                TrialSet(
                    noise,
                    section.seed,
                    (c, index),
                    n_trials,
                    variant.methods(methods),
                    section.memory_budget_mb,
                    section.batch_trials,
                    variant,
                )
                for variant in variants
            ]
    statistics = run_trial_sets(
        problem, trial_sets, backend or LocalBackend(), max_lines=chunk_lines
    )
    levels = [
        _level_statistics(problem, label, level, trials, outcome)
        for (label, level), trials, outcome in zip(settings, trial_sets, statistics)
    ]
    for stats in levels:
        _warn_invalid(problem, stats)
    return NoiseStudyResult(
        problem,
        section,
        [s for s in levels if s.variant == NONE],
        subsystem_resonances(frfs),
        [float(f) for f in natural_frequencies_hz],
        [s for s in levels if s.variant != NONE],
        baselines,
        {v.name: v.describe(names) for v in variants},
    )


def _level_statistics(
    problem: NoiseProblem,
    case: str,
    level: float,
    trials: TrialSet,
    outcome: tuple[np.ndarray, ...],
) -> LevelStatistics:
    """The statistics of one trial set (one variant of one case at one level)."""
    median, p95, rms, ratio, difference, modes, invalid = outcome
    methods, variant = trials.methods, trials.variant.name
    return LevelStatistics(
        case,
        level,
        trials.n_trials,
        methods,
        median,
        p95,
        rms,
        ratio,
        invalid,
        linear_rel_std(problem, trials.noise) if variant == NONE else None,
        {m: float(d) for m, d in zip(methods, difference) if m != registry.LM_FBS},
        variant,
        modes,
    )


def _warn_invalid(problem: NoiseProblem, stats: LevelStatistics) -> None:
    """An :class:`InvalidTrialsWarning` per method with non-finite trials in ``stats``."""
    for m, method in enumerate(stats.methods):
        counts = stats.invalid_trials[m]  # (line, component)
        lines = np.flatnonzero(counts.any(axis=1))
        if lines.size:
            warnings.warn(
                InvalidTrialsWarning(
                    f"noise case {stats.case!r}, level {stats.level:g}, variant {stats.variant!r}: "
                    f"{method} gives a non-finite result in {int(counts.max())} of "
                    f"{stats.n_trials} trials at {lines.size} line(s) "
                    f"({display.shorten(f'{f:g} Hz' for f in problem.frequency[lines])}; a "
                    "singular noisy interface, or "
                    "|H_exact| = 0): their statistics are NaN, counted in noise.parquet's "
                    "n_invalid_trials"
                ),
                stacklevel=3,
            )


def noise_table(result: NoiseStudyResult) -> pd.DataFrame:
    """The ``noise.parquet`` table, columns :data:`NOISE_COLUMNS`.

    One row per (method, variant, noise model, level, component, line);
    ``linear_rel_error_std`` is the first-order std of the relative error for
    unfiltered ``lm-fbs`` with independent-entry noise models, NaN elsewhere.
    ``n_invalid_trials`` counts the trials with a non-finite coupled result (the
    line's statistics are then NaN).
    """
    problem = result.problem
    n_lines, n_comp = problem.frequency.size, len(problem.components)
    outputs = np.array([o for o, _ in problem.components], dtype=object)
    inputs = np.array([i for _, i in problem.components], dtype=object)
    tables = []
    for stats in result.levels + result.variants:
        for m, method in enumerate(stats.methods):
            linear = (
                stats.linear_rel_error_std
                if method == registry.LM_FBS and stats.linear_rel_error_std is not None
                else np.full((n_lines, n_comp), np.nan)
            )
            tables.append(
                pd.DataFrame(
                    {
                        "method": method,
                        "variant": stats.variant,
                        "noise_model": stats.case,
                        "level": stats.level,
                        "output": np.tile(outputs, n_lines),
                        "input": np.tile(inputs, n_lines),
                        "frequency_hz": np.repeat(problem.frequency, n_comp),
                        "n_trials": np.int64(stats.n_trials),
                        "rel_error_median": stats.rel_error_median[m].ravel(),
                        "rel_error_p95": stats.rel_error_p95[m].ravel(),
                        "rel_error_rms": stats.rel_error_rms[m].ravel(),
                        "magnitude_ratio_median": stats.ratio_median()[m].ravel(),
                        "linear_rel_error_std": linear.ravel(),
                        "n_invalid_trials": stats.invalid_trials[m].ravel(),
                    }
                )
            )
    return pd.concat(tables, ignore_index=True)[list(NOISE_COLUMNS)]

"""The Monte Carlo engine: trial sets split into line chunks, run on any backend.

Reproducibility: the draws of trial ``t`` of level ``l`` of case ``c`` come from
its :class:`pipeline.noise.streams.TrialRandom` ``(seed, (c, l, t))`` alone (one
stream per block of :data:`pipeline.noise.streams.STREAM_LINES` lines for
per-line noise, one for the draws that span the axis), every trial and component
is reduced on its own, and statistics are taken over the full trial axis; so the
same seed gives bitwise the same statistics whatever the trial batch size,
frequency chunking and number of threads.

Tasks: a study is a list of :class:`TrialSet` (one per case, level and variant),
each split into line chunks; a task (:class:`ChunkTask`) runs *every* trial of
its set on its chunk of lines and returns only the statistics of those lines
(:func:`chunk_statistics`).  The medians and 95th percentiles need all trials of
a line at once, so tasks split the lines, not the trials: placing the chunks side
by side (:func:`merge_chunks`) is exact, and the result is bitwise that of one
in-process pass, on any :mod:`pipeline.compute` backend.  A chunk draws only the
noise streams of its lines, unless a noise model spans the axis (``floor``,
``test-rig``) or a variant filters the whole axis.

Small systems (``PathThresholds.kernel_max_dofs``) are coupled and reduced to
errors by the compiled kernel (:mod:`pipeline.noise.kernel`), one pass per tile
of lines; larger ones and regularised variants by the array code of
:mod:`pipeline.coupling` (:func:`pipeline.noise.problem.couple_variant`).  Both
give the same numbers to round-off (the tests compare them).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pipeline import registry
from pipeline.compute import Backend
from pipeline.errors import InvalidOptionError
from pipeline.noise.kernel import TILE
from pipeline.noise.kernel_problem import KernelProblem, couple_and_store
from pipeline.noise.perturbation import Perturbation
from pipeline.noise.problem import NoiseProblem, couple_variant, draw_trials
from pipeline.noise.statistics import BAND_QUANTILES, STORE_DTYPE, row_statistics, store_errors
from pipeline.noise.streams import STREAM_LINES
from pipeline.noise.variants import NONE, Variant
from pipeline.threads import single_threaded_blas


@dataclass(frozen=True)
class Chunking:
    """Trials per batch and lines per chunk that keep the arrays within a budget.

    Three quarters of the budget hold the per-trial errors of a chunk of lines
    (float32, needed whole for the quantiles), one quarter a batch of trials: its
    draws, and its coupled results unless the compiled kernel reduces them to
    errors as it goes.  Chunks of at least :data:`pipeline.noise.streams.STREAM_LINES`
    lines are whole multiples of it, so that no noise stream is drawn by two
    chunks; noise that spans the axis, and a variant's filter, are repeated per
    chunk.
    """

    batch_trials: int
    chunk_lines: int

    @classmethod
    def within(
        cls,
        problem: NoiseProblem,
        n_methods: int,
        n_trials: int,
        memory_budget_mb: float,
        batch_trials: int = 0,
        max_lines: int = 0,
        kernel: bool = False,
    ) -> Chunking:
        """Chunk sizes for ``n_trials`` trials of ``n_methods`` methods.

        ``max_lines`` (0: no bound) caps the lines per chunk below what the budget
        allows, to make more, smaller tasks; ``kernel``: the compiled kernel
        couples the trials (see :func:`kernel_problem`).
        """
        n_lines, n_comp = problem.frequency.size, len(problem.components)
        per_line = STORE_DTYPE.itemsize * 2 * n_methods * n_comp * n_trials
        chunk = int(
            max(1, min(n_lines, max_lines or n_lines, 0.75 * memory_budget_mb * 1e6 // per_line))
        )
        if STREAM_LINES <= chunk < n_lines:
            chunk -= chunk % STREAM_LINES
        values = sum(block[0].size for block in problem.blocks)
        coupled = (
            0 if kernel else 6 * chunk * n_methods * len(problem.outputs) * len(problem.inputs)
        )
        per_trial = 16 * (2 * n_lines * values + coupled)
        batch = batch_trials or int(
            max(1, min(n_trials, 0.25 * memory_budget_mb * 1e6 // per_trial))
        )
        return cls(batch, chunk)

    def line_chunks(self, n_lines: int) -> list[slice]:
        """Consecutive slices of at most ``chunk_lines`` lines covering ``n_lines``."""
        return [
            slice(start, min(start + self.chunk_lines, n_lines))
            for start in range(0, n_lines, self.chunk_lines)
        ]


@dataclass(frozen=True)
class TrialSet:
    """The Monte Carlo trials of one noise setting (one case at one level).

    Parameters
    ----------
    noise : Perturbation
    seed : int
        Root of the seed sequence.
    key : tuple of int
        Spawn key prefix of the trials (built by the study, e.g. (case, level)).
    n_trials : int
    methods : tuple of str
        Names from :func:`pipeline.registry.noise_method_names`; differences
        are taken to ``methods[0]``.
    memory_budget_mb : float
    batch_trials : int
        Trials per batch; 0 derives it from the budget.
    variant : Variant
        What is done to the draws before and during coupling (default: nothing);
        the trial sets of the variants of one case and level share ``key``, so
        they see the same draws.
    """

    noise: Perturbation
    seed: int
    key: tuple[int, ...]
    n_trials: int
    methods: tuple[str, ...]
    memory_budget_mb: float
    batch_trials: int = 0
    variant: Variant = Variant(NONE)

    def chunking(self, problem: NoiseProblem, max_lines: int = 0, kernel: bool = False) -> Chunking:
        """The batch and chunk sizes of these trials on ``problem``."""
        return Chunking.within(
            problem,
            len(self.methods),
            self.n_trials,
            self.memory_budget_mb,
            self.batch_trials,
            max_lines,
            kernel,
        )


@dataclass(frozen=True)
class ChunkTask:
    """Every trial of a :class:`TrialSet` on one chunk of lines: one backend task.

    ``threads`` threads share its trials (each its own contiguous run, in batches
    of ``batch_trials``) and then its components.
    """

    trials: TrialSet
    lines: slice
    batch_trials: int
    threads: int = 1


@dataclass(frozen=True)
class ChunkStatistics:
    """Statistics of one :class:`ChunkTask`, arrays of shape (n_methods, n_lines_chunk, n_comp).

    Attributes
    ----------
    median, p95, rms : ndarray
        Of the pointwise relative error over all trials.
    ratio : ndarray, shape (len(BAND_QUANTILES), n_methods, n_lines_chunk, n_comp)
        Quantiles of ``|H| / |H_exact|``.
    difference : ndarray, shape (n_methods,)
        Largest ``|H_m - H_first| / max_f |H_exact|`` on the chunk.
    modes : ndarray of int, shape (n_trials, n_targets)
        Poles the variant's modal filter kept per trial (the same on every chunk).
    invalid : ndarray of int, shape (n_methods, n_lines_chunk, n_comp)
        Trials with a non-finite result (their line's statistics are NaN).
    """

    median: np.ndarray
    p95: np.ndarray
    rms: np.ndarray
    ratio: np.ndarray
    difference: np.ndarray
    modes: np.ndarray
    invalid: np.ndarray


def chunk_statistics(problem: NoiseProblem, task: ChunkTask) -> ChunkStatistics:
    """Couple every trial of ``task`` on its lines and reduce them to statistics.

    A line's noise does not depend on the lines drawn with it, so the statistics
    of a line do not depend on the chunk it is computed in; the quantiles are
    taken over the full trial axis, held whole on the chunk.  Each trial and each
    component is computed alone, so the numbers do not depend on the batch size
    or the number of threads either.
    """
    trials, lines = task.trials, task.lines
    n_trials, n_methods = trials.n_trials, len(trials.methods)
    exact = problem.exact_components().T  # (component, line)
    peak = np.abs(exact).max(axis=1)
    # (method, component, line, trial): each line's trials are one row for the statistics
    error = np.empty(
        (n_methods, len(problem.components), lines.stop - lines.start, n_trials), STORE_DTYPE
    )
    magnitude = np.empty_like(error)
    kernel = kernel_problem(problem, trials)

    def couple_trials(part: range) -> tuple[np.ndarray, list[np.ndarray]]:
        difference, modes = np.zeros(n_methods), []
        for first in range(part.start, part.stop, task.batch_trials):
            batch = range(first, min(first + task.batch_trials, part.stop))
            drawn = lines if trials.variant.filter is None else slice(None)  # filters see the axis
            blocks, found = trials.variant.filtered(
                problem.assembly.frfs,
                draw_trials(problem, trials.noise, trials.seed, trials.key, batch, drawn),
                batch,
            )
            if drawn != lines:
                blocks = [b[:, lines] for b in blocks]
            if kernel is None:
                coupled = couple_variant(
                    problem, blocks, trials.variant, trials.methods, trials.memory_budget_mb
                )[0]
                store_errors(
                    coupled,
                    exact[:, lines],
                    peak,
                    (error, magnitude, difference),
                    slice(first, batch.stop),
                )
            else:
                np.maximum(
                    difference,
                    couple_and_store(
                        kernel, blocks, lines, exact[:, lines], peak, error, magnitude, first
                    ),
                    out=difference,
                )
            modes.append(found)
        return difference, modes

    parts = _split(range(n_trials), task.threads)
    rows = (error.reshape(-1, *error.shape[2:]), magnitude.reshape(-1, *error.shape[2:]))
    with single_threaded_blas(), ThreadPoolExecutor(task.threads) as pool:
        coupled = list(pool.map(couple_trials, parts))
        reduced = list(pool.map(row_statistics, *rows))
    median, p95, rms, ratio, invalid = (
        np.stack(a).reshape(error.shape[:2] + a[0].shape) for a in zip(*reduced)
    )
    ratio = np.moveaxis(ratio, 2, 0)
    median, p95, rms, ratio, invalid = (
        np.swapaxes(a, -1, -2) for a in (median, p95, rms, ratio, invalid)
    )
    return ChunkStatistics(
        median,
        p95,
        rms,
        ratio,
        np.max([d for d, _ in coupled], axis=0),
        np.concatenate([m for _, found in coupled for m in found]),
        invalid,
    )


def kernel_problem(problem: NoiseProblem, trials: TrialSet) -> KernelProblem | None:
    """The compiled kernel's problem for these trials, or None for the numpy path.

    The numpy path couples regularised variants and systems larger than the problem's
    ``thresholds.kernel_max_dofs`` (:mod:`pipeline.coupling.thresholds`).
    """
    if trials.variant.regularisation is not None:
        return None
    return KernelProblem.of(
        problem.assembly,
        problem.outputs,
        problem.inputs,
        problem.component_index(),
        trials.methods,
        thresholds=problem.thresholds,
    )


def _split(trials: range, parts: int) -> list[range]:
    """At most ``parts`` contiguous, nonempty runs of ``trials``, in order."""
    bounds = np.linspace(trials.start, trials.stop, min(parts, len(trials)) + 1).astype(int)
    return [range(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


def chunk_tasks(
    problem: NoiseProblem, trial_sets: Sequence[TrialSet], max_lines: int = 0, threads: int = 1
) -> dict[tuple[int | str, ...], ChunkTask]:
    """The backend tasks of ``trial_sets``: key ``key + (variant name, chunk index)``.

    Each task may use ``threads`` threads; a batch size derived from the memory
    budget is shared out among them (whole tiles of :data:`pipeline.noise.kernel.TILE`
    trials for the compiled kernel).

    Raises
    ------
    InvalidOptionError
        A method the Monte Carlo engine cannot apply to the problem
        (:func:`pipeline.registry.refusal`).
    """
    for trials in trial_sets:
        for method in trials.methods:
            refused = registry.refusal(method, len(problem.assembly.frfs), monte_carlo=True)
            if refused:
                raise InvalidOptionError(refused)
    tasks: dict[tuple[int | str, ...], ChunkTask] = {}
    for trials in trial_sets:
        kernel = kernel_problem(problem, trials) is not None
        chunking = trials.chunking(problem, max_lines, kernel)
        batch = (
            chunking.batch_trials
            if trials.batch_trials
            else max(1, chunking.batch_trials // threads)
        )
        if kernel and not trials.batch_trials and batch > TILE:
            batch -= batch % TILE  # whole tiles of the kernel's lanes
        for index, lines in enumerate(chunking.line_chunks(problem.frequency.size)):
            tasks[trials.key + (trials.variant.name, index)] = ChunkTask(
                trials, lines, batch, threads
            )
    return tasks


def merge_chunks(
    problem: NoiseProblem, chunks: Sequence[tuple[slice, ChunkStatistics]]
) -> tuple[np.ndarray, ...]:
    """Place the statistics of every line chunk of one trial set on the whole axis.

    Returns
    -------
    median, p95, rms : ndarray, shape (n_methods, n_freq, n_comp)
    ratio : ndarray, shape (len(BAND_QUANTILES), n_methods, n_freq, n_comp)
    max_difference : ndarray, shape (n_methods,)
        The largest difference over the chunks (an exact reduction).
    modes : ndarray of int, shape (n_trials, n_targets)
        Poles the variant's modal filter kept per trial.
    invalid : ndarray of int, shape (n_methods, n_freq, n_comp)
        Trials with a non-finite result per line.
    """
    n_methods = chunks[0][1].difference.size
    shape = (n_methods, problem.frequency.size, len(problem.components))
    median, p95, rms = np.empty(shape), np.empty(shape), np.empty(shape)
    ratio = np.empty((len(BAND_QUANTILES),) + shape)
    invalid = np.empty(shape, dtype=np.int64)
    for lines, stats in chunks:
        median[:, lines], p95[:, lines], rms[:, lines] = stats.median, stats.p95, stats.rms
        ratio[:, :, lines], invalid[:, lines] = stats.ratio, stats.invalid
    difference = np.max([stats.difference for _, stats in chunks], axis=0)
    return median, p95, rms, ratio, difference, chunks[0][1].modes, invalid


def run_trial_sets(
    problem: NoiseProblem,
    trial_sets: Sequence[TrialSet],
    backend: Backend,
    *,
    max_lines: int = 0,
    description: str = "noise",
) -> list[tuple[np.ndarray, ...]]:
    """The statistics of every trial set, as :func:`merge_chunks` returns them.

    The tasks, one per (trial set, line chunk), run on ``backend`` with the
    problem as the shared object; only their statistics come back.
    """
    tasks = chunk_tasks(problem, trial_sets, max_lines, backend.task_threads)
    results = backend.map(chunk_statistics, problem, tasks, description=description)
    return [
        merge_chunks(
            problem,
            [(task.lines, results[key]) for key, task in tasks.items() if task.trials is trials],
        )
        for trials in trial_sets
    ]

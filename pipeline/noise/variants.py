"""Study variants of a noise study: filters and interface regularisation on the same draws.

A variant says what happens to one batch of noisy subsystem draws before and
during coupling:

``none``
    Coupled as drawn, by every configured method (the unfiltered study).
filter variants
    A :data:`pipeline.filters.FILTERS` filter runs on every trial of the
    substructures it names (``FRF -> FRF`` on the study's axis), then every
    configured method couples the filtered blocks.
regularisation variants
    LM-FBS with the interface problem ``B Y B^T x = B Y`` solved by
    :func:`pipeline.coupling.regularise.solve_interface` (TSVD, Tikhonov,
    weighted pseudo-inverse); optionally after a filter.

Every variant sees the same draws (each trial's :class:`pipeline.noise.streams.TrialRandom`
streams), so the differences between
variants are the filters' doing, not the sampling's.  Filters are ``FRF -> FRF``
algorithms, so they run trial by trial; their cost (the modal fit, ~0.1-1 s per
trial) dominates a study with filter variants.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline import registry
from pipeline.config import FrequencySection, NoiseSection, NoiseVariant, Regularisation
from pipeline.errors import FilterError
from pipeline.filters import FILTERS, apply_filter, filter_parameters, last_record
from pipeline.frf import FRF
from pipeline.problems import Problems

#: The variant name of unfiltered coupling.
NONE = "none"


@dataclass(frozen=True, eq=False)
class Variant:
    """One study variant, resolved against the study's substructures.

    Attributes
    ----------
    name : str
        The ``variant`` column of ``noise.parquet``.
    path : str
        Config key path of the variant, for messages (``noise.variants[2]``).
    filter : str or None
        A :data:`pipeline.filters.FILTERS` name.
    parameters : mapping
        Keyword parameters of the filter.
    targets : tuple of int
        Indices of the filtered substructures.
    regularisation : Regularisation or None
        The regularised interface solve, if any.
    """

    name: str
    path: str = "noise"
    filter: str | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    targets: tuple[int, ...] = ()
    regularisation: Regularisation | None = None

    @classmethod
    def of(cls, config: NoiseVariant, path: str, substructures: Sequence[str]) -> Variant:
        """From a validated ``[[noise.variants]]`` table."""
        wanted = config.substructures or substructures
        return cls(
            config.label,
            path,
            config.filter,
            dict(config.parameters),
            tuple(i for i, name in enumerate(substructures) if name in wanted),
            config.regularisation,
        )

    def methods(self, methods: Sequence[str]) -> tuple[str, ...]:
        """The coupling methods of this variant: lm-fbs alone when regularised."""
        if self.regularisation is not None:
            return registry.regularising_method_names()
        return tuple(methods)

    def describe(self, substructures: Sequence[str]) -> str:
        """What the variant does, in words (for findings and tables)."""
        parts = []
        if self.filter is not None:
            options = ", ".join(f"{k}={v}" for k, v in self.parameters.items())
            parts.append(
                f"filter {self.filter}({options}) on "
                f"{', '.join(substructures[t] for t in self.targets)}"
            )
        if self.regularisation is not None:
            parts.append(
                "LM-FBS interface solve "
                + ", ".join(f"{k}={v}" for k, v in self.regularisation.options().items())
            )
        return "; ".join(parts) or "unfiltered coupling"

    def filtered(
        self, frfs: Sequence[FRF], blocks: Sequence[np.ndarray], trials: range | None
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """The blocks of a batch of trials after this variant's filter.

        Parameters
        ----------
        frfs : sequence of FRF
            The clean substructures (axis, labels and kind of each block).
        blocks : sequence of ndarray, each shape (n_trials, n_freq, n_out_s, n_in_s)
            Noisy receptances (m/N) on the whole axis.
        trials : range or None
            The trials' indices (for messages); None for the clean subsystems
            (one "trial").

        Returns
        -------
        blocks : list of ndarray, each shape (n_trials, n_freq, n_out_s, n_in_s)
            Filtered where targeted, the input arrays elsewhere.
        modes : ndarray of int, shape (n_trials, n_targets)
            Poles the ``modal`` filter kept per trial and target (no columns for
            other filters).

        Raises
        ------
        FilterError
            A trial the filter cannot handle, naming the variant and the trial.
        """
        n_trials = blocks[0].shape[0]
        if self.filter is None:
            return list(blocks), np.zeros((n_trials, 0), dtype=np.int64)
        where = ["the clean subsystem"] if trials is None else [f"trial {t}" for t in trials]
        result = list(blocks)
        modes = np.zeros(
            (n_trials, len(self.targets) if self.filter == "modal" else 0), dtype=np.int64
        )
        for column, s in enumerate(self.targets):
            result[s] = np.empty_like(blocks[s])
            for i in range(n_trials):
                frf = self._apply(frfs[s].with_values(blocks[s][i]), where[i])
                result[s][i] = frf.values
                if modes.shape[1]:
                    modes[i, column] = len(last_record(frf)["natural_hz"])
        return result, modes

    def _apply(self, frf: FRF, where: str) -> FRF:
        assert self.filter is not None  # only called by filtered() past its no-filter return
        try:
            return apply_filter(frf, self.filter, self.parameters)
        except FilterError as err:
            raise FilterError(
                f"{self.path} ({self.name!r}) on substructure {frf.name!r}, "
                f"{where}: {err}; change {self.path}.parameters or drop the "
                "variant"
            ) from err


def variants_of(section: NoiseSection, substructures: Sequence[str]) -> tuple[Variant, ...]:
    """``none`` and every configured variant, in config order."""
    return (Variant(NONE),) + tuple(
        Variant.of(v, f"noise.variants[{i}]", substructures) for i, v in enumerate(section.variants)
    )


# ---------------------------------------------------------------- validation
def _check_variant(
    variant: NoiseVariant, path: str, substructures: Sequence[str], problems: Problems
) -> None:
    if variant.filter is None and variant.regularisation is None:
        problems.add(
            path, f"give a filter (one of {sorted(FILTERS)}) or a regularisation table (or both)"
        )
    if variant.filter is not None and variant.filter not in FILTERS:
        problems.add(
            f"{path}.filter", f"unknown filter {variant.filter!r}; choose one of {sorted(FILTERS)}"
        )
    elif variant.filter is not None:
        known = filter_parameters(variant.filter)
        for key in variant.parameters:
            if key not in known:
                problems.add(
                    f"{path}.parameters.{key}",
                    f"filter {variant.filter!r} has no parameter {key!r}; its parameters are "
                    f"{list(known)}",
                )
        if "axis" in variant.parameters:
            problems.add(
                f"{path}.parameters.axis",
                "a study variant couples on the study's "
                "axis; remove axis (set [frequency] instead)",
            )
    if variant.filter is None:
        for key in ("parameters", "substructures"):
            if getattr(variant, key):
                problems.add(
                    f"{path}.{key}", f"only used with a filter; add {path}.filter or remove {key}"
                )
    for i, name in enumerate(variant.substructures):
        if name not in substructures:
            problems.add(
                f"{path}.substructures[{i}]",
                f"unknown substructure {name!r}; substructures are {list(substructures)}",
            )


def _check_comparison(
    section: NoiseSection,
    axis: FrequencySection,
    components: Sequence[tuple[str, str]],
    problems: Problems,
) -> None:
    comparison = section.comparison
    if comparison.component and tuple(comparison.component) not in components:
        problems.add(
            "noise.comparison.component",
            f"{list(comparison.component)} is not one "
            f"of the components with statistics {[list(c) for c in components]}; "
            "add it to noise.components (or report.components)",
        )
    if comparison.band_hz is not None:
        low, high = comparison.band_hz
        if not axis.start_hz <= low < high <= axis.stop_hz:
            problems.add(
                "noise.comparison.band_hz",
                "need start_hz <= low < high <= stop_hz "
                f"({axis.start_hz:g}..{axis.stop_hz:g} Hz), got {[low, high]}",
            )


def check_variants(
    section: NoiseSection,
    substructures: Sequence[str],
    axis: FrequencySection,
    components: Sequence[tuple[str, str]],
) -> Problems:
    """Every problem of ``noise.variants`` and ``noise.comparison``, each with its key path.

    Parameters
    ----------
    section : NoiseSection
    substructures : sequence of str
        Names of the study's substructures.
    axis : FrequencySection
        The study's frequency axis.
    components : sequence of (output, input)
        The components with statistics.

    Values of filter and regularisation parameters are checked by the filters
    and :func:`~pipeline.coupling.regularise.solve_interface` themselves, on the
    clean subsystems, before the Monte Carlo starts.
    """
    problems = Problems()
    labels = [variant.label for variant in section.variants]
    for i, variant in enumerate(section.variants):
        path = f"noise.variants[{i}]"
        if variant.label == NONE:
            problems.add(
                f"{path}.name",
                "'none' names unfiltered coupling, which always "
                "runs; give the variant another name",
            )
        elif variant.label and labels.count(variant.label) > 1:
            problems.add(
                f"{path}.name", f"{variant.label!r} names two variants; give each its own name"
            )
        _check_variant(variant, path, substructures, problems)
    _check_comparison(section, axis, components, problems)
    return problems

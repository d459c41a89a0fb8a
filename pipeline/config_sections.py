"""The study config's sections other than its sources: [study], [frequency], [coupling],
[report], [noise], [uncertainty], [compute], [sweep], and the schema's vocabularies.

Each section is a frozen dataclass whose fields carry their documentation
(:func:`pipeline.config_parse.documented`); :mod:`pipeline.config` assembles them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pipeline import choices, registry
from pipeline.config_parse import OneOf, Section, documented
from pipeline.errors import InvalidOptionError
from pipeline.timedata import ESTIMATORS, TESTS

# Literal[<a tuple>] spells the allowed values once, for the config parser at run time;
# mypy takes no runtime tuple in a Literal, so to it these are str.
if TYPE_CHECKING:
    ReferenceMethod = str
    ReferenceModel = str
    Estimator = str
    TestKind = str
    SensorQuantity = str
    RankingUnit = str
    NoisePlacement = str
    RegularisationMethod = str
    TpaRegularisation = str
else:
    ReferenceMethod = Literal[choices.REFERENCE_METHODS]
    ReferenceModel = Literal[choices.REFERENCE_MODELS]
    Estimator = Literal[ESTIMATORS]
    TestKind = Literal[TESTS]
    SensorQuantity = Literal[choices.SENSOR_QUANTITIES]
    RankingUnit = Literal[choices.RANKING_UNITS]
    NoisePlacement = Literal[choices.NOISE_PLACEMENTS]
    RegularisationMethod = Literal[choices.INTERFACE_REGULARISATIONS]
    TpaRegularisation = Literal[choices.TPA_REGULARISATIONS]

#: Values looked up in their table when a config is parsed (a method or noise model
#: registered there is accepted without a second list).
CouplingMethod = Annotated[str, OneOf(registry.coupling_method_names)]
NoiseMethod = Annotated[str, OneOf(registry.noise_method_names)]
NoiseModelName = Annotated[str, OneOf(lambda: choices.NOISE_MODELS)]


@dataclass(frozen=True)
class StudySection:
    """``[study]``: what the study is called and which parameter set it uses."""

    name: str = documented("study name: one folder name, the default output folder reports/<name>/")
    parameters: str | None = documented(
        "half-car parameter set (required when a half-car module is used): a shipped name "
        "(data/parameters/<name>.toml), else parameters/<name>.toml beside the config; or a "
        "TOML path",
        None,
    )
    title: str = documented("title shown in the report", "")
    overrides: dict[str, float] = documented("parameter values replacing the set's", {})


@dataclass(frozen=True)
class FrequencySection:
    """``[frequency]``: a linearly spaced axis."""

    start_hz: float = documented("first line in Hz (> 0 for free-free substructures)")
    stop_hz: float = documented("last line in Hz")
    lines: int = documented("number of lines")


@dataclass(frozen=True)
class ReportSection:
    """``[report]``: what the HTML report plots."""

    components: tuple[tuple[str, str], ...] = documented(
        "(output, input) pairs to plot (default: the driving point of each interface and "
        "one transfer path per pair of substructures); the worst component of every method "
        "is plotted too",
        (),
    )
    tolerance: float | None = documented(
        "largest relative error a method may have to pass the verdict (default 1e-6 against "
        "an analytic reference, 0.1 against a measured one)",
        None,
    )
    log_frequency: bool | None = documented(
        "logarithmic frequency axis in the plots (default: when the axis starts above 0 Hz "
        "and spans more than a decade)",
        None,
    )


@dataclass(frozen=True)
class TestRigSection:
    """``[noise.cases.test_rig]``: the simulated measurement of a ``test-rig`` case."""

    __test__ = False  # not a pytest test class, despite its name

    averages: int = documented("Welch segments (>= 2)", 16)
    overlap: float = documented("fraction of a segment shared by neighbours, 0 <= overlap < 1", 0.5)
    window: str = documented("segment window, a scipy.signal.get_window name", "hann")
    quantity: SensorQuantity = documented("what the response sensors measure", "accelerance")


@dataclass(frozen=True)
class LayoutCheck:
    """``vpt.layout_check``: the VP layout against a minimal one under test-rig noise."""

    level: float = documented("test-rig sensor noise RMS / response RMS, > 0")
    trials: int = documented("seeded simulated tests, >= 1", 20)
    seed: int = documented("seed of the simulated tests", 0)
    test_rig: TestRigSection = documented("the simulated measurement", TestRigSection())


@dataclass(frozen=True)
class NoiseCase:
    """``[[noise.cases]]``: one noise model (or composition), scanned over levels."""

    models: tuple[NoiseModelName, ...] = documented("noise models applied in order, at each level")
    levels: tuple[float, ...] = documented(
        "levels: relative std (proportional, floor, calibration) or sensor noise RMS / "
        "response RMS (test-rig)"
    )
    name: str = documented(
        "name in noise.parquet's noise_model column (default: models joined by '+')", ""
    )
    placement: NoisePlacement = documented("entries that receive noise", "all")
    substructures: tuple[str, ...] = documented("names, for placement = 'substructures'", ())
    reciprocal: bool = documented("make noisy blocks symmetric (measure i <= j only)", False)
    trials: int = documented("Monte Carlo trials of this case (0 = noise.trials)", 0)
    test_rig: TestRigSection | None = documented("test-rig settings (test-rig model only)", None)

    @property
    def label(self) -> str:
        """The case's name, or its models joined by '+'."""
        return self.name or "+".join(self.models)


@dataclass(frozen=True)
class Regularisation:
    """``regularisation``: how LM-FBS solves its interface problem (see
    :func:`pipeline.coupling.regularise.solve_interface`, whose keyword arguments the
    fields are); the same type in a config and in ``couple(..., regularisation=...)``.

    Raises
    ------
    InvalidOptionError
        A method that does not regularise.
    """

    method: RegularisationMethod = documented("pinv (weighted least squares), tsvd or tikhonov")
    rank: int | None = documented("tsvd: singular values kept (or give threshold)", None)
    threshold: float | None = documented("tsvd: keep singular values >= threshold * largest", None)
    alpha: float | None = documented(
        "tikhonov: parameter relative to the largest singular value", None
    )
    weights: tuple[float, ...] | None = documented("positive weight per compatibility row", None)

    def __post_init__(self) -> None:
        if self.method not in choices.INTERFACE_REGULARISATIONS:
            raise InvalidOptionError(
                f"regularisation method must be one of {choices.INTERFACE_REGULARISATIONS}, "
                f"got {self.method!r}; leave regularisation out for the plain solve"
            )

    @classmethod
    def of(cls, options: Regularisation | Mapping[str, Any]) -> Regularisation:
        """``options`` as a :class:`Regularisation` (a mapping of its fields is converted).

        Raises
        ------
        InvalidOptionError
            Keys that are not fields, no ``method``, or a method that does not regularise.
        """
        if isinstance(options, Regularisation):
            return options
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = [key for key in options if key not in known]
        if unknown or "method" not in options:
            raise InvalidOptionError(
                f"regularisation: expected the keys {known} (method "
                f"required), got {list(options)}; e.g. "
                "{'method': 'tsvd', 'rank': 1}"
            )
        return cls(**options)

    def options(self) -> dict[str, Any]:
        """The keyword arguments of ``solve_interface`` (and of ``couple(...,
        regularisation=...)``) that are set."""
        return {key: value for key, value in vars(self).items() if value is not None}


@dataclass(frozen=True)
class NoiseVariant:
    """``[[noise.variants]]``: a filter or an interface regularisation, on the same draws."""

    name: str = documented(
        "name in noise.parquet's variant column (default: the filter's name, "
        "else the regularisation method)",
        "",
    )
    filter: str | None = documented(
        "a pipeline.filters.FILTERS name: modal, svd, smooth, reciprocal", None
    )
    parameters: dict[str, Any] = documented("keyword parameters of the filter", {})
    substructures: tuple[str, ...] = documented("substructures filtered (default: all)", ())
    regularisation: Regularisation | None = documented(
        "regularised LM-FBS interface solve (this variant couples by lm-fbs only)", None
    )

    @property
    def label(self) -> str:
        """The variant's name, else its filter's, else its regularisation method."""
        return (
            self.name or self.filter or (self.regularisation.method if self.regularisation else "")
        )


@dataclass(frozen=True)
class NoiseComparison:
    """``[noise.comparison]``: where the report compares the variants in numbers."""

    component: tuple[str, str] | None = documented(
        "(output, input) compared (default: the first of noise.components)", None
    )
    band_hz: tuple[float, float] | None = documented("band in Hz (default: the whole axis)", None)


@dataclass(frozen=True)
class NoiseSection:
    """``[noise]``: a Monte Carlo noise-injection study (optional)."""

    seed: int = documented("root of the numpy.random.SeedSequence of every draw")
    cases: tuple[NoiseCase, ...] = documented("noise cases")
    trials: int = documented("Monte Carlo trials per case and level", 1000)
    methods: tuple[NoiseMethod, ...] = documented(
        "coupling methods compared on the same draws", registry.noise_method_names()
    )
    components: tuple[tuple[str, str], ...] = documented(
        "(output, input) pairs with statistics (default: report.components)", ()
    )
    memory_budget_mb: float = documented("bound on the Monte Carlo working arrays, MB", 1024.0)
    batch_trials: int = documented("trials coupled per batch (0 = from memory_budget_mb)", 0)
    variants: tuple[NoiseVariant, ...] = documented(
        "filters / interface regularisations run on the same draws as unfiltered coupling "
        "(variant 'none')",
        (),
    )
    comparison: NoiseComparison = documented(
        "component and band in which the report compares the variants", NoiseComparison()
    )


@dataclass(frozen=True)
class RankingSection:
    """``[uncertainty.ranking]``: which coupled entries and band rank the measurements."""

    components: tuple[tuple[str, str], ...] = documented(
        "(output, input) coupled entries whose variance is split (default: report.components)", ()
    )
    band_hz: tuple[float, float] | None = documented("band in Hz (default: the whole axis)", None)
    by: RankingUnit = documented(
        "rank single measured entries, or runs (every output of one input)", "entry"
    )


@dataclass(frozen=True)
class CoverageSection:
    """``[uncertainty.coverage]``: the simulated-rig check of the study's 95 % bands."""

    seed: int = documented("seed of the simulated tests")
    trials: int = documented("simulated tests of every test-rig substructure (>= 100)", 500)


@dataclass(frozen=True)
class UncertaintySection:
    """``[uncertainty]``: ranking and coverage check of the propagated uncertainty."""

    ranking: RankingSection = documented("measurements to repeat", RankingSection())
    coverage: CoverageSection | None = documented(
        "coverage check on the simulated test rig (test-rig substructures only)", None
    )
    max_relative_std: float = documented(
        "relative std of a coupled value above which its band is declared not valid", 0.3
    )


@dataclass(frozen=True)
class ComputeSection:
    """``[compute]``: where the tasks of a noise study (and of each sweep point) run."""

    scheduler: str = documented(
        "'local' (in-process, Dask not needed), 'tcp://host:port' (a running Dask scheduler) "
        "or 'local-cluster:N' (start N Dask worker processes for this run); the --scheduler "
        "option of grcfbs run overrides it",
        "local",
    )
    chunk_lines: int = documented(
        "frequency lines per task (0 = from noise.memory_budget_mb); results do not depend "
        "on it, but each chunk draws the 512-line noise streams its lines touch (noise that "
        "spans the axis, floor and test-rig, whole)",
        0,
    )
    threads: int = documented(
        "threads per task on the 'local' scheduler (0 = every core this process may use); "
        "Dask workers run their tasks on one thread each; results do not depend on it",
        0,
    )
    retries: int = documented(
        "times Dask reruns a task that raised (a task on a worker that died "
        "is rescheduled without counting)",
        2,
    )
    connect_timeout_s: float = documented("seconds to wait for the scheduler to answer", 10.0)
    worker_wait_s: float = documented(
        "seconds the run waits while the cluster has no worker before it fails", 60.0
    )


@dataclass(frozen=True)
class SweepSection:
    """``[sweep]``: one study per value of one parameter (optional)."""

    parameter: str = documented(
        "the varied config key: a path such as 'study.overrides.K_sf', "
        "'noise.cases[0].levels[0]' or 'noise.cases[1].test_rig.averages'; short forms: a "
        "parameter-set name ('K_sf', 'm_d') means study.overrides.<name>, 'noise.level' sets "
        "the levels of every noise case"
    )
    values: tuple[float, ...] = documented("the values, one full study each")


@dataclass(frozen=True)
class Compliance:
    """``[[coupling.compliance]]``: a bushing on one interface pair."""

    pair: tuple[str, str] = documented("the interface pair [dof_a, dof_b]")
    stiffness: float = documented("K in N/m")
    damping: float = documented("C in N s/m", 0.0)
    mass: float = documented("M in kg", 0.0)


@dataclass(frozen=True)
class CouplingSection:
    """``[coupling]``: interfaces and methods."""

    interfaces: tuple[tuple[str, str], ...] = documented("pairs [dof_a, dof_b] made compatible")
    methods: tuple[CouplingMethod, ...] = documented(
        "coupling methods", (registry.LM_FBS, registry.JETMUNDSEN)
    )
    remove_dummy_mass: bool = documented("decouple the dummy mass m_d at the interface", True)
    compliance: tuple[Compliance, ...] = documented("flexible interface pairs", ())
    regularisation: Regularisation | None = documented(
        "opt-in regularised interface solve of the lm-fbs result (Jetmundsen's eq. 10 "
        "has none: leave jetmundsen out of methods)",
        None,
    )


@dataclass(frozen=True)
class TpaSection:
    """``[tpa]``: blocked forces of an active source measured in situ, predicted on the
    study's coupled assembly (:mod:`pipeline.tpa`)."""

    assembly: dict[str, Any] = documented(
        "the source on its test receiver: a source table {file = ..., kind = ...} (the file "
        "keys of a substructure), inputs the interface, outputs the indicators and "
        "validation channels"
    )
    responses: str = documented(
        "operational responses on it: a spectra file (tidy CSV or "
        "Parquet: frequency_hz, output, real, imag[, case]; UFF 58 "
        "spectra)"
    )
    interface: tuple[str, ...] = documented(
        "the source's interface DoFs (blocked forces act there)"
    )
    indicators: tuple[str, ...] = documented(
        "response channels the forces are solved from (at least as many as interface)"
    )
    responses_read: dict[str, Any] = documented(
        "options of the spectra reader (kind, units, delimiter)", {}
    )
    validation: tuple[str, ...] = documented(
        "on-board validation channels, left out of the solve", ()
    )
    targets: tuple[str, ...] = documented("DoFs predicted on the study's coupled assembly", ())
    regularisation: TpaRegularisation = documented(
        "none (least squares), tsvd (rank), tikhonov (alpha) or auto (from the "
        "measurement's uncertainty)",
        "none",
    )
    rank: int | None = documented("tsvd: singular values kept", None)
    alpha: float | None = documented("tikhonov: alpha relative to the largest singular value", None)


@dataclass(frozen=True)
class JointSection:
    """``[[joints]]``: a joint identified from the parts and a measured assembly."""

    pair: tuple[str, str] = documented("the joint [dof_a, dof_b]; the [coupling] pairs are rigid")
    assembly: dict[str, Any] = documented(
        "the measured assembly with the joint: a source table {file = ..., kind = ...}"
    )
    band_hz: tuple[float, float] | None = documented("fit band, Hz (default: every line)", None)
    mass: bool = documented("also fit a mass M in k = K + j w C - w^2 M", False)


#: The optional analyses of a study, each a section of the file (its key, parsed as its
#: hint) run after coupling by :data:`pipeline.analyses.ANALYSES` under the same key.
ANALYSIS_SECTIONS: dict[str, Section] = {
    "tpa": Section(TpaSection, "blocked-force TPA of an active source (optional)"),
    "joints": Section(
        tuple[JointSection, ...], "joints identified from measured assemblies (optional)"
    ),
}


def analysis_sections() -> Mapping[str, Section]:
    """:data:`ANALYSIS_SECTIONS` as it is now (for the parser)."""
    return ANALYSIS_SECTIONS

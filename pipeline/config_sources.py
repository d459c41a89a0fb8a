"""The study config's sources: substructures (a model, files or time data), the
measured reference's file keys, virtual points and a substructure's uncertainty.
A model type's own keys are :mod:`pipeline.config_models`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pipeline import choices
from pipeline.config_models import model_type_names, model_types
from pipeline.config_parse import OneOf, documented, keys_of
from pipeline.config_sections import (
    Estimator,
    LayoutCheck,
    ReferenceMethod,
    ReferenceModel,
    SensorQuantity,
    TestKind,
)
from pipeline.kinds import Kind

FrfKind = Kind
# Allowed values from their tables, for the config parser; str to mypy (as in config_sections).
if TYPE_CHECKING:
    UncertaintySource = str
    ReferenceEvaluation = str
else:
    UncertaintySource = Literal[choices.UNCERTAINTY_SOURCES]
    ReferenceEvaluation = Literal[("auto", *choices.REFERENCE_EVALUATIONS)]
#: A substructure's model type, looked up in its table when a config is parsed.
ModelName = Annotated[str, OneOf(model_type_names)]


@dataclass(frozen=True)
class VirtualPoints:
    """``vpt``: a file substructure coupled at virtual points (:mod:`pipeline.vpt`)."""

    channels: str = documented("channel table (.csv .parquet .xlsx), one row per FRF output")
    impacts: str = documented("impact table: one row per FRF input")
    points: str | tuple[str, ...] = documented(
        "VP table, or pyFBS's two (VP channels, VP references)"
    )
    weights: dict[str, float] = documented("weight >= 0 per channel/impact label (default 1)", {})
    label_column: str = documented("table column of the FRF DoF label (after rename)", "Name")
    pass_through: tuple[str, ...] = documented(
        "FRF outputs/inputs without a table row, passed through unchanged (any other FRF DoF "
        "without a row is refused)",
        (),
    )
    extra_columns: tuple[str, ...] = documented(
        "table columns besides pyFBS's ten, ignored (any other column is refused)", ()
    )
    node_offset: int = documented(
        "added to every VP number in its DoF labels (100: VP 1 is '101:+X'), so that two "
        "substructures both numbering their VPs 1, 2, 3 do not clash",
        0,
    )
    outlier_limit: float = documented(
        "flag and warn a channel/impact whose misfit, predicted from its VP's other rows, is "
        "more than this many times their noise level (> 1; 0: never)",
        3.0,
    )
    misfit_floor: float = documented(
        "relative misfit at or below which nothing is flagged (round-off of exact data)", 1e-10
    )
    threshold: float = documented(
        "also warn when a VP's band overall consistency is below this: an absolute floor "
        "(0: never; before the outlier test it was the only check, default 0.9)",
        0.0,
    )
    rename: dict[str, str] = documented("VP DoF label -> study label, after the transformation", {})
    layout_check: LayoutCheck | None = documented("over-determined vs. minimal layout", None)


@dataclass(frozen=True)
class TimeSource:
    """``time = {...}``: the FRF estimated from a test's time data (``estimate_frf``)."""

    file: str | None = documented(
        "time-data file relative to the config: UFF 58 time records "
        "(.uff .unv .ufb), CSV (.csv .txt) or NI TDMS (.tdms)",
        None,
    )
    files: tuple[str, ...] = documented(
        "instead of file: one time-data file per excitation (a "
        "roving hammer), each estimated, the FRF columns joined",
        (),
    )
    excitation: tuple[str, ...] = documented(
        "the force channels (the FRF's inputs); default every force channel", ()
    )
    estimator: Estimator = documented("H1, H2 or Hv", "H1")
    test: TestKind = documented("random (Welch segments) or impact (each record a hit)", "random")
    window: str = documented("random test: segment window (scipy.signal.get_window)", "hann")
    nperseg: int = documented("random test: samples per segment (0: 8 segments per record)", 0)
    overlap: float = documented("random test: share of a segment shared with the next", 0.5)
    impact: dict[str, Any] = documented(
        "impact test: ImpactOptions (force_window_s, decay, double_hit_share, ranges, reject)", {}
    )
    read: dict[str, Any] = documented(
        "options of the time-data reader (units, delimiter, encoding)", {}
    )


@dataclass(frozen=True)
class FileSource:
    """The keys that read an FRF file (a substructure's or a measured reference's)."""

    file: str | None = documented(
        "FRF file (.uff .unv .ufb .csv .txt .parquet) relative to the "
        "config, e.g. a test-rig measurement",
        None,
    )
    files: dict[str, tuple[str, str]] = documented(
        "one-file-per-FRF CSV export: {file = [output, input]}, read by "
        "pipeline.io.csv.read_csv_files",
        {},
    )
    time: TimeSource | None = documented(
        "FRFs estimated from a time-data file (instead of file or files)", None
    )
    read: dict[str, Any] = documented(
        "options of the file's reader, by their own names (read_csv: delimiter, encoding, "
        "skiprows, header, decimal, values, dofs, frequency, units, kind, layout; read_uff: "
        "kind, dof_labels, units_file; read_parquet: kind)",
        {},
    )
    rename: dict[str, str] = documented(
        "DoF label mapping, module or file label -> study label", {}
    )
    kind: FrfKind | None = documented("file: what its data is, when the file does not say", None)
    units: str | None = documented(
        "CSV file: unit of its values, e.g. 'g/N' (converted to SI)", None
    )
    resample: bool = documented(
        "file: interpolate onto [frequency] instead of requiring the file's axis", False
    )
    vpt: VirtualPoints | None = documented(
        "file: transform the FRF to virtual points (after reading, resampling and conversion "
        "to receptance); interfaces then name VP DoFs '<vp>:+X' .. '<vp>:+RZ'",
        None,
    )


@dataclass(frozen=True)
class SubstructureUncertainty:
    """``uncertainty`` of a substructure: where the per-line uncertainty of its FRF comes
    from (see :mod:`pipeline.uncertainty.estimate`)."""

    source: UncertaintySource = documented(
        "coherence (the file's coherence records or columns and the number of averages), "
        "repeats (the mean of the file and uncertainty.files), std (a std column of a "
        "tidy CSV or Parquet file) or test-rig (an analytic model measured by the "
        "simulated test rig inside the study)"
    )
    averages: int | None = documented("coherence, test-rig: Welch segments per entry", None)
    overlap: float = documented("coherence, test-rig: share of a segment overlapping the next", 0.5)
    window: str = documented(
        "coherence, test-rig: segment window (scipy.signal.get_window)", "hann"
    )
    files: tuple[str, ...] = documented(
        "repeats: further files measuring the same entries, read like the substructure's file", ()
    )
    level: float | None = documented("test-rig: sensor noise RMS / response RMS", None)
    seed: int | None = documented("test-rig: seed of the simulated measurement", None)
    quantity: SensorQuantity = documented(
        "test-rig: what the response sensors measure", "accelerance"
    )


@dataclass(frozen=True, kw_only=True)
class Substructure(FileSource):
    """``[[substructures]]``: one subsystem, from a model (``model``) or FRF files."""

    name: str = documented("substructure name")
    model: ModelName | None = documented(
        "model type: a half-car module, lumped, matrices, modal or semm (give model, file, "
        "files or time)",
        None,
    )
    options: Any = keys_of(
        "model",
        model_types,
        "the model type's own keys (pipeline.config_models), given in the entry itself",
    )
    uncertainty: SubstructureUncertainty | None = documented(
        "per-line uncertainty of the FRF, propagated to the lm-fbs result (without it an "
        "analytic substructure is exact)",
        None,
    )
    remove: bool = documented(
        "decouple it (e.g. a fixture measured with the assembly): its "
        "receptance enters negated, -Y; pairs: [assembly DoF, its DoF]",
        False,
    )


@dataclass(frozen=True, kw_only=True)
class ReferenceSection(FileSource):
    """``[reference]``: what the coupled results are validated against (optional)."""

    model: ReferenceModel | None = documented(
        "half-car (the paper's 4-DoF model) or assembled (the primal assembly of the analytic "
        "substructures, removed ones subtracted); or give file/files: a measured assembly",
        None,
    )
    methods: tuple[ReferenceMethod, ...] = documented(
        "reference methods", ("direct", "determinant", "modal-complex", "modal-real")
    )
    modal_modes: int = documented("modes kept in modal superposition (0 = all)", 0)
    evaluation: ReferenceEvaluation = documented(
        "assembled, with a matrix model over 200 DoFs (a sparse assembly, solved at the "
        "study's DoFs only): direct (sparse solve per line, exact) or modal (as many modes "
        "as the modal substructures keep, plus the static residual); auto: modal when a "
        "substructure is evaluated modally",
        "auto",
    )
    common_dofs: bool = documented(
        "measured: compare on the DoFs it shares with the coupled result, leaving its "
        "others out (instead of mapping them with rename)",
        False,
    )

"""Every fixed set of option values, defined once.

The config's allowed values (its ``Literal`` types, :mod:`pipeline.config_sections`,
:mod:`pipeline.config_sources`), the command line's ``choices`` (:mod:`pipeline.cli`)
and the checks of the modules that implement them are built from these tables, so a
new value is added here and in its implementation, never in a third list
(``tests/test_architecture.py`` refuses a config ``Literal`` or a CLI choice written out
as strings). The coupling methods have their own table with their capabilities
(:mod:`pipeline.registry`); FRF kinds live in :mod:`pipeline.kinds`, time-data
estimators and tests in :mod:`pipeline.timedata`.
"""

from __future__ import annotations

#: Exact solutions of an analytic reference assembly (:data:`pipeline.reference.SOLVERS`).
REFERENCE_METHODS: tuple[str, ...] = ("direct", "determinant", "modal-complex", "modal-real")
#: ``[reference] model``: the paper's whole car, or the primal assembly of the substructures
#: (:data:`pipeline.plan_reference.REFERENCE_MODELS`).
REFERENCE_MODELS: tuple[str, ...] = ("half-car", "assembled")
#: The paper's analytic modules (:data:`pipeline.models.half_car.MODULES`).
HALF_CAR_MODULES: tuple[str, ...] = (
    "half-car-body",
    "half-car-suspension",
    "half-car-front-suspension",
    "half-car-rear-suspension",
    "half-car",
)
#: How a matrix model's FRF is evaluated (:class:`pipeline.models.matrices.Evaluation`).
MATRIX_EVALUATIONS: tuple[str, ...] = ("direct", "modal", "craig-bampton")
#: Noise models of the noise study (:data:`pipeline.noise.models.MODEL_CLASSES`).
NOISE_MODELS: tuple[str, ...] = ("proportional", "floor", "calibration", "test-rig")
#: Where noise is put (:data:`pipeline.noise.perturbation.PLACEMENTS`).
NOISE_PLACEMENTS: tuple[str, ...] = ("all", "interface", "internal", "substructures")
#: The noise ``grcfbs synth`` writes into FRF files (:mod:`pipeline.synth`).
SYNTH_NOISE_MODELS: tuple[str, ...] = ("proportional", "test-rig")
#: Fixed interface regularisations of LM-FBS (:mod:`pipeline.coupling.regularise`).
INTERFACE_REGULARISATIONS: tuple[str, ...] = ("pinv", "tsvd", "tikhonov")
#: Where a substructure's measured uncertainty comes from (:mod:`pipeline.uncertainty`).
UNCERTAINTY_SOURCES: tuple[str, ...] = ("coherence", "repeats", "std", "test-rig")
#: SEMM variants (:mod:`pipeline.semm`) and the truncation rules of its pseudo-inverses.
SEMM_VARIANTS: tuple[str, ...] = ("basic", "extended", "fully-extended")
SEMM_TRUNCATIONS: tuple[str, ...] = ("auto", "none", "rank", "tikhonov")
#: Blocked-force solves (:mod:`pipeline.tpa.solve`).
TPA_REGULARISATIONS: tuple[str, ...] = ("none", "tsvd", "tikhonov", "auto")
#: What a simulated test rig's response sensors measure (:class:`pipeline.noise.TestRig`).
SENSOR_QUANTITIES: tuple[str, ...] = ("accelerance", "receptance")
#: What the uncertainty ranking ranks: single measured entries or whole runs.
RANKING_UNITS: tuple[str, ...] = ("entry", "run")
#: The DoFs a matrix model's FRF is produced on (besides a list of DoFs).
MATRIX_RESPONSES: tuple[str, ...] = ("auto", "all", "needed")
#: How a sparse assembled reference is solved.
REFERENCE_EVALUATIONS: tuple[str, ...] = ("direct", "modal")
#: UFF ordinate precisions (:mod:`pipeline.io.uff_write`).
PRECISIONS: tuple[str, ...] = ("double", "single")

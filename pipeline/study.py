"""Run a study from its config: build -> couple -> reference -> compare -> report.

The runner above the config layer, the results and the report:
:func:`pipeline.plan.prepare` checks everything that can be checked before any
computation and raises one :class:`ConfigError` listing every problem; :func:`run`
computes a :class:`~pipeline.results.StudyResult`; :func:`write_outputs` renders the
report and writes ``report.html``, ``frf.parquet`` and ``summary.json`` all-or-nothing;
:func:`run_study` does all three.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from pipeline import registry
from pipeline.analyses import ANALYSES, Coupled
from pipeline.compare import peaks, relative_error
from pipeline.compute import Backend, open_backend
from pipeline.config import StudyConfig, load_config
from pipeline.coupling import couple, decouple, point_masses
from pipeline.coupling.assembly import Assembly
from pipeline.decoupling import signed
from pipeline.frf import FRF
from pipeline.models.lumped import LumpedModel
from pipeline.models.matrices import MatrixModel
from pipeline.noise.problem import noise_problem
from pipeline.noise.study import noise_table, run_noise_study
from pipeline.outputs import NOISE_FILE, refuse_existing, timed, write_run
from pipeline.plan import Plan, Source, prepare, reference_methods
from pipeline.reference import Modes, solve
from pipeline.reference import modes as assembly_modes
from pipeline.report.findings import add_findings
from pipeline.report.validation import build_report
from pipeline.results import StudyResult, frf_table, summary
from pipeline.uncertainty.study import measure_substructures, study_uncertainty
from pipeline.vpt.substructure import layout_checks, layout_plans

if TYPE_CHECKING:
    from pipeline.uncertainty.estimate import MeasuredFRF


def _remove_dummy_mass(frf: FRF, plan: Plan) -> FRF:
    """Decouple the point masses m_d at the retained labels of their interface DoFs."""
    retained = {b: a for a, b in plan.config.coupling.interfaces}
    retained.update({a: a for a, _ in plan.config.coupling.interfaces})
    sites = [retained.get(dof, dof) for dof in plan.dummy_mass_dofs]
    assert plan.parameters is not None  # the dummy mass sits on half-car modules
    masses = point_masses(
        frf.frequency, {f"dummy@{s}": plan.parameters.m_d for s in sites}, name="dummy masses"
    )
    return decouple(frf, masses, [(s, f"dummy@{s}") for s in sites])


def _references(
    plan: Plan, timings: dict[str, float], backend: Backend | None
) -> tuple[dict[str, FRF], Modes | None]:
    """The analytic reference methods (or the measured assembly) and the assembly's modes
    (none for a sparse assembly, whose modes would need an eigen-solve of their own)."""
    section = plan.config.reference
    with timed(timings, "reference"):
        if plan.measured is not None:
            return {"measured": plan.measured.receptance}, None
        if plan.truth is None:
            return {}, None
        assert section is not None  # an analytic reference is a [reference] section
        n_modes = section.modal_modes or None
        references = {"direct": solve(plan.truth, "direct", plan.frequency, backend=backend)}
        for method in reference_methods(plan):
            if method != "direct":
                references[method] = solve(plan.truth, method, plan.frequency, n_modes=n_modes)
        # a subtracted part's coordinates add its fixed-interface modes: no modes then
        dense = not (plan.removed or plan.truth.sparse)
        # a dense assembly is a lumped model (a matrix model only when sparse)
        return references, assembly_modes(cast(LumpedModel, plan.truth.model)) if dense else None


def _receptance(source: Source, frequency: np.ndarray, backend: Backend | None) -> FRF:
    """A substructure's receptance on the study's axis (a matrix model's lines on
    ``backend``)."""
    if isinstance(source, MatrixModel):
        return source.frf(frequency, backend=backend, progress=getattr(backend, "progress", False))
    return source.frf(frequency)


def _couple(
    plan: Plan, frfs: list[FRF], exact: FRF | None, timings: dict[str, float]
) -> tuple[dict[str, FRF], dict[str, float]]:
    config = plan.config
    outputs, inputs = plan.sides
    regularisation = (
        None if config.coupling.regularisation is None else config.coupling.regularisation.options()
    )
    has_dummy = (
        plan.parameters is not None and plan.parameters.m_d > 0 and bool(plan.dummy_mass_dofs)
    )
    coupled, dummy_error = {}, {}
    frfs = signed(frfs, config)
    with timed(timings, "couple"):
        for method in config.coupling.methods:
            result = couple(
                frfs,
                config.coupling.interfaces,
                method=method,
                outputs=outputs,
                inputs=inputs,
                bushings=plan.bushings or None,
                regularisation=regularisation,
            ).select(outputs, inputs)
            if has_dummy and config.coupling.remove_dummy_mass:
                if exact is not None:
                    dummy_error[method] = float(relative_error(result, exact).max())
                result = _remove_dummy_mass(result, plan)
            coupled[method] = FRF(
                plan.frequency,
                result.values,
                result.outputs,
                result.inputs,
                name=method,
                metadata=result.metadata,
            )
    return coupled, dummy_error


def run(plan: Plan, *, backend: Backend | None = None) -> StudyResult:
    """Compute every coupled and reference FRF and their errors against the reference.

    Substructures with an uncertainty are coupled as measured (a test-rig substructure:
    its simulated measurement), and the lm-fbs result gets its first-order std.  A
    substructure with ``vpt.layout_check`` gets its layout check.  Removed substructures
    (``remove = true``) are coupled with their receptance negated.

    The noise study's tasks run on ``backend`` (default: in this process).  Its
    exact curve is the analytic reference where there is one, else the coupling
    (lm-fbs, or the first method) of the noise-free inputs.
    """
    config = plan.config
    timings: dict[str, float] = {}
    with timed(timings, "build"):
        frfs = [_receptance(model, plan.frequency, backend) for model in plan.substructures]
    clean, parts = frfs, frfs
    measured: tuple[MeasuredFRF, ...] = ()
    if plan.uncertainty is not None:
        with timed(timings, "measure"):
            measured = measure_substructures(plan.uncertainty, frfs)
            frfs = [m.frf for m in measured]
    references, modes = _references(plan, timings, backend)
    exact = references.get(plan.reference) if plan.reference else None
    coupled, dummy_error = _couple(plan, frfs, exact, timings)
    layouts = {}
    if layout_plans(plan.substructures):
        with timed(timings, "layout check"):
            layouts = layout_checks(
                plan.substructures, clean, config.coupling, plan.sides, plan.bushings or None
            )
    uncertainty = None
    if plan.uncertainty is not None:
        with timed(timings, "uncertainty"):
            uncertainty = study_uncertainty(
                plan.uncertainty,
                clean,
                measured,
                config.coupling.interfaces,
                plan.dofs,
                plan.bushings or None,
            )
    with timed(timings, "compare"):
        errors = (
            {}
            if exact is None
            else {
                name: relative_error(frf, exact)
                for name, frf in {**coupled, **references}.items()
                if name != "measured"
            }
        )
    noise = None
    if config.noise is not None:
        with timed(timings, "noise"):
            curve = (
                exact
                if plan.truth is not None
                else coupled.get(registry.LM_FBS, next(iter(coupled.values())))
            )
            assert curve is not None  # an analytic reference has its direct solution
            assembly = Assembly.of(frfs, config.coupling.interfaces, plan.bushings or None)
            problem = noise_problem(assembly, curve, config.noise, plan.components)
            resonances = (
                modes.undamped_hz
                if modes is not None
                else peaks(curve.frequency, curve.component(*plan.components[0]))[0]
            )
            noise = run_noise_study(
                problem,
                config.noise,
                resonances,
                backend=backend,
                chunk_lines=config.compute.chunk_lines,
            )
    analyses = {}
    after = Coupled(coupled, parts, tuple(config.coupling.interfaces))
    for key, inputs in plan.analyses.items():
        with timed(timings, key):
            analyses[key] = ANALYSES[key].run(inputs, after)
    return StudyResult(
        plan,
        coupled,
        references,
        errors,
        modes,
        dummy_error,
        timings,
        noise,
        uncertainty,
        layouts,
        analyses,
    )


def write_outputs(result: StudyResult, out_dir: Path, *, overwrite: bool = False) -> list[Path]:
    """Write report, Parquet tables and summary of a study into ``out_dir``, all or nothing."""
    refuse_existing(out_dir, overwrite)
    with timed(result.timings, "report"):
        report_html = build_report(result).render().encode("utf-8")
    tables = {"frf.parquet": frf_table(result)}
    if result.noise is not None:
        tables[NOISE_FILE] = noise_table(result.noise)
    tables |= {ANALYSES[key].file: ANALYSES[key].table(r) for key, r in result.analyses.items()}
    document = summary(result)
    add_findings(document, result.noise)
    return write_run(out_dir, report_html, tables, document, result.timings, overwrite=overwrite)


def run_study(
    config: StudyConfig | str | Path, out: str | Path | None = None, *, overwrite: bool = False
) -> StudyResult:
    """Validate, run and (with ``out``) write a study.

    Parameters
    ----------
    config : StudyConfig, str or Path
        A parsed config or the path of a study TOML.
    out : str or Path, optional
        Folder to write ``report.html``, ``frf.parquet`` and ``summary.json``
        (and ``noise.parquet``) into; nothing is written without it.
    overwrite : bool
        Replace the outputs of a previous run in ``out``.

    Returns
    -------
    StudyResult
        Coupled and reference FRFs, errors, modes and the noise study.

    Raises
    ------
    ConfigError
        Every problem of the config (nothing is computed or written), or when
        ``out`` holds a previous run and ``overwrite`` is false.

    Examples
    --------
    The shipped machine-frame-floor example (``lumped_chain.toml`` of the ``data/``
    folder, found by :func:`pipeline.resources.data_path`), written to a temporary folder:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import pipeline
    >>> from pipeline.resources import data_path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     result = pipeline.run_study(data_path("lumped_chain.toml"), Path(tmp) / "run")
    ...     written = sorted(path.name for path in (Path(tmp) / "run").iterdir())
    >>> written
    ['frf.parquet', 'report.html', 'summary.json']
    >>> sorted(result.coupled), result.plan.reference
    (['jetmundsen', 'lm-fbs'], 'direct')
    >>> bool(result.errors["lm-fbs"].max() < 1e-9)  # coupled = assembled to rounding
    True
    """
    config = config if isinstance(config, StudyConfig) else load_config(config)
    plan = prepare(config)
    if out is not None:
        refuse_existing(Path(out), overwrite)
    with open_backend(config.compute) as backend:
        result = run(plan, backend=backend)
    if out is not None:
        write_outputs(result, Path(out), overwrite=overwrite)
    return result

"""The validation report of a study: verdict, substructures, modes, FRF overlays, errors,
provenance."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from pipeline.config import StudyConfig, describe
from pipeline.report.builder import Report
from pipeline.report.interactive import error_plot, frf_plot, use_log_frequency
from pipeline.report.modules import add_substructures
from pipeline.report.noise import add_noise_section, noise_verdict
from pipeline.report.semm import add_semm
from pipeline.report.tpa import add_joints, add_tpa
from pipeline.report.uncertainty import add_uncertainty_section, band_caption, with_band
from pipeline.report.virtual_points import add_virtual_points
from pipeline.report.warnings_box import add_warnings_box
from pipeline.results import (
    StudyResult,
    component_peaks,
    matrix_models,
    truncations,
    verdict,
    versions,
    worst,
)
from pipeline.warnings_log import collected

if TYPE_CHECKING:
    from pipeline.plan import Plan

#: How the report names each reference (a decoupling study's file is what remains).
REFERENCE_NAMES = {
    "direct": "the direct solution",
    "measured": "the measured assembly",
    "measured-remaining": "the measured remaining part",
}


def reference_name(plan: Plan) -> str:
    """How the report names the plan's reference."""
    assert plan.reference is not None  # named for a plan with a reference only
    removed = plan.reference == "measured" and plan.removed
    return REFERENCE_NAMES["measured-remaining" if removed else plan.reference]


def build_report(result: StudyResult) -> Report:
    """Assemble the HTML report of a finished study: every section of :data:`SECTIONS`."""
    plan = result.plan
    config = plan.config
    parameters = (
        f", parameter set '{config.study.parameters}'" if plan.parameters is not None else ""
    )
    report = Report(
        config.study.title or config.study.name,
        f"study '{config.study.name}'{parameters}, {plan.frequency.size} lines "
        f"{plan.frequency[0]:g}-{plan.frequency[-1]:g} Hz",
    )
    for add_section in SECTIONS:
        add_section(report, result)
    return report


def _parameters(report: Report, result: StudyResult) -> None:
    """The half-car parameter set, when the study uses one."""
    plan = result.plan
    if plan.parameters is not None:
        assert plan.parameter_file is not None  # parameters are read from their file
        report.section("Parameters").add_table(
            ["name", "value", "unit", "description"],
            plan.parameters.table(),
            caption=f"from {plan.parameter_file.name}",
        )


def _uncertainty(report: Report, result: StudyResult) -> None:
    if result.uncertainty is not None:
        add_uncertainty_section(report, result.uncertainty, result.plan.components)


def _noise(report: Report, result: StudyResult) -> None:
    if result.noise is not None:
        add_noise_section(report, result.noise)


def _verdict(report: Report, result: StudyResult) -> None:
    """What validates the results and the largest error of each method."""
    plan = result.plan
    report.section("Verdict")
    if plan.reference is None:
        report.add_text(
            "Nothing validates these results: the study has no [reference] "
            '(give reference.model = "assembled" for analytic substructures, or '
            "reference.file for a measured assembly). The coupling methods are "
            "compared with each other instead."
        )
        first = next(iter(result.coupled))
        rows = [
            (name, w["max_relative_error"], w["component"], w["frequency_hz"])
            for name, w in worst(result.differences(), result.coupled[first]).items()
        ]
        report.add_table(
            ["method", f"max relative difference to {first}", "component", "at [Hz]"],
            rows,
            caption=f"relative to each component's largest {first} magnitude",
        )
        return
    found = verdict(result)
    assert found is not None  # the plan has a reference
    failed = [
        name
        for name, entry in found["methods"].items()
        if entry["kind"] == "coupled" and not entry["passed"]
    ]
    report.add_text(
        f"Reference: {reference_name(plan)} (method "
        f"'{plan.reference}' in frf.parquet). Tolerance: relative error "
        f"{found['tolerance']:g} ([report] tolerance). "
        + (
            f"Coupled methods above it: {', '.join(failed)}."
            if failed
            else "Every coupled method is within it."
        )
    )
    report.add_table(
        ["method", "kind", "max relative error", "worst component", "at [Hz]", "verdict"],
        [
            (
                name,
                e["kind"],
                e["max_relative_error"],
                e["component"],
                e["frequency_hz"],
                "pass" if e["passed"] else "FAIL",
            )
            for name, e in found["methods"].items()
        ],
        caption="each method against the reference, relative to each "
        "component's largest reference magnitude",
    )
    if found["natural_frequencies_hz"]:
        report.add_text(
            "Natural frequencies of the assembly (undamped): "
            + ", ".join(f"{f:.4g} Hz" for f in found["natural_frequencies_hz"])
            + "."
        )
    if result.noise is not None:
        report.add_list(noise_verdict(result.noise))
    for name, cut in truncations(plan).items():
        report.add_text(
            f"Substructure {name!r} is a modal synthesis of {cut['modes']} of its "
            f"{cut['dofs']} modes: the errors include the truncation."
        )
    for name, facts in matrix_models(plan).items():
        report.add_text(matrix_model_sentence(name, facts))


def matrix_model_sentence(name: str, facts: dict) -> str:
    """How a matrix model's FRF was evaluated, and the modal path's error bound."""
    text = (
        f"Matrix model {name!r}: {facts['dofs']} DoFs, FRF on {facts['responses']} of "
        f"them, {facts['evaluation']} path"
    )
    if "modes" in facts:
        text += f", {facts['modes']} modes up to {facts['highest_mode_hz']:.4g} Hz"
    bound = facts.get("error_bound")
    if bound and bound["relative_to_peak_below_fifth"] is not None:
        text += (
            f", residual added: its truncation error is bounded by "
            f"{bound['relative_to_peak_below_fifth']:.2g} of each entry's peak below "
            f"{facts['highest_mode_hz'] / 5:.4g} Hz (1/5 of the highest mode; a "
            "coupled result may amplify it near its resonances)"
        )
    elif bound:
        text += (
            ", residual added; no line lies below 1/5 of the highest kept mode, so no "
            "error bound holds: keep more modes (modes_below_hz)"
        )
    elif facts["evaluation"] == "modal":
        text += ", no residual: the truncated modes' flexibility is missing"
    return text + "."


def _modes(report: Report, result: StudyResult) -> None:
    modes = result.modes
    if modes is not None:
        rows = [
            (
                r + 1,
                float(modes.undamped_hz[r]),
                float(modes.damped_hz[r]),
                float(modes.damping_ratio[r]),
            )
            for r in range(min(modes.undamped_hz.size, modes.damped_hz.size))
        ]
        report.section("Natural frequencies").add_table(
            ["mode", "undamped [Hz]", "damped [Hz]", "damping ratio [-]"],
            rows,
            caption="eigenvalues of the directly assembled model",
        )
    else:
        report.section("Resonances")
    report.add_table(
        ["component", "peaks [Hz]", "anti-resonances [Hz]"],
        [
            (
                name,
                ", ".join(f"{f:.3f}" for f in v["peaks_hz"]) or "-",
                ", ".join(f"{f:.3f}" for f in v["anti_resonances_hz"]) or "-",
            )
            for name, v in component_peaks(result).items()
        ],
        caption="extrema of |H| of the reference FRF (3 dB prominence); damped peaks sit "
        "below the undamped natural frequencies",
    )


def _frf_figures(report: Report, result: StudyResult) -> None:
    report.section("Receptance components")
    reference = result.plan.reference
    report.add_text(
        (
            "Every method overlaid on " + reference_name(result.plan) + ". "
            if reference
            else "Every coupling method overlaid. "
        )
        + "Coupled methods use only the free-free subsystem FRFs"
        + (
            "; modal-real neglects the non-proportional part of the damping."
            if "modal-real" in result.references
            else "."
        )
    )
    frequency = result.plan.frequency
    log_frequency = use_log_frequency(frequency, result.plan.config.report.log_frequency)
    marks = _mode_marks(result)
    for out, inp in _plotted_components(result):
        curves = {
            name: frf.component(out, inp)
            for name, frf in result.methods.items()
            if out in frf.outputs and inp in frf.inputs
        }
        name = f"H({out},{inp})"
        plot = frf_plot(
            frequency,
            curves,
            f"{name}: response {out}, force {inp}",
            log_frequency=log_frequency,
            marks=marks,
        )
        caption = f"{name} = {out}/{inp} magnitude and phase, all methods" + (
            "; dashed lines: undamped natural frequencies" if marks else ""
        )
        if result.uncertainty is not None:
            plot = with_band(plot, result.uncertainty, out, inp)
            caption += band_caption(result.uncertainty, out, inp)
        report.add_plot(plot, caption)


def _plotted_components(result: StudyResult) -> list[tuple[str, str]]:
    """The configured components, then the worst component of every method not among them."""
    components = list(result.plan.components)
    errors = result.errors if result.exact is not None else result.differences()
    reference = result.exact if result.exact is not None else next(iter(result.coupled.values()))
    for entry in worst(errors, reference).values():
        if (entry["output"], entry["input"]) not in components:
            components.append((entry["output"], entry["input"]))
    return components


def _mode_marks(result: StudyResult) -> list[tuple[float, str]]:
    """The assembly's undamped natural frequencies, where an analytic reference has them."""
    modes = result.modes.undamped_hz if result.modes is not None else ()
    return [(float(f), f"{f:.3g} Hz") for f in modes]


def _errors(report: Report, result: StudyResult) -> None:
    reference = result.plan.reference
    if reference is None:
        return
    frequency = result.plan.frequency
    others = {name: err for name, err in result.errors.items() if name != reference}
    report.section(f"Errors against {reference_name(result.plan)}")
    report.add_plot(
        error_plot(
            frequency,
            {name: err.max(axis=(1, 2)) for name, err in others.items()},
            "largest component error per line",
            log_frequency=use_log_frequency(frequency, result.plan.config.report.log_frequency),
            marks=_mode_marks(result),
        ),
        f"relative error |H - H_{reference}| / max|H_{reference}| per method (largest over "
        "components)",
    )
    exact = result.exact
    assert exact is not None  # the plan's reference is one of the references
    rows = [
        (name, w["max_relative_error"], w["component"], w["frequency_hz"])
        for name, w in worst(others, exact).items()
    ]
    report.add_table(
        ["method", "max relative error", "worst component", "at [Hz]"],
        rows,
        caption="relative to each component's largest reference magnitude",
    )
    if result.dummy_mass_error:
        assert result.plan.parameters is not None  # a dummy mass is a half-car parameter
        report.add_table(
            ["method", "error with dummy mass", "after exact removal"],
            [
                (name, err, float(result.errors[name].max()))
                for name, err in result.dummy_mass_error.items()
            ],
            caption=f"dummy mass m_d = {result.plan.parameters.m_d:g} kg at each "
            "suspension top, removed by decoupling point masses",
        )


def add_provenance(report: Report, timings: Mapping[str, float], config: StudyConfig) -> None:
    """The Provenance section: wall time per stage, package versions, the config echo."""
    report.section("Provenance")
    building = time.perf_counter() - report.started
    report.add_table(
        ["stage", "seconds"],
        [(stage, float(t)) for stage, t in timings.items()]
        + [("report (this page, up to here)", building)],
        caption="wall time per stage; summary.json's timings_s has the report's "
        "full time and the writing",
    )
    report.add_table(["package", "version"], list(versions().items()))
    report.add_text(f"config: {config.source}")
    report.add_code(json.dumps(describe(config), indent=2))


#: The report's sections in order, each ``add(report, result)``: a new section is one
#: entry here and its ``add_*`` function in a module of its own.
SECTIONS: tuple[Callable[[Report, StudyResult], None], ...] = (
    _verdict,
    lambda report, result: add_warnings_box(report, collected()),
    _parameters,
    lambda report, result: add_substructures(report, result.plan),
    lambda report, result: add_virtual_points(
        report, result.plan.virtual_points, result.layout_checks
    ),
    lambda report, result: add_semm(report, result.plan.substructures),
    lambda report, result: add_tpa(report, result.analyses.get("tpa")),
    lambda report, result: add_joints(report, result.analyses.get("joints", ())),
    _modes,
    _frf_figures,
    _uncertainty,
    _errors,
    _noise,
    lambda report, result: add_provenance(report, result.timings, result.plan.config),
)

"""What a study computed, and its tables: ``frf.parquet`` and ``summary.json``.

Below the report (:mod:`pipeline.report.validation` reads a :class:`StudyResult`)
and below the runner (:mod:`pipeline.study` makes one); it imports neither.
"""

from __future__ import annotations

import hashlib
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from pipeline import display
from pipeline.analyses import ANALYSES
from pipeline.compare import peaks, relative_error
from pipeline.config import describe
from pipeline.frf import FRF
from pipeline.models.matrices import MatrixModel
from pipeline.noise.findings import summary_block
from pipeline.noise.study import NoiseStudyResult
from pipeline.noise.variant_findings import variant_summary
from pipeline.plan import Plan
from pipeline.reference import Modes
from pipeline.semm.substructure import SemmSubstructure
from pipeline.uncertainty.study import StudyUncertainty
from pipeline.vpt import consistency_summary
from pipeline.vpt.layout import LayoutResult
from pipeline.warnings_log import collected


@dataclass
class StudyResult:
    """Everything a study computed; the writers and the report read it.

    ``errors`` are against the plan's reference (``direct`` or ``measured``), empty
    without one; ``modes`` are those of the analytic reference assembly, if any.
    """

    plan: Plan
    coupled: dict[str, FRF]
    references: dict[str, FRF]
    errors: dict[str, np.ndarray]
    modes: Modes | None
    dummy_mass_error: dict[str, float] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    noise: NoiseStudyResult | None = None
    uncertainty: StudyUncertainty | None = None
    layout_checks: dict[str, LayoutResult] = field(default_factory=dict)
    analyses: Mapping[str, Any] = field(default_factory=dict)

    @property
    def methods(self) -> dict[str, FRF]:
        """Coupled and reference FRFs by method name."""
        return {**self.coupled, **self.references}

    def _largest_errors(self) -> str:
        return (
            ", ".join(f"{name} {float(np.max(error)):.1e}" for name, error in self.errors.items())
            or "-"
        )

    def _shape(self) -> str:
        first = next(iter(self.methods.values()), None)
        dofs = "" if first is None else f"{first.shape[1]} x {first.shape[2]} DoFs, "
        return dofs + display.band(self.plan.frequency)

    def __repr__(self) -> str:
        """Three lines: study name, DoFs and band; methods; largest errors."""
        noise = "" if self.noise is None else f"; noise: {len(self.noise.levels)} levels"
        return (
            f"StudyResult {self.plan.config.study.name!r}: {self._shape()}{noise}\n"
            f"  coupled: {display.shorten(self.coupled)} | references: "
            f"{display.shorten(self.references)}\n"
            f"  max relative error ({self.plan.reference or 'no reference'}): "
            f"{self._largest_errors()}"
        )

    def _repr_html_(self) -> str:
        """Notebook table: title, axis, methods, reference, errors, timings, noise."""
        study = self.plan.config.study
        rows = [
            ("title", study.title or "-"),
            ("axis", self._shape()),
            ("coupled", display.shorten(self.coupled) or "-"),
            ("references", display.shorten(self.references) or "-"),
            ("errors against", self.plan.reference or "nothing (no reference)"),
            ("max relative error", self._largest_errors()),
            (
                "timings [s]",
                display.shorten(f"{stage} {seconds:.2f}" for stage, seconds in self.timings.items())
                or "-",
            ),
            ("noise study", "no" if self.noise is None else repr(self.noise)),
        ]
        return display.table(f"StudyResult {study.name!r}", rows)

    @property
    def exact(self) -> FRF | None:
        """The FRF the errors are measured against (``direct`` or ``measured``)."""
        return self.references.get(self.plan.reference) if self.plan.reference else None

    def differences(self) -> dict[str, np.ndarray]:
        """Each coupled method against the first one (``relative_error``, no reference
        needed), shape (n_freq, n_dof, n_dof) each; the first is left out."""
        first, *others = self.coupled
        return {name: relative_error(self.coupled[name], self.coupled[first]) for name in others}


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def versions() -> dict[str, str]:
    """Versions of Python and of the packages the results depend on."""
    found = {"python": platform.python_version()}
    for package in (
        "grcfbs-pipeline",
        "numpy",
        "scipy",
        "pandas",
        "pyarrow",
        "matplotlib",
        "pyuff",
    ):
        try:
            found[package] = version(package)
        except PackageNotFoundError:
            found[package] = "not installed"
    return found


def frf_table(result: StudyResult) -> pd.DataFrame:
    """The ``frf.parquet`` table: one row per (method, frequency, output, input); with an
    uncertainty, column ``std`` (lm-fbs; NaN for the other methods)."""
    tables = [frf.to_frame().assign(method=name) for name, frf in result.methods.items()]
    columns = ["method", "frequency_hz", "output", "input", "real", "imag"]
    if result.uncertainty is not None:  # the std of the complex value; NaN without one
        tables = [
            t.assign(std=result.uncertainty.std_column(name, len(t)))
            for t, name in zip(tables, result.methods)
        ]
        columns.append("std")
    table = pd.concat(tables, ignore_index=True)
    return table[columns]


def component_peaks(result: StudyResult) -> dict[str, dict[str, list[float]]]:
    """Peak and anti-resonance frequencies (Hz) per plotted component, of the reference
    FRF (or of the first coupled method without one)."""
    exact = result.exact or next(iter(result.coupled.values()))
    found = {}
    for out, inp in result.plan.components:
        if out not in exact.outputs or inp not in exact.inputs:
            continue
        peak_hz, dip_hz = peaks(exact.frequency, exact.component(out, inp))
        found[f"H({out},{inp})"] = {
            "peaks_hz": peak_hz.round(4).tolist(),
            "anti_resonances_hz": dip_hz.round(4).tolist(),
        }
    return found


def truncations(plan: Plan) -> dict[str, dict[str, int]]:
    """Matrix substructures computed by modal synthesis: modes kept of DoFs."""
    return {
        m.name: {"modes": m.details.get("modes", m.modes), "dofs": m.n_dof}
        for m in plan.substructures
        if isinstance(m, MatrixModel) and m.evaluation.method == "modal"
    }


def matrix_models(plan: Plan) -> dict[str, dict[str, Any]]:
    """Each matrix model (and a sparse assembled reference): its size, the DoFs its
    FRF was produced on, its evaluation path and what that path reported (modes
    kept, highest kept mode, the modal path's error bound relative to each entry's
    peak)."""
    models = [m for m in plan.substructures if isinstance(m, MatrixModel)]
    if plan.truth is not None and plan.truth.sparse:
        models.append(cast(MatrixModel, plan.truth.model))  # a sparse assembly's model
    return {
        m.name: {
            "dofs": m.n_dof,
            "responses": len(m.dofs),
            "evaluation": m.evaluation.method,
            **m.details,
        }
        for m in models
    }


def worst(errors: dict[str, np.ndarray], frf: FRF) -> dict[str, dict[str, Any]]:
    """Largest error per method: value, component (name, output, input) and frequency.

    ``errors`` hold arrays of shape (n_freq, n_out, n_in) on ``frf``'s labels.
    """
    found = {}
    for name, err in errors.items():
        line, i, j = np.unravel_index(np.argmax(err), err.shape)
        found[name] = {
            "max_relative_error": float(err[line, i, j]),
            "component": f"H({frf.outputs[i]},{frf.inputs[j]})",
            "output": frf.outputs[i],
            "input": frf.inputs[j],
            "frequency_hz": float(frf.frequency[line]),
        }
    return found


#: Default verdict tolerance per reference: exact arithmetic, or a measurement.
DEFAULT_TOLERANCE = {"direct": 1e-6, "measured": 0.1}


def verdict(result: StudyResult) -> dict[str, Any] | None:
    """Each method's largest error against the reference, passed or not.

    Returns
    -------
    dict or None
        ``reference``, ``tolerance`` (``[report] tolerance`` or
        :data:`DEFAULT_TOLERANCE`), ``natural_frequencies_hz`` and, per method other
        than the reference, :func:`worst`'s entry with ``kind`` (coupled or reference)
        and ``passed``; None without a reference.
    """
    reference = result.plan.reference
    if reference is None:
        return None
    tolerance = result.plan.config.report.tolerance or DEFAULT_TOLERANCE[reference]
    others = {name: err for name, err in result.errors.items() if name != reference}
    exact = result.exact
    assert exact is not None  # the plan's reference is one of the references
    methods = {
        name: {
            **entry,
            "kind": "coupled" if name in result.coupled else "reference",
            "passed": entry["max_relative_error"] <= tolerance,
        }
        for name, entry in worst(others, exact).items()
    }
    modes = [] if result.modes is None else result.modes.undamped_hz.round(6).tolist()
    return {
        "reference": reference,
        "tolerance": tolerance,
        "natural_frequencies_hz": modes,
        "methods": methods,
    }


def summary(result: StudyResult) -> dict[str, Any]:
    """The ``summary.json`` document."""
    plan = result.plan
    condition = {
        name: float(np.max(frf.metadata["interface_condition_number"]))
        for name, frf in result.coupled.items()
    }
    modes = result.modes
    document: dict[str, Any] = {
        "study": plan.config.study.name,
        "reference": plan.reference,
        "natural_frequencies_hz": [] if modes is None else modes.undamped_hz.round(6).tolist(),
        "damped_natural_frequencies_hz": [] if modes is None else modes.damped_hz.round(6).tolist(),
        "damping_ratios": [] if modes is None else modes.damping_ratio.round(6).tolist(),
        "max_relative_error": {name: float(err.max()) for name, err in result.errors.items()},
        "max_interface_condition_number": condition,
        "peaks": component_peaks(result),
        "verdict": verdict(result),
    }
    if not result.errors and len(result.coupled) > 1:
        document["max_relative_difference"] = {
            name: float(d.max()) for name, d in result.differences().items()
        }
    if plan.parameters is not None:
        document["parameters"] = {name: value for name, value, _, _ in plan.parameters.table()}
    if truncations(plan):
        document["modal_synthesis"] = truncations(plan)
    if matrix_models(plan):
        document["matrix_models"] = matrix_models(plan)
    for key, found in result.analyses.items():
        document[key] = ANALYSES[key].summary(found)
    mixed = {s.name: s.summary() for s in plan.substructures if isinstance(s, SemmSubstructure)}
    if mixed:
        document["semm"] = mixed
    if plan.virtual_points:
        document["virtual_points"] = {
            name: consistency_summary(points) for name, points in plan.virtual_points.items()
        }
        for name, check in result.layout_checks.items():
            document["virtual_points"][name]["layout_check"] = check.summary()
    document.update(
        {
            "timings_s": {stage: round(t, 4) for stage, t in result.timings.items()},
            "versions": versions(),
            "inputs": {
                str(path): _sha256(path)
                for path in (
                    plan.config.source,
                    *([plan.parameter_file] if plan.parameter_file else []),
                    *plan.input_files,
                )
            },
            "config": describe(plan.config),
            "warnings": collected(),
        }
    )
    if result.dummy_mass_error:
        assert plan.parameters is not None  # a dummy mass is a half-car parameter (m_d)
        document["dummy_mass"] = {
            "m_d_kg": plan.parameters.m_d,
            "max_relative_error_before_removal": result.dummy_mass_error,
            "max_relative_error_after_removal": {
                name: float(result.errors[name].max()) for name in result.dummy_mass_error
            },
        }
    if result.uncertainty is not None:
        document["uncertainty"] = result.uncertainty.summary(plan.components)
    if result.noise is not None:
        document["noise"] = summary_block(result.noise)
        if result.noise.variants:
            document["noise"]["variants"] = variant_summary(result.noise)
    return document

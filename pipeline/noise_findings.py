"""What a noise study found: amplification peaks, the summary block and the findings text.

Everything here is computed from the measured statistics of a
:class:`pipeline.noise_study.NoiseStudyResult`; no number in the findings is
written by hand.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pipeline.compare import peaks
from pipeline.noise_study import LevelStatistics, NoiseStudyResult, N_AMPLIFICATION_PEAKS

#: Methods that are the same coupling as lm-fbs on identical data.
SAME_AS_LM_FBS = ("jetmundsen-measured", "primal")
#: |median ratio - 1| above which a magnitude is called biased.
BIAS_TOLERANCE = 0.1


def component_name(output: str, input: str) -> str:  # noqa: A002
    """``H(output,input)``, as in ``summary.json``'s peaks."""
    return f"H({output},{input})"


def _nearest(value: float, candidates: Sequence[float]) -> float | None:
    return min(candidates, key=lambda c: abs(c - value)) if len(candidates) else None


def amplification(stats: LevelStatistics) -> np.ndarray:
    """lm-fbs RMS relative error / input level, shape (n_freq, n_comp)."""
    return stats.rel_error_rms[stats.methods.index("lm-fbs")] / stats.level


def amplification_peaks(result: NoiseStudyResult, stats: LevelStatistics, component: int
                        ) -> list[dict[str, Any]]:
    """The largest local maxima of the amplification of one component.

    Each peak names the nearest drive-point resonance of a subsystem and the
    nearest undamped natural frequency of the assembly, so a peak at a
    subsystem resonance that the assembly does not share stands out.
    """
    frequency = result.problem.frequency
    curve = amplification(stats)[:, component]
    found = peaks(frequency, curve)[0]
    heights = np.interp(found, frequency, curve)
    resonances = [(f, name) for name, hz in result.subsystem_resonances_hz.items() for f in hz]
    rows = []
    for f, height in sorted(zip(found, heights), key=lambda p: -p[1])[:N_AMPLIFICATION_PEAKS]:
        near = min(resonances, key=lambda r: abs(r[0] - f)) if resonances else (None, None)
        rows.append({"frequency_hz": round(float(f), 4), "amplification": float(height),
                     "nearest_subsystem_resonance_hz": near[0], "subsystem": near[1],
                     "nearest_assembly_natural_frequency_hz": _nearest(
                         float(f), result.assembly_resonances_hz)})
    return rows


def component_summary(result: NoiseStudyResult, stats: LevelStatistics, c: int
                     ) -> dict[str, Any]:
    lm = stats.methods.index("lm-fbs")
    line = int(np.argmax(stats.rel_error_rms[lm, :, c]))
    linear = stats.linear_rel_error_std
    return {
        "peak_frequency_hz": float(result.problem.frequency[line]),
        "rel_error_rms_at_peak": float(stats.rel_error_rms[lm, line, c]),
        "rel_error_median_at_peak": float(stats.rel_error_median[lm, line, c]),
        "rel_error_p95_at_peak": float(stats.rel_error_p95[lm, line, c]),
        "magnitude_ratio_median_at_peak": float(stats.ratio_median()[lm, line, c]),
        "linear_rel_error_std_at_peak": None if linear is None else float(linear[line, c]),
        "amplification_peaks": amplification_peaks(result, stats, c),
    }


def linear_agreement(result: NoiseStudyResult, stats: LevelStatistics) -> dict[str, Any] | None:
    """Linear-propagation std / Monte Carlo RMS error of lm-fbs over every line and component."""
    if stats.linear_rel_error_std is None:
        return None
    ratio = stats.linear_rel_error_std / stats.rel_error_rms[stats.methods.index("lm-fbs")]
    line, c = np.unravel_index(np.argmax(np.abs(np.log(ratio))), ratio.shape)
    return {"median_ratio": float(np.median(ratio)), "min_ratio": float(ratio.min()),
            "max_ratio": float(ratio.max()),
            "worst_frequency_hz": float(result.problem.frequency[line]),
            "worst_component": component_name(*result.problem.components[c])}


def summary_block(result: NoiseStudyResult) -> dict[str, Any]:
    """The ``noise`` block of ``summary.json``."""
    section, problem = result.section, result.problem
    return {
        "seed": section.seed,
        "methods": list(result.methods),
        "components": [component_name(*c) for c in problem.components],
        "subsystem_resonances_hz": result.subsystem_resonances_hz,
        "assembly_natural_frequencies_hz": result.assembly_resonances_hz,
        "cases": [{"name": case.label, "models": list(case.models),
                   "placement": case.placement, "substructures": list(case.substructures),
                   "reciprocal": case.reciprocal, "levels": list(case.levels),
                   "n_trials": case.trials or section.trials} for case in section.cases],
        "results": [{
            "case": stats.case, "level": stats.level, "n_trials": stats.n_trials,
            "max_difference_vs_lm_fbs": stats.max_difference,
            "components": {component_name(*comp): component_summary(result, stats, c)
                           for c, comp in enumerate(problem.components)},
            "linear_vs_monte_carlo": linear_agreement(result, stats),
        } for stats in result.levels],
        "findings": findings(result),
    }


# ----------------------------------------------------------------- findings
def _percent(value: float) -> str:
    return f"{100 * value:.3g} %"


def _identity(result: NoiseStudyResult) -> str | None:
    same = [m for m in SAME_AS_LM_FBS if m in result.methods]
    if not same:
        return None
    worst = max(stats.max_difference[m] for stats in result.levels for m in same)
    verdict = ("they are the same coupling written three ways" if worst < 1e-9 else
               "more than round-off: check the implementations")
    return (f"On identical noisy draws lm-fbs, {' and '.join(same)} agree to {worst:.1e} "
            "(largest |H_method - H_lm-fbs| / |H_exact| over every trial, line and component "
            f"of every case): {verdict}.")


def _jetmundsen(result: NoiseStudyResult) -> str | None:
    if "jetmundsen" not in result.methods:
        return None
    reciprocal = {case.label: case.reciprocal for case in result.section.cases}
    rows = [(stats.max_difference["jetmundsen"], stats) for stats in result.levels]
    plain = [r for r in rows if not reciprocal[r[1].case]]
    mirrored = [r for r in rows if reciprocal[r[1].case]]
    parts = []
    if plain:
        worst, stats = max(plain, key=lambda r: r[0])
        lm, jm = stats.methods.index("lm-fbs"), stats.methods.index("jetmundsen")
        factor = np.median(stats.rel_error_rms[jm] / stats.rel_error_rms[lm])
        parts.append(f"Jetmundsen's eq. 10 as printed (row block = transpose of the measured "
                     f"column block, i.e. reciprocity assumed) differs from lm-fbs by up to "
                     f"{_percent(worst)} of |H_exact| on non-reciprocal noise ({stats.case} at "
                     f"{stats.level:g}); there its RMS error is {factor:.3g} times that of lm-fbs "
                     "(median over lines and components)")
    if mirrored:
        worst, stats = max(mirrored, key=lambda r: r[0])
        parts.append(f"with reciprocal noise ({stats.case}) the difference is {worst:.1e}, "
                     "round-off")
    else:
        parts.append("no reciprocal case was run to confirm that the difference comes from "
                     "the reciprocity assumption alone")
    return "; ".join(parts) + "."


def _peaks(result: NoiseStudyResult, stats: LevelStatistics) -> str:
    lm = stats.methods.index("lm-fbs")
    top = np.argsort(-stats.rel_error_rms[lm].max(axis=0))[:2]
    sentences = []
    for c in top:
        block = component_summary(result, stats, int(c))
        name = component_name(*result.problem.components[c])
        f = block["peak_frequency_hz"]
        near = [p for p in block["amplification_peaks"]
                if abs(p["frequency_hz"] - f) <= 2 * np.diff(result.problem.frequency[:2])[0]]
        text = (f"{name} {_percent(block['rel_error_rms_at_peak'])} RMS error at {f:.3f} Hz "
                f"(amplification {block['rel_error_rms_at_peak'] / stats.level:.3g})")
        if near and near[0]["subsystem"] is not None:
            p = near[0]
            text += (f", {abs(p['nearest_subsystem_resonance_hz'] - f):.2f} Hz from the "
                     f"{p['nearest_subsystem_resonance_hz']:.2f} Hz resonance of subsystem "
                     f"'{p['subsystem']}'")
            if p["nearest_assembly_natural_frequency_hz"] is not None:
                text += (f" (nearest natural frequency of the assembly: "
                         f"{p['nearest_assembly_natural_frequency_hz']:.2f} Hz)")
        ratio = block["magnitude_ratio_median_at_peak"]
        bias = ("biased: median |H| / |H_exact| there is " if abs(ratio - 1) > BIAS_TOLERANCE
                else "median |H| / |H_exact| there is ")
        sentences.append(f"{text}; {bias}{ratio:.3g}")
    return (f"{stats.case} at level {stats.level:g} ({stats.n_trials} trials), largest lm-fbs "
            "errors: " + "; ".join(sentences) + ".")


def _linear(result: NoiseStudyResult) -> list[str]:
    found = []
    for stats in result.levels:
        agreement = linear_agreement(result, stats)
        if agreement is None:
            continue
        found.append(
            f"Linear (first-order) propagation for lm-fbs at {stats.case} {stats.level:g}: "
            f"std / Monte Carlo RMS error has median {agreement['median_ratio']:.3f}, range "
            f"{agreement['min_ratio']:.3g}-{agreement['max_ratio']:.3g} (worst at "
            f"{agreement['worst_frequency_hz']:.3f} Hz, {agreement['worst_component']}).")
    return found


def findings(result: NoiseStudyResult) -> list[str]:
    """Findings sentences, each computed from the measured statistics."""
    parts = [_identity(result), _jetmundsen(result)]
    parts += [_peaks(result, stats) for stats in result.levels]
    parts += _linear(result)
    return [p for p in parts if p]

"""What a noise study gives on a singular and on a nearly singular line.

Two substructures (A: ``a1``, ``a2``; B: ``b1``) coupled at ``a1 = b1``, on 60 lines:

- line 40 of the first study has ``Y_A[a2, a1] = 0`` (a node of the transfer), so
  ``H_exact[a2, a1] = 0`` there and every noisy trial gives ``0 / 0``: the line's
  statistics cannot exist. They are NaN, every trial is counted invalid
  (``n_invalid_trials``), and a warning names the method, the count and the line.
- line 40 of the second study has ``Y_B = -(1 + 1e-6) Y_A`` at the interface: the
  interface "matrix" is a million times smaller than its terms, and 1 % noise makes
  the coupled magnitude wrong by orders of magnitude. That is a real (finite)
  statistic: it is kept, equals the array code's on the same draws, and no trial is
  invalid.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config import NoiseCase, NoiseSection
from pipeline.coupling import couple
from pipeline.coupling.assembly import Assembly
from pipeline.coupling.thresholds import DEFAULT_THRESHOLDS, PathThresholds
from pipeline.errors import InvalidTrialsWarning
from pipeline.frf import FRF
from pipeline.noise import engine
from pipeline.noise.findings import summary_block
from pipeline.noise.problem import NoiseProblem, couple_all, draw_trials, perturbation
from pipeline.noise.study import noise_table, run_noise_study
from pipeline.report.findings import findings

FREQUENCY = np.linspace(1.0, 30.0, 60)
LINE = 40
COMPONENTS = (("a2", "a1"), ("a1", "a1"))
SECTION = NoiseSection(
    seed=3,
    trials=200,
    methods=("lm-fbs", "jetmundsen", "primal"),
    cases=(NoiseCase(models=("proportional",), levels=(0.01,)),),
)


def _mass_spring(masses: list[float], stiffness: float) -> np.ndarray:
    """Receptance (m/N) of a free-free chain of ``masses`` (kg) and springs, (n_freq, n, n)."""
    n, omega = len(masses), 2 * np.pi * FREQUENCY
    k = np.zeros((n, n))
    for i in range(n - 1):
        k[i : i + 2, i : i + 2] += stiffness * np.array([[1, -1], [-1, 1]])
    c = 1e-3 * k
    dynamic = (
        k[None]
        + 1j * omega[:, None, None] * c[None]
        - omega[:, None, None] ** 2 * np.diag(masses)[None]
    )
    return np.linalg.inv(dynamic)


def _problem(a: np.ndarray, b: np.ndarray) -> NoiseProblem:
    frfs = [
        FRF(FREQUENCY, a, ["a1", "a2"], ["a1", "a2"], name="A"),
        FRF(FREQUENCY, b, ["b1"], ["b1"], name="B"),
    ]
    exact = couple(frfs, [("a1", "b1")])
    return NoiseProblem(Assembly.of(frfs, [("a1", "b1")]), exact, COMPONENTS)


@pytest.fixture(params=["kernel", "arrays"])
def path(request):
    """Both ways the engine couples a trial: the compiled kernel, and the array code
    (which the study uses above the kernel's size, here ``kernel_max_dofs = 0``)."""
    return PathThresholds(kernel_max_dofs=0) if request.param == "arrays" else DEFAULT_THRESHOLDS


def _run(problem: NoiseProblem, thresholds: PathThresholds):
    return run_noise_study(dataclasses.replace(problem, thresholds=thresholds), SECTION, [1.0])


def test_a_line_with_no_exact_value_is_nan_counted_and_warned(path):
    a, b = _mass_spring([2.0, 3.0], 4e4), _mass_spring([5.0], 0.0)
    a[LINE, 1, 0] = a[LINE, 0, 1] = 0.0
    problem = _problem(a, b)
    assert problem.exact_components()[LINE, 0] == 0.0
    with pytest.warns(InvalidTrialsWarning) as caught:
        result = _run(problem, path)
    assert len(caught) == len(SECTION.methods)
    assert all(
        f"in 200 of 200 trials at 1 line(s) ({FREQUENCY[LINE]:g} Hz" in str(w.message)
        for w in caught
    )
    table = noise_table(result)
    bad = (table.frequency_hz == FREQUENCY[LINE]) & (table.output == "a2")
    assert (table.n_invalid_trials[bad] == 200).all() and (table.n_invalid_trials[~bad] == 0).all()
    assert (
        table.loc[
            bad, ["rel_error_median", "rel_error_p95", "rel_error_rms", "magnitude_ratio_median"]
        ]
        .isna()
        .all()
        .all()
    )
    assert table.loc[~bad, ["rel_error_median", "rel_error_rms"]].notna().all().all()
    summary, sentences = summary_block(result), findings(result)
    assert summary["results"][0]["invalid_lines"] == dict.fromkeys(result.methods, 1)
    assert sentences[0].startswith("Lines with invalid trials")
    assert "proportional at 0.01 (none): lm-fbs 1, jetmundsen 1, primal 1." in sentences[0]
    assert all("nan" not in sentence for sentence in sentences)
    component = summary["results"][0]["components"]["H(a2,a1)"]
    assert np.isfinite(component["rel_error_rms_at_peak"])
    assert component["peak_frequency_hz"] != FREQUENCY[LINE]


def test_a_nearly_singular_line_is_a_large_finite_statistic_equal_to_the_array_codes(path):
    a, b = _mass_spring([2.0, 3.0], 4e4), _mass_spring([5.0], 0.0)
    b[LINE] = -(1 + 1e-6) * a[LINE, :1, :1]
    problem = _problem(a, b)
    result = _run(problem, path)  # no InvalidTrialsWarning (error)
    table = noise_table(result)
    assert (table.n_invalid_trials == 0).all()
    stats = result.levels[0]
    assert np.isfinite(stats.rel_error_median).all()
    # the exact peak is 1e6 x Y_A; a noisy trial's denominator is ~1 % of Y_A, not 1e-6:
    # the coupled magnitude is orders of magnitude too small, its error ~100 %
    assert stats.rel_error_median[:, LINE].min() > 0.99
    assert stats.ratio_median()[:, LINE].max() < 1e-2
    assert np.delete(stats.rel_error_median, LINE, axis=1).max() < 0.1
    noise = perturbation(SECTION.cases[0], 0.01, problem.assembly.frfs, problem.assembly.pairs)
    blocks = draw_trials(problem, noise, SECTION.seed, (0, 0), range(SECTION.trials))
    coupled = couple_all(problem, blocks, result.methods, 64.0)  # (method, comp, trial, line)
    exact = problem.exact_components().T[:, None, :]
    error = np.abs(coupled - exact) / np.abs(exact)
    np.testing.assert_allclose(
        stats.rel_error_median[:, LINE], np.median(error[..., LINE], axis=-1), rtol=1e-4
    )


def test_kernel_max_dofs_chooses_the_array_code(path):
    """The ``path`` fixture reaches both paths through the problem's thresholds."""
    a, b = _mass_spring([2.0, 3.0], 4e4), _mass_spring([5.0], 1e3)
    problem = dataclasses.replace(_problem(a, b), thresholds=path)
    trials = engine.TrialSet(
        perturbation(SECTION.cases[0], 0.01, problem.assembly.frfs, [("a1", "b1")]),
        1,
        (0, 0),
        4,
        SECTION.methods,
        64.0,
    )
    chosen = engine.kernel_problem(problem, trials)
    assert (chosen is None) == (path.kernel_max_dofs == 0)

"""Measurement uncertainty: estimates, first-order propagation, bands, shares (exact checks)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.coupling.assembly import Assembly
from pipeline.coupling.methods import couple
from pipeline.coupling.regularise import Regularisation, regularised_values
from pipeline.errors import DimensionError, IngestError, InvalidOptionError, UnknownDofError
from pipeline.frf import FRF
from pipeline.models.half_car import body, car, suspension
from pipeline.uncertainty.bands import confidence_bands, inside_ellipse
from pipeline.uncertainty.check import coverage_check
from pipeline.uncertainty.contributions import repeat_ranking, variance_shares
from pipeline.uncertainty.estimate import (
    FRFUncertainty,
    MeasuredFRF,
    effective_averages,
    from_coherence,
    from_repeats,
    from_std,
    merge_entries,
)
from pipeline.uncertainty.propagate import (
    couple_measured,
    decouple_measured,
    lmfbs_sensitivity,
    propagate,
    transform_measured,
)
from pipeline.uncertainty.regularise import automatic_values
from pipeline.uncertainty.tables import measured_from_table, uncertainty_columns
from tests.test_regularise import FREQUENCY as CLOSE_FREQUENCY
from tests.test_regularise import OUT as CLOSE_OUT
from tests.test_regularise import PAIRS as CLOSE_PAIRS
from tests.test_regularise import random_complex
from tests.test_regularise import subsystems as close_sensors

INTERFACES = [("u1", "u1b"), ("u2", "u2b")]
DOFS = ("u1", "u2", "u3", "u4")
FREQUENCY = np.arange(75, 95) * 0.1


@pytest.fixture(scope="module")
def half_car(paper):
    return [body(paper).frf(FREQUENCY), suspension(paper).frf(FREQUENCY)]


def _relative(frfs, level):
    return [from_std(f, level * np.abs(f.values) + 1e-12 * np.abs(f.values).max()) for f in frfs]


def test_effective_averages_follow_welch_overlap_correlation():
    assert effective_averages(16, 0.0) == 16.0
    # Hann at 50 %: neighbours correlate by c_1 = 1/6, the others not at all
    assert effective_averages(16, 0.5, segment=4096) == pytest.approx(
        16 / (1 + 2 * (15 / 16) / 36), rel=1e-3
    )
    # boxcar at 50 %: c_1 = 1/2
    assert effective_averages(8, 0.5, "boxcar") == pytest.approx(8 / (1 + 2 * (7 / 8) / 4))
    with pytest.raises(DimensionError, match="averages >= 2"):
        effective_averages(1)


def test_coherence_gives_the_h1_formula_and_rejects_bad_coherence(random_frf):
    measured = from_coherence(random_frf, 11)
    gamma = random_frf.coherence
    expected = np.abs(random_frf.values) ** 2 * (1 - gamma) / (gamma * 10)
    np.testing.assert_allclose(measured.uncertainty.variance, expected, rtol=1e-12)
    assert np.all(measured.uncertainty.dof == 20) and measured.uncertainty.pseudo_variance is None
    with pytest.raises(DimensionError, match="coherence in \\(0, 1\\]"):
        from_coherence(random_frf.with_values(random_frf.values), 8)  # no coherence
    with pytest.raises(DimensionError, match="not measured"):
        from_coherence(random_frf, 8, coherence=np.zeros(random_frf.shape))


def test_repeats_give_the_uncertainty_of_the_mean_with_its_pseudo_variance(random_frf):
    rng = np.random.default_rng(4)
    r, trials = 5, 300
    # real-only errors of std 0.3: E|dH|^2 = E[dH^2] = 0.09, the mean's: 0.09 / r
    estimates = []
    for _ in range(trials):
        repeats = [
            random_frf.with_values(random_frf.values + 0.3 * rng.standard_normal(random_frf.shape))
            for _ in range(r)
        ]
        estimates.append(from_repeats(repeats).uncertainty)
    variance = np.mean([u.variance for u in estimates])
    pseudo = np.mean([u.pseudo_variance for u in estimates])
    assert variance == pytest.approx(0.09 / r, rel=0.01)
    assert pseudo.real == pytest.approx(0.09 / r, rel=0.01) and abs(pseudo.imag) < 1e-4
    assert np.all(estimates[0].dof == 2 * (r - 1))
    with pytest.raises(DimensionError, match="need >= 2"):
        from_repeats([random_frf])
    other = FRF(random_frf.frequency, random_frf.values[:, :1], ("1:+X",), random_frf.inputs)
    with pytest.raises(DimensionError, match="expected those of"):
        from_repeats([random_frf, other])


def test_uncertainty_rejects_inconsistent_moments(random_frf):
    with pytest.raises(DimensionError, match=">= 0"):
        FRFUncertainty(-np.ones((2, 1, 1)))
    with pytest.raises(DimensionError, match=r"\|E\[dH\^2\]\| <= E\|dH\|\^2"):
        FRFUncertainty(np.ones((2, 1, 1)), 2 * np.ones((2, 1, 1)))
    with pytest.raises(DimensionError, match="does not fit"):
        from_std(random_frf, np.ones(5))
    with pytest.raises(DimensionError, match="give one variance per line"):
        MeasuredFRF(random_frf, FRFUncertainty(np.ones((3, 1, 1))))


def test_real_covariance_of_a_known_non_circular_error():
    # dH = a + j b with var a = 2, var b = 1, cov = 0.5: E|dH|^2 = 3, E[dH^2] = 1 + 1j
    u = FRFUncertainty(np.full((1, 1, 1), 3.0), np.full((1, 1, 1), 1.0 + 1.0j))
    np.testing.assert_allclose(u.real_covariance()[0, 0, 0], [[2.0, 0.5], [0.5, 1.0]])


def test_lmfbs_sensitivity_is_the_derivative_of_coupling(half_car):
    blocks = [f.values for f in half_car]
    assembly = Assembly.of(half_car, INTERFACES)
    sensitivity = lmfbs_sensitivity(assembly, blocks, DOFS, DOFS)
    rng = np.random.default_rng(1)
    step = [1e-7 * np.abs(b).max() * random_complex(rng, *b.shape) for b in blocks]
    plus = couple(
        [f.with_values(f.values + d) for f, d in zip(half_car, step)],
        INTERFACES,
        outputs=DOFS,
        inputs=DOFS,
    ).values
    minus = couple(
        [f.with_values(f.values - d) for f, d in zip(half_car, step)],
        INTERFACES,
        outputs=DOFS,
        inputs=DOFS,
    ).values
    linear = sum(p @ d @ q for p, d, q in zip(sensitivity.left, step, sensitivity.right))
    np.testing.assert_allclose(
        (plus - minus) / 2, linear, rtol=1e-6, atol=1e-9 * np.abs(linear).max()
    )


def test_propagation_matches_monte_carlo_with_non_circular_errors(half_car, paper):
    """Real-only input errors (pseudo-variance = variance): the full 2 x 2 covariance."""
    rng = np.random.default_rng(8)
    level, trials = 2e-3, 4000
    measured = []
    for f in half_car:
        std = level * np.abs(f.values)
        measured.append(MeasuredFRF(f, FRFUncertainty(std**2, std**2 + 0j)))
    coupled, _ = couple_measured(measured, INTERFACES, outputs=DOFS, inputs=DOFS)
    np.testing.assert_allclose(coupled.frf.values, car(paper).frf(FREQUENCY).values, rtol=1e-9)
    noisy = [
        f.values + level * np.abs(f.values) * rng.standard_normal((trials,) + f.shape)
        for f in half_car
    ]
    errors = (
        regularised_values(
            Assembly.of(half_car, INTERFACES), noisy, DOFS, DOFS, Regularisation("pinv")
        )[0]
        - coupled.frf.values
    )
    empirical = (
        np.einsum(
            "t...a,t...b->...ab",
            np.stack([errors.real, errors.imag], -1),
            np.stack([errors.real, errors.imag], -1),
        )
        / trials
    )
    predicted = coupled.uncertainty.real_covariance()
    scale = np.trace(predicted, axis1=-2, axis2=-1)[..., None, None]
    # 4000 trials: ~2-3 % sampling error relative to the total variance
    assert np.max(np.abs(empirical - predicted) / scale) < 0.1
    assert np.median(np.abs(empirical - predicted) / scale) < 0.03
    assert np.max(np.abs(predicted[..., 0, 1]) / scale[..., 0, 0]) > 0.1  # really non-circular


def test_decoupling_recovers_the_body_and_propagates_like_coupling(half_car, paper):
    assembled = from_std(car(paper).frf(FREQUENCY), 1e-8)
    removed = from_std(half_car[1].select(["u1b", "u2b"], ["u1b", "u2b"]), 2e-8)
    result, sensitivity = decouple_measured(
        assembled, removed, INTERFACES, outputs=("u1", "u2"), inputs=("u1", "u2")
    )
    np.testing.assert_allclose(result.frf.values, half_car[0].values, rtol=1e-9)
    assert result.uncertainty.source == "decoupling"
    # the sign of the removed block does not change its moments: same as coupling -Y_B
    negative = MeasuredFRF(-removed.frf, removed.uncertainty)
    direct = propagate(
        lmfbs_sensitivity(
            Assembly.of([assembled.frf, -removed.frf], INTERFACES),
            [assembled.frf.values, -removed.frf.values],
            ("u1", "u2"),
            ("u1", "u2"),
        ),
        [assembled.uncertainty, negative.uncertainty],
    )
    np.testing.assert_allclose(result.uncertainty.variance, direct.variance, rtol=1e-12)
    shares = variance_shares(sensitivity, [assembled, removed])
    np.testing.assert_allclose(sum(s.sum(axis=(-2, -1)) for s in shares), 1.0, rtol=1e-12)


def test_linear_map_propagation_is_exact_for_a_virtual_point_like_transform(random_frf):
    rng = np.random.default_rng(12)
    t_u = rng.standard_normal((3, 2))  # 3 "virtual" rows from 2 sensors
    t_f = rng.standard_normal((2, 3)).T  # T_f^T, (n_in, p): 2 virtual forces
    measured = from_std(random_frf, 0.1 * np.abs(random_frf.values))
    result, sensitivity = transform_measured(
        measured, t_u, t_f, outputs=("a", "b", "c"), inputs=("x", "y")
    )
    np.testing.assert_allclose(result.frf.values, t_u @ random_frf.values @ t_f, rtol=1e-12)
    draws = np.stack(
        [
            t_u
            @ (
                measured.uncertainty.std
                / np.sqrt(2)
                * (
                    rng.standard_normal(random_frf.shape)
                    + 1j * rng.standard_normal(random_frf.shape)
                )
            )
            @ t_f
            for _ in range(6000)
        ]
    )
    np.testing.assert_allclose(
        np.mean(np.abs(draws) ** 2, axis=0), result.uncertainty.variance, rtol=0.12
    )
    with pytest.raises(DimensionError, match="expects uncertainties of shapes"):
        propagate(sensitivity, [FRFUncertainty(np.ones((2, 1, 1)))])
    with pytest.raises(DimensionError, match="T_u must be"):
        transform_measured(measured, t_u.T, t_f, outputs=("a", "b"), inputs=("x", "y"))


def test_bands_quantiles_and_validity():
    values = np.array([1.0 + 0.0j, 1.0j, 1.0 + 0.0j]).reshape(3, 1, 1)
    u = FRFUncertainty(np.array([0.02, 0.02, 0.25]).reshape(3, 1, 1))  # std 0.141, 0.5
    bands = confidence_bands(values, u)
    # circular: sigma of |Y|, Re and Im is sqrt(E|dY|^2 / 2) = 0.1; normal 1.96
    np.testing.assert_allclose(bands.magnitude[:, 0, 0, 0], [1 - 0.196, 1 + 0.196], atol=1e-3)
    np.testing.assert_allclose(bands.imag[:, 1, 0, 0], [1 - 0.196, 1 + 0.196], atol=1e-3)
    assert bands.valid[:, 0, 0].tolist() == [True, True, False]
    few = confidence_bands(values, FRFUncertainty(u.variance, dof=4.0))
    assert few.magnitude[1, 0, 0, 0] - 1 == pytest.approx(0.1 * 2.776, rel=1e-3)  # t_4
    # the chi^2_2 ellipse: radius sqrt(5.991) * 0.1
    assert inside_ellipse(values, u, values + 0.24)[0, 0, 0]
    assert not inside_ellipse(values, u, values + 0.25)[0, 0, 0]


def test_coverage_check_counts_points_inside_and_rejects_empty_input(random_frf):
    rng = np.random.default_rng(2)
    std = 0.05 * np.abs(random_frf.values)
    results = [
        MeasuredFRF(
            random_frf.with_values(
                random_frf.values
                + std
                / np.sqrt(2)
                * (rng.standard_normal(std.shape) + 1j * rng.standard_normal(std.shape))
            ),
            FRFUncertainty(std**2),
        )
        for _ in range(300)
    ]
    coverage = coverage_check(results, random_frf.values)
    assert coverage.ellipse == pytest.approx(0.95, abs=0.004)  # binomial sd 0.0009
    assert coverage.to_dict()["valid_points"] == coverage.points == 300 * random_frf.values.size
    with pytest.raises(DimensionError, match="no result"):
        coverage_check([], random_frf.values)


def test_shares_sum_to_one_and_equal_one_entry_at_a_time_propagation(half_car):
    measured = _relative(half_car, 0.01)
    coupled, sensitivity = couple_measured(measured, INTERFACES, outputs=DOFS, inputs=DOFS)
    shares = variance_shares(sensitivity, measured)
    np.testing.assert_allclose(sum(s.sum(axis=(-2, -1)) for s in shares), 1.0, rtol=1e-12)
    band = (FREQUENCY >= 8.0) & (FREQUENCY <= 9.0)
    table = repeat_ranking(
        coupled.frf, measured, sensitivity, entries=[("u3", "u3")], band=(8.0, 9.0)
    )
    assert table["share"].sum() == pytest.approx(1.0, rel=1e-12)
    assert table["rank"].tolist() == list(range(1, 21))  # 4 body + 16 suspension entries
    assert table["cumulative"].iloc[-1] == pytest.approx(1.0, rel=1e-12)
    total = coupled.uncertainty.variance[band, 2, 2]
    for _, row in table.head(4).iterrows():  # only this entry noisy: its share of the variance
        s = 0 if row.substructure == "body" else 1
        frf = measured[s].frf
        alone = [np.zeros(m.frf.shape) for m in measured]
        k, j = frf.outputs.index(row.output), frf.inputs.index(row.input)
        alone[s][:, k, j] = measured[s].uncertainty.variance[:, k, j]
        part = propagate(sensitivity, [FRFUncertainty(v) for v in alone]).variance[band, 2, 2]
        assert row.share == pytest.approx(np.mean(part / total), rel=1e-10)
    runs = repeat_ranking(
        coupled.frf, measured, sensitivity, entries=[("u3", "u3")], band=(8.0, 9.0), by="run"
    )
    assert list(runs.columns) == ["rank", "substructure", "input", "share", "cumulative"]
    assert len(runs) == 6  # 2 body + 4 suspension inputs
    summed = table.groupby(["substructure", "input"])["share"].sum()
    for _, row in runs.iterrows():
        assert row.share == pytest.approx(summed[(row.substructure, row.input)], rel=1e-12)
    assert runs["share"].is_monotonic_decreasing
    with pytest.raises(UnknownDofError, match="not \\(output, input\\) pairs"):
        repeat_ranking(coupled.frf, measured, sensitivity, entries=[("u9", "u1")])
    with pytest.raises(InvalidOptionError, match=r"by must be one of \['entry', 'run'\]"):
        repeat_ranking(coupled.frf, measured, sensitivity, by="column")
    with pytest.raises(InvalidOptionError, match="holds no line"):
        repeat_ranking(coupled.frf, measured, sensitivity, band=(50.0, 60.0))


def test_merge_entries_takes_only_the_named_entries(random_frf):
    base = from_std(random_frf, 1.0)
    update = from_std(random_frf.with_values(2 * random_frf.values), 0.5)
    merged = merge_entries(base, update, [("2:+Y", "4:+RX")])
    assert np.array_equal(merged.frf.values[:, 1, 1], 2 * random_frf.values[:, 1, 1])
    assert np.array_equal(merged.frf.values[:, 0], random_frf.values[:, 0])
    assert merged.uncertainty.variance[0, 1, 1] == 0.25
    assert merged.uncertainty.variance[0, 0, 0] == 1
    with pytest.raises(UnknownDofError, match="are not \\(output, input\\) entries"):
        merge_entries(base, update, [("2:+Y", "nope")])


@pytest.mark.parametrize(
    "method, rule", [("tsvd", "discrepancy"), ("tsvd", "upre"), ("tikhonov", "upre")]
)
def test_automatic_regularisation_finds_the_truncation_of_close_interface_sensors(method, rule):
    """Two sensors 2 mm apart (cond ~5e3): the noise estimate picks what tuning by hand did."""
    part, flange, assembled = close_sensors(gap=0.002)
    clean = [part.frf(CLOSE_FREQUENCY), flange.frf(CLOSE_FREQUENCY)]
    truth = assembled.frf(CLOSE_FREQUENCY).select(CLOSE_OUT, CLOSE_OUT).values
    rng = np.random.default_rng(2010)
    plain, automatic = [], []
    for _ in range(10):
        noisy = [
            y.with_values(y.values * (1 + 0.01 * random_complex(rng, *y.shape) / np.sqrt(2)))
            for y in clean
        ]
        measured = [from_std(n, 0.01 * np.abs(y.values)) for n, y in zip(noisy, clean)]
        result = automatic_values(
            measured, CLOSE_PAIRS, CLOSE_OUT, CLOSE_OUT, method=method, rule=rule
        )
        plain.append(couple(noisy, CLOSE_PAIRS, outputs=CLOSE_OUT, inputs=CLOSE_OUT).values)
        automatic.append(result.values)
    error = {
        k: np.sqrt(np.mean((np.abs(np.array(v) - truth) / np.abs(truth)) ** 2))
        for k, v in (("plain", plain), ("automatic", automatic))
    }
    assert error["automatic"] < 0.45 * error["plain"]  # measured: 0.31 -> 0.10-0.11
    if method == "tsvd":
        assert np.mean(result.parameter == 1) > 0.8


def test_automatic_regularisation_rejects_unknown_rules(half_car):
    with pytest.raises(InvalidOptionError, match="rule 'discrepancy' or 'upre'"):
        automatic_values(_relative(half_car, 0.01), INTERFACES, DOFS, DOFS, rule="gcv")


def test_std_column_round_trips_through_a_tidy_table(random_frf):
    measured = from_coherence(random_frf, 9)
    table = pd.concat([random_frf.to_frame(), uncertainty_columns(measured)], axis=1)
    assert list(table.columns[-4:]) == ["std", "magnitude_low", "magnitude_high", "band_valid"]
    row = table.iloc[5]  # line 0, output 2:+Y, input 5:+RZ
    assert (row.output, row.input) == ("2:+Y", "5:+RZ")
    assert row["std"] == pytest.approx(measured.uncertainty.std[0, 1, 2], rel=1e-15)
    shuffled = table.sample(frac=1.0, random_state=3)
    again = measured_from_table(random_frf, shuffled, source="rig.parquet")
    np.testing.assert_allclose(
        again.uncertainty.variance, measured.uncertainty.variance, rtol=1e-12
    )
    with pytest.raises(IngestError, match="rig.parquet: no 'std' column"):
        measured_from_table(random_frf, random_frf.to_frame(), source="rig.parquet")
    negative = table.assign(std=-table["std"])
    with pytest.raises(IngestError, match="finite and >= 0; row at 2.5 Hz"):
        measured_from_table(random_frf, negative, source="rig.parquet")
    with pytest.raises(IngestError, match="do not match FRF 'random'.*rows, expected"):
        measured_from_table(random_frf, table.iloc[1:], source="rig.parquet")

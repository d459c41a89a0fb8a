"""A virtual-point substructure's measured uncertainty, in a study: estimated on the
channels and impacts as measured, mapped through ``Y_qm = T_u Y T_f^T``.

Independent truth: for a fixed linear map of entries with independent circular errors
the variance of each result entry is ``sum_kl |T_u[i, k]|^2 |T_f[j, l]|^2 var[k, l]``,
written out here entry by entry.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline import run_study
from pipeline.config import load_config
from pipeline.io import read_frf, write_frf
from pipeline.noise.models import TestRig
from pipeline.plan import prepare
from pipeline.resources import data_path
from pipeline.uncertainty.check import rig_measurement
from pipeline.uncertainty.estimate import from_coherence
from pipeline.vpt.substructure import VirtualPointSubstructure

RIG = TestRig(0.03, averages=12, overlap=0.5)


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    """``half_car_vpt.toml`` with the body measured by a simulated test (coherence in
    the file) and ``uncertainty = { source = "coherence" }``."""
    folder = tmp_path_factory.mktemp("vp_uncertainty")
    shutil.copytree(data_path("half_car_vpt"), folder / "half_car_vpt")
    clean = read_frf(folder / "half_car_vpt" / "body_measured.parquet").to_kind("receptance")
    measured = rig_measurement(clean, RIG, np.random.default_rng(5)).frf
    write_frf(measured, folder / "half_car_vpt" / "body_noisy.parquet")
    text = data_path("half_car_vpt.toml").read_text()
    text = text.replace("body_measured.parquet", "body_noisy.parquet")
    text = text.replace(
        "[substructures.vpt]",
        'uncertainty = { source = "coherence", averages = 12, overlap = 0.5 }\n\n'
        "[substructures.vpt]",
        1,
    )
    text = text.replace("layout_check = { level = 0.02, trials = 20, seed = 1 }\n", "")
    path = folder / "study.toml"
    path.write_text(text)
    return path


def _expected_variance(channels_variance: np.ndarray, vp: VirtualPointSubstructure):
    transform = vp.transformation
    assert transform is not None and vp.measured is not None
    frf = vp.measured.frf
    rows = [frf.outputs.index(label) for label in transform.source_outputs]
    cols = [frf.inputs.index(label) for label in transform.source_inputs]
    var = channels_variance[:, rows][:, :, cols]
    t_u, t_f = np.abs(transform.t_u) ** 2, np.abs(transform.t_f) ** 2
    expected = np.zeros((var.shape[0], t_u.shape[0], t_f.shape[0]))
    for i in range(t_u.shape[0]):
        for j in range(t_f.shape[0]):
            for k in range(t_u.shape[1]):
                for m in range(t_f.shape[1]):
                    expected[:, i, j] += t_u[i, k] * t_f[j, m] * var[:, k, m]
    return expected


def test_the_vp_uncertainty_is_the_channels_mapped_through_the_transformation(study):
    plan = prepare(load_config(study))
    vp = plan.substructures[0]
    assert isinstance(vp, VirtualPointSubstructure) and vp.measured is not None
    estimate = plan.uncertainty.estimates[0]
    # the propagated estimate is on the placed VP receptance itself
    np.testing.assert_array_equal(estimate.frf.values, vp.receptance.values)
    channels = from_coherence(vp.measured.frf, 12, overlap=0.5)
    np.testing.assert_array_equal(channels.uncertainty.variance, vp.measured.uncertainty.variance)
    expected = _expected_variance(channels.uncertainty.variance, vp)
    np.testing.assert_allclose(estimate.uncertainty.variance, expected, rtol=1e-9, atol=0.0)
    assert expected.max() > 0


def test_a_study_couples_the_vp_uncertainty(study, tmp_path):
    result = run_study(study, out=tmp_path)
    coupled = result.uncertainty.coupled
    assert np.isfinite(coupled.uncertainty.std).all() and coupled.uncertainty.std.max() > 0
    relative = coupled.uncertainty.std / np.abs(coupled.frf.values)
    assert 1e-3 < float(np.median(relative)) < 0.05  # 3 % sensor noise, 12 averages
    # the bands are honest: the coupled result's actual error against the exact car,
    # in units of its std, has the median of a circular complex Gaussian's modulus
    # (Rayleigh: sqrt(ln 2) = 0.83)
    error = np.abs(result.coupled["lm-fbs"].values - result.references["direct"].values)
    assert 0.65 < float(np.median(error / coupled.uncertainty.std)) < 1.05


def test_the_outlier_test_judges_each_row_against_the_measured_noise(study):
    """With the uncertainty each VP's residual is compared with the noise it should have
    (a finite noise ratio, below the limit on this noise-only data); without it, not."""
    with_noise = prepare(load_config(study)).virtual_points["body"]
    plain = study.with_name("plain.toml")
    plain.write_text(
        study.read_text().replace(
            'uncertainty = { source = "coherence", averages = 12, overlap = 0.5 }\n', ""
        )
    )
    without = prepare(load_config(plain)).virtual_points["body"]
    for point, bare in zip(with_noise, without):
        for check, unchecked in (
            (point.sensor_check, bare.sensor_check),
            (point.impact_check, bare.impact_check),
        ):
            assert 0 < check.point_noise_ratio < check.limit
            assert np.isnan(unchecked.point_noise_ratio)
        assert not point.flagged_channels and not point.flagged_impacts

"""SEMM in a study: a ``model = "semm"`` substructure built, mixed, checked and coupled."""

from __future__ import annotations

import typing
import warnings

import numpy as np
import pytest

from pipeline.config import SemmTruncation, SemmVariant, load_config
from pipeline.coupling import couple
from pipeline.errors import ConfigError, SemmConsistencyWarning
from pipeline.io import write_frf
from pipeline.models.lumped import LumpedBuilder
from pipeline.plan import prepare
from pipeline.semm import VARIANTS
from pipeline.semm.substructure import SemmSubstructure
from pipeline.semm.truncation import RULES
from pipeline.study import run_study

AXIS = np.linspace(2.0, 60.0, 117)
CHAIN = [f"{n}:+Z" for n in range(1, 11)]
MEASURED_OUT = ["1:+Z", "2:+Z", "3:+Z", "5:+Z", "7:+Z", "8:+Z"]
MEASURED_IN = ["1:+Z", "5:+Z", "8:+Z"]


def chain(stiffness: float = 2e4):
    builder = LumpedBuilder(CHAIN)
    for label in CHAIN:
        builder.mass(label, 0.5)
    for a, b in zip(CHAIN, CHAIN[1:]):
        builder.spring(a, b, stiffness).damper(a, b, 3.0)
    return builder.build()


def numerical_table(stiffness: float) -> str:
    masses = ", ".join(f'"{d}" = 0.5' for d in CHAIN)
    springs = ", ".join(f'["{a}", "{b}", {stiffness}]' for a, b in zip(CHAIN, CHAIN[1:]))
    dampers = ", ".join(f'["{a}", "{b}", 3.0]' for a, b in zip(CHAIN, CHAIN[1:]))
    return (
        f'numerical = {{ model = "lumped", masses = {{ {masses} }}, springs = [{springs}],'
        f" dampers = [{dampers}] }}"
    )


def write_study(
    tmp_path, *, stiffness: float = 2e4, flip: str | None = None, extra: str = ""
) -> object:
    truth = chain().frf(AXIS).select(MEASURED_OUT, MEASURED_IN)
    if flip is not None:
        values = truth.values.copy()
        values[:, MEASURED_OUT.index(flip)] *= -1
        truth = truth.with_values(values)
    write_frf(truth, tmp_path / "measured.parquet")
    path = tmp_path / "study.toml"
    path.write_text(
        '[study]\nname = "mixed"\n[frequency]\nstart_hz = 2.0\nstop_hz = 60.0\nlines = 117\n'
        f'[[substructures]]\nname = "beam"\nmodel = "semm"\n{numerical_table(stiffness)}\n'
        'experimental = { file = "measured.parquet" }\n'
        + extra
        + '[[substructures]]\nname = "mount"\nmodel = "lumped"\nmasses = { "100:+Z" = 1.0 }\n'
        'springs = [["100:+Z", "ground", 3e4]]\n'
        '[coupling]\ninterfaces = [["10:+Z", "100:+Z"]]\nmethods = ["lm-fbs"]\n'
    )
    return path


def test_an_exact_model_and_measurement_couple_as_the_assembly(tmp_path):
    result = run_study(write_study(tmp_path))
    mixed = result.plan.substructures[0]
    assert isinstance(mixed, SemmSubstructure)
    np.testing.assert_allclose(
        mixed.receptance.values,
        chain().frf(AXIS).values,
        rtol=1e-8,
        atol=1e-8 * np.abs(chain().frf(AXIS).values).max(),
    )
    mount = LumpedBuilder(["100:+Z"]).mass("100:+Z", 1.0).spring("100:+Z", None, 3e4).build()
    exact = couple([chain().frf(AXIS), mount.frf(AXIS)], [("10:+Z", "100:+Z")])
    coupled = result.coupled["lm-fbs"].select(exact.outputs, exact.inputs)
    scale = np.abs(exact.values).max(axis=0)
    assert (np.abs(coupled.values - exact.values) / scale).max() < 1e-8


def test_a_stiffness_error_is_corrected_at_the_unmeasured_interface(tmp_path):
    plan = prepare(load_config(write_study(tmp_path, stiffness=2.2e4)))
    mixed = plan.substructures[0]
    truth = chain().frf(AXIS).component("10:+Z", "10:+Z")

    def error(frf):
        return np.median(np.abs(frf.component("10:+Z", "10:+Z") - truth) / np.abs(truth))

    assert error(mixed.receptance) < 0.5 * error(mixed.numerical)
    assert mixed.summary()["variant"] == "fully-extended"
    assert mixed.summary()["measured_outputs"] == MEASURED_OUT


def test_a_flipped_channel_is_warned_and_listed(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_study(write_study(tmp_path, flip="2:+Z"))
    semm_warnings = [w for w in caught if issubclass(w.category, SemmConsistencyWarning)]
    assert semm_warnings and "2:+Z" in str(semm_warnings[0].message)
    assert result.plan.substructures[0].summary()["flagged_channels"] == ["2:+Z"]


def test_a_clean_measurement_raises_no_consistency_warning(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        prepare(load_config(write_study(tmp_path, stiffness=2.1e4)))
    assert not [w for w in caught if issubclass(w.category, SemmConsistencyWarning)]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            'semm = { variant = "basic", truncation = "rank" }\n',
            r"substructures\[0\]\.semm: SEMM truncation: rank .*needed",
        ),
        ('semm = { variant = "sideways" }\n', r"semm\.variant: expected one of"),
    ],
)
def test_bad_semm_options_name_their_key(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message):
        prepare(load_config(write_study(tmp_path, extra=extra)))


def test_bad_semm_entries_name_their_key(tmp_path):
    path = write_study(tmp_path)
    text = path.read_text()
    path.write_text(text.replace('experimental = { file = "measured.parquet" }\n', ""))
    with pytest.raises(
        ConfigError,
        match=r"substructures\[0\]: model = 'semm' needs "
        "experimental",
    ):
        prepare(load_config(path))
    path.write_text(text.replace('model = "lumped", masses', 'model = "semm", masses'))
    with pytest.raises(
        ConfigError,
        match=r"substructures\[0\]\.numerical\.model: a numerical "
        "model is one of",
    ):
        prepare(load_config(path))
    path.write_text(text.replace('model = "lumped", masses', 'model = "lumped", modes = 3, masses'))
    with pytest.raises(
        ConfigError, match=r"substructures\[0\]\.numerical\.modes: applies to model = 'matrices'"
    ):
        prepare(load_config(path))
    path.write_text(text.replace('"measured.parquet"', '"missing.parquet"'))
    with pytest.raises(ConfigError, match=r"substructures\[0\]\.experimental\.file"):
        prepare(load_config(path))
    path.write_text(text + '[reference]\nmodel = "assembled"\n')
    with pytest.raises(
        ConfigError,
        match=r"reference\.model: 'assembled' needs every "
        r"substructure analytic.*substructures\[0\]",
    ):
        prepare(load_config(path))


def test_the_config_vocabularies_are_the_semm_modules():
    assert typing.get_args(SemmVariant) == VARIANTS
    assert set(typing.get_args(SemmTruncation)) == set(RULES)


def test_the_example_mixes_the_frame_and_reports_it(tmp_path):
    from pipeline.resources import data_path

    result = run_study(data_path("semm_frame.toml"), tmp_path / "run")
    mixed = result.plan.substructures[0]
    assert mixed.summary()["flagged_channels"] == []
    html = (tmp_path / "run" / "report.html").read_text()
    assert "SEMM" in html and "an unmeasured output: numerical model and hybrid" in html


def test_pipeline_semm_is_callable_and_its_modules_import():
    import pipeline
    import pipeline.semm.consistency as consistency

    numerical = chain(2.2e4).frf(AXIS)
    measured = chain().frf(AXIS).select(MEASURED_OUT, MEASURED_IN)
    hybrid = pipeline.semm(numerical, measured, "basic", truncation="none")
    np.testing.assert_array_equal(
        hybrid.values, pipeline.semm.semm(numerical, measured, "basic", truncation="none").values
    )
    assert consistency.channel_consistency is pipeline.semm.channel_consistency

"""[tpa] and [[joints]] in a study: read, checked, computed, written and reported."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from benchmarks import tpa_example as rig
from pipeline.config import load_config
from pipeline.errors import ConfigError
from pipeline.io import write_frf
from pipeline.plan import prepare
from pipeline.resources import data_path
from pipeline.study import run_study


def exact_pump_files(folder) -> None:
    """The pump example's bench files without noise."""
    on_bench = rig.build(rig.PUMP, rig.BENCH, merge=rig.PUMP_ON_BENCH)
    channels = rig.INDICATORS + rig.VALIDATION
    write_frf(on_bench.frf(rig.AXIS).select(channels, rig.INTERFACE), folder / "in_situ.csv")
    rig.spectra(
        rig.operating_accelerations(on_bench, channels), channels, "operational"
    ).to_frame().to_csv(folder / "operational.csv", index=False)


def pump_config(tmp_path, **changes: str):
    text = data_path("tpa_pump.toml").read_text().replace("tpa_pump/", "")
    for old, new in changes.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "pump.toml"
    path.write_text(text)
    return path


def test_exact_bench_data_predict_the_targets_of_the_new_assembly(tmp_path):
    exact_pump_files(tmp_path)
    result = run_study(pump_config(tmp_path), tmp_path / "run")
    on_frame = rig.build(rig.PUMP, rig.FRAME, merge=rig.PUMP_ON_FRAME)
    truth = rig.operating_accelerations(on_frame, rig.TARGETS)
    predicted = result.analyses["tpa"].predicted.stacked
    assert np.abs(predicted - truth).max() / np.abs(truth).max() < 1e-8
    table = pd.read_parquet(tmp_path / "run" / "tpa.parquet")
    assert list(table.columns) == ["quantity", "case", "frequency_hz", "dof", "real", "imag"]
    assert set(table.quantity) == {
        "blocked_force",
        "predicted",
        "validation_predicted",
        "validation_measured",
    }
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())["tpa"]
    assert summary["validation"]["overall_error"] < 1e-8
    assert summary["blocked_forces"]["indicators"] == list(rig.INDICATORS)
    html = (tmp_path / "run" / "report.html").read_text()
    assert "Blocked-force TPA" in html and "On-board validation at 31:+Z" in html


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {
                'indicators = ["11:+Z", "12:+Z", "24:+Z", "25:+Z", "26:+Z"]': (
                    'indicators = ["24:+Z"]'
                )
            },
            r"tpa\.indicators: 1 indicator\(s\) for 2 interface DoFs",
        ),
        (
            {'targets = ["29:+Z", "30:+Z"]': 'targets = ["29:+Z", "77:+Z"]'},
            r"tpa\.targets: \['77:\+Z'\] are not among the DoFs of the coupled result",
        ),
        (
            {'validation = ["31:+Z"]': 'validation = ["24:+Z"]'},
            r"tpa\.validation: \['24:\+Z'\] are indicators too",
        ),
        ({"lines = 391": "lines = 300"}, r"tpa\.responses: operational\.csv has 391 lines"),
        (
            {'interface = ["11:+Z", "12:+Z"]': 'interface = ["11:+Z", "13:+Z"]'},
            r"tpa\.interface: \['13:\+Z'\] are not among the inputs of tpa\.assembly",
        ),
        ({'responses_read = { kind = "acceleration" }': ""}, r"tpa\.responses: .*pass kind="),
    ],
)
def test_bad_tpa_sections_are_refused_before_computing(tmp_path, change, message):
    exact_pump_files(tmp_path)
    with pytest.raises(ConfigError, match=message):
        prepare(load_config(pump_config(tmp_path, **change)))


def test_the_pump_example_predicts_within_the_issue_bounds():
    """1 % noise on the bench FRFs and responses: dB error of the predicted targets."""
    result = run_study(data_path("tpa_pump.toml"))
    truth = pd.read_csv(data_path("tpa_pump", "true_targets.csv"))
    predicted = (
        result.analyses["tpa"]
        .predicted.to_frame()
        .merge(truth, on=["case", "frequency_hz", "output"], suffixes=("", "_true"))
    )
    db = 20 * np.log10(
        np.hypot(predicted.real, predicted.imag)
        / np.hypot(predicted.real_true, predicted.imag_true)
    )
    assert len(predicted) == 2 * 2 * rig.AXIS.size
    assert np.median(np.abs(db)) < 0.12 and np.percentile(np.abs(db), 95) < 1.0


def joint_config(tmp_path, assembly_file: str) -> object:
    text = (
        data_path("joint_bushing.toml")
        .read_text()
        .replace("joint_bushing/assembly.uff", assembly_file)
    )
    path = tmp_path / "joint.toml"
    path.write_text(text)
    return path


def test_an_exact_assembly_gives_the_bushing_and_it_couples_back(tmp_path):
    a, b = rig.BUSHING["pair"]
    bushing = {
        "masses": {},
        "springs": [(a, b, rig.BUSHING["stiffness"])],
        "dampers": [(a, b, rig.BUSHING["damping"])],
    }
    assembly = rig.build(rig.PART_A, rig.PART_B, bushing, merge={"22:+Z": "12:+Z"})
    exact = assembly.frf(rig.AXIS).select(rig.JOINT_DOFS, rig.JOINT_DOFS)
    write_frf(exact, tmp_path / "assembly.parquet")
    result = run_study(joint_config(tmp_path, "assembly.parquet"), tmp_path / "run")
    (joint,) = json.loads((tmp_path / "run" / "summary.json").read_text())["joints"]
    assert joint["stiffness_n_per_m"] == pytest.approx(rig.BUSHING["stiffness"], rel=1e-6)
    assert joint["damping_ns_per_m"] == pytest.approx(rig.BUSHING["damping"], rel=1e-6)
    table = pd.read_parquet(tmp_path / "run" / "joints.parquet")
    assert list(table.columns) == ["pair", "frequency_hz", "real", "imag"]
    compliance = joint["compliance"]
    reuse = joint_config(tmp_path, "assembly.parquet")
    head = (
        reuse.read_text()
        .split("[[joints]]")[0]
        .replace(
            'interfaces = [["12:+Z", "22:+Z"]]',
            'interfaces = [["12:+Z", "22:+Z"], ["13:+Z", "23:+Z"]]',
        )
    )
    reuse.write_text(
        head + f"[[coupling.compliance]]\npair = {json.dumps(compliance['pair'])}\n"
        f"stiffness = {compliance['stiffness']!r}\n"
        f"damping = {compliance['damping']!r}\n"
    )
    coupled = run_study(reuse).coupled["lm-fbs"].select(rig.JOINT_DOFS[:2], rig.JOINT_DOFS[:2])
    target = exact.select(rig.JOINT_DOFS[:2], rig.JOINT_DOFS[:2]).values
    assert np.abs(coupled.values - target).max() / np.abs(target).max() < 1e-6
    assert result.analyses["joints"][0].fit.pair == ("13:+Z", "23:+Z")


def test_the_bushing_example_recovers_the_joint_within_the_issue_bounds():
    (joint,) = run_study(data_path("joint_bushing.toml")).analyses["joints"]
    assert joint.fit.stiffness_n_per_m == pytest.approx(rig.BUSHING["stiffness"], rel=0.01)
    assert joint.fit.damping_ns_per_m == pytest.approx(rig.BUSHING["damping"], rel=0.02)


def test_a_joint_on_unknown_dofs_is_refused(tmp_path):
    path = joint_config(tmp_path, str(data_path("joint_bushing", "assembly.uff")))
    path.write_text(
        path.read_text().replace('pair = ["13:+Z", "23:+Z"]', 'pair = ["13:+Z", "99:+Z"]')
    )
    with pytest.raises(ConfigError, match=r"joints\[0\]\.pair: \['99:\+Z'\] are no DoF"):
        prepare(load_config(path))

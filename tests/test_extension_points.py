"""Each kind of extension is one entry in its table: a dummy of each, registered for a
test only, runs through a whole study.

- A coupling method is its :class:`pipeline.registry.Method`: it runs through
  ``couple``, a study and both evaluation paths of the noise study.
- An FRF file format is its :class:`pipeline.io.formats.FileFormat`: ``read_frf``,
  ``write_frf`` and a study's ``file =`` source read it.
- A noise model is its class in :data:`pipeline.noise.models.MODEL_CLASSES`.
- A report section is its entry in :data:`pipeline.report.validation.SECTIONS`.
- A config section (an analysis after coupling) is its dataclass in
  :data:`pipeline.config_sections.ANALYSIS_SECTIONS` and its plan, run, table and
  summary in :data:`pipeline.analyses.ANALYSES`.
- A model type is its options dataclass in :data:`pipeline.config_models.MODEL_TYPES`
  and its builder in :data:`pipeline.modules.BUILDERS`.

The dummy, ``dual-transposed``, is the dual (LM-FBS) formula with the transposed row
block ``(Y B^T)^T`` on any number of substructures: a combination of capabilities the
shipped methods do not have (``jetmundsen`` has the same row block but couples two at a
time, eq. 10).  On reciprocal data it must equal ``lm-fbs``; on noisy (non-reciprocal)
draws it must equal ``jetmundsen``, which makes the same assumption.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import (
    analyses,
    choices,
    config_models,
    config_parse,
    config_sections,
    modules,
    registry,
)
from pipeline.compare import peaks
from pipeline.config import NoiseCase, NoiseSection, config_from_document, load_config
from pipeline.coupling import couple, point_masses
from pipeline.coupling.thresholds import PathThresholds
from pipeline.errors import ConfigError
from pipeline.frf import FRF
from pipeline.io import formats, read_frf, write_frf
from pipeline.models.lumped import LumpedBuilder
from pipeline.noise.models import MODEL_CLASSES, Proportional
from pipeline.noise.study import run_noise_study
from pipeline.report import validation
from pipeline.resources import data_path
from pipeline.study import run_study
from tests.noise_helpers import half_car_problem

DUMMY = "dual-transposed"


def _read_npz(path, *, kind="accelerance"):
    with np.load(path) as data:
        return FRF(
            data["frequency"],
            data["values"],
            tuple(data["outputs"]),
            tuple(data["inputs"]),
            kind=kind,
            name=Path(path).stem,
        )


def _write_npz(frf, path, *, overwrite=False):
    path = Path(path)
    with path.open("wb" if overwrite else "xb") as out:
        np.savez(
            out,
            frequency=frf.frequency,
            values=frf.values,
            outputs=np.array(frf.outputs),
            inputs=np.array(frf.inputs),
        )
    return path


@pytest.fixture
def dummy_format(monkeypatch):
    """FRFs as a numpy archive (``.frfz``), for this test only."""
    found = formats.FileFormat("frfz", (".frfz",), _read_npz, _write_npz)
    monkeypatch.setattr(formats, "FORMATS", formats.FORMATS + (found,))
    return found


class Doubled(Proportional):
    """Proportional noise at twice the level: a noise model of its own."""

    def std(self, values):
        return (2 * self.level) * np.abs(values)


@pytest.fixture
def dummy_noise_model(monkeypatch):
    """The model's class and its name in the table of allowed values, for this test."""
    monkeypatch.setitem(MODEL_CLASSES, "doubled", Doubled)
    monkeypatch.setattr(choices, "NOISE_MODELS", (*choices.NOISE_MODELS, "doubled"))
    return "doubled"


@pytest.fixture
def dummy_method(monkeypatch):
    """The registry with one more method, for this test only."""
    method = registry.Method(DUMMY, "transposed", style=(("color", "#000000"), ("lw", 0.8)))
    monkeypatch.setattr(registry, "METHODS", registry.METHODS + (method,))
    monkeypatch.setitem(registry._BY_NAME, DUMMY, method)
    return method


def test_the_dummy_method_couples_labelled_frfs(dummy_method):
    frequency = np.linspace(1.0, 50.0, 40)
    a = (
        LumpedBuilder(["a1", "a2"], name="A")
        .mass("a1", 2.0)
        .mass("a2", 1.0)
        .spring("a1", "a2", 3e4)
        .damper("a1", "a2", 5.0)
        .build()
        .frf(frequency)
    )
    b = point_masses(frequency, {"b1": 4.0}, name="B")
    c = point_masses(frequency, {"c1": 0.5}, name="C")
    pairs = [("a1", "b1"), ("a2", "c1")]
    dummy = couple([a, b, c], pairs, method=DUMMY)  # three at once: not successive
    np.testing.assert_allclose(dummy.values, couple([a, b, c], pairs).values, rtol=1e-12)


def test_the_dummy_method_runs_through_a_study(dummy_method, tmp_path):
    """From the TOML file on: the config accepts the name because the registry has it."""
    text = data_path("lumped_chain.toml").read_text()
    study = tmp_path / "study.toml"
    study.write_text(
        text.replace('methods = ["lm-fbs", "jetmundsen"]', f'methods = ["lm-fbs", "{DUMMY}"]')
    )
    result = run_study(study, out=tmp_path / "out")
    tmp_path = tmp_path / "out"
    assert set(result.coupled) == {"lm-fbs", DUMMY}
    assert float(np.max(result.errors[DUMMY])) < 1e-9  # against the assembled model
    written = (tmp_path / "frf.parquet").read_bytes()
    assert DUMMY.encode() in written and (tmp_path / "report.html").is_file()


@pytest.mark.parametrize("path", ["kernel", "arrays"])
def test_the_dummy_method_runs_in_the_noise_study(dummy_method, path):
    problem = half_car_problem(np.linspace(0.05, 30.0, 120))
    if path == "arrays":  # the array code, as above the compiled kernel's size
        problem = dataclasses.replace(problem, thresholds=PathThresholds(kernel_max_dofs=0))
    section = NoiseSection(
        seed=4,
        trials=40,
        methods=("lm-fbs", "jetmundsen", DUMMY),
        cases=(NoiseCase(models=("proportional",), levels=(0.02,)),),
    )
    stats = run_noise_study(problem, section, [1.0]).levels[0]
    lm, jm, dummy = (stats.methods.index(m) for m in ("lm-fbs", "jetmundsen", DUMMY))
    np.testing.assert_allclose(stats.rel_error_rms[dummy], stats.rel_error_rms[jm], rtol=1e-6)
    assert stats.max_difference[DUMMY] == pytest.approx(
        stats.max_difference["jetmundsen"], rel=1e-6
    )
    assert not np.allclose(stats.rel_error_rms[dummy], stats.rel_error_rms[lm], rtol=1e-3)


def test_a_file_format_is_its_table_entry(dummy_format, tmp_path):
    """A rig substructure written as ``.frfz`` is read back, and a study coupling it gives
    bitwise what the study on the shipped UFF file gives."""
    config = load_config(data_path("rig_files.toml"))
    shipped = config.substructures[1]
    assert str(shipped.file).endswith("B.uff")
    frfz = write_frf(read_frf(config.resolve(str(shipped.file))), tmp_path / "B.frfz")
    assert read_frf(frfz).outputs == read_frf(config.resolve(str(shipped.file))).outputs
    changed = dataclasses.replace(shipped, file=str(frfz))
    subs = (config.substructures[0], changed)
    ours = run_study(dataclasses.replace(config, substructures=subs))
    theirs = run_study(config)
    for method in theirs.coupled:
        np.testing.assert_array_equal(ours.coupled[method].values, theirs.coupled[method].values)


def test_a_noise_model_is_its_table_entry(dummy_noise_model):
    """The dummy model at level L draws what proportional noise at 2 L draws."""
    problem = half_car_problem(np.linspace(0.05, 30.0, 80))

    def run(model, level):
        section = NoiseSection(
            seed=9, trials=30, cases=(NoiseCase(models=(model,), levels=(level,)),)
        )
        return run_noise_study(problem, section, [1.0]).levels[0]

    doubled, proportional = run(dummy_noise_model, 0.01), run("proportional", 0.02)
    np.testing.assert_array_equal(doubled.rel_error_rms, proportional.rel_error_rms)
    assert doubled.rel_error_rms.max() > 1e-3
    # a study file names it like any other model; a name in no table is refused
    path = data_path("half_car_noise.toml")
    document = tomllib.loads(path.read_text())
    document["noise"]["cases"][0]["models"] = [dummy_noise_model]
    config = config_from_document(document, path)
    assert config.noise is not None and config.noise.cases[0].models == (dummy_noise_model,)
    document["noise"]["cases"][0]["models"] = ["tripled"]
    with pytest.raises(ConfigError, match=r"models\[0\]: expected one of \[.*'doubled'\]"):
        config_from_document(document, path)


def test_a_report_section_is_its_table_entry(monkeypatch, tmp_path):
    def add_summary_of_methods(report, result):
        report.section("Methods at a glance")
        report.add_text(f"{len(result.coupled)} coupled methods: {', '.join(result.coupled)}.")

    monkeypatch.setattr(validation, "SECTIONS", (*validation.SECTIONS, add_summary_of_methods))
    run_study(data_path("lumped_chain.toml"), out=tmp_path)
    html = (tmp_path / "report.html").read_text()
    assert "<h2>Methods at a glance</h2>" in html
    assert "2 coupled methods: lm-fbs, jetmundsen." in html
    assert html.index("<h2>Provenance</h2>") < html.index("<h2>Methods at a glance</h2>")


@dataclasses.dataclass(frozen=True)
class ChainOptions:
    """``model = "chain"``: equal masses in a line, equal springs between neighbours and
    to the ground."""

    dofs: tuple[str, ...] = config_parse.documented("DoFs in chain order")
    mass: float = config_parse.documented("kg per DoF")
    stiffness: float = config_parse.documented("N/m between neighbours")
    ground: float = config_parse.documented("N/m from each DoF to the ground", 0.0)


def build_chain(name, options, context, where, problems):
    if options.mass <= 0:
        problems.append(f"{where}.mass: must be > 0 kg, got {options.mass}")
        return None
    builder = LumpedBuilder(list(options.dofs), name=name)
    for dof in options.dofs:
        builder.mass(dof, options.mass)
        if options.ground:
            builder.spring(dof, None, options.ground)
    for a, b in zip(options.dofs, options.dofs[1:]):
        builder.spring(a, b, options.stiffness)
    return builder.build()


@pytest.fixture
def dummy_model_type(monkeypatch):
    """A model type is its options dataclass and its builder, for this test only."""
    monkeypatch.setitem(config_models.MODEL_TYPES, "chain", ChainOptions)
    monkeypatch.setitem(modules.BUILDERS, "chain", build_chain)
    return "chain"


def _floor_document(floor: dict) -> tuple[dict, Path]:
    path = data_path("lumped_chain.toml")
    document = tomllib.loads(path.read_text())
    document["substructures"][2] = {"name": "floor", **floor}
    return document, path


def test_a_model_type_is_its_table_entry(dummy_model_type, tmp_path):
    """The floor of ``lumped_chain.toml`` as a chain gives bitwise what the same floor as
    a lumped module gives; the chain's keys are its own."""
    chain = {"model": "chain", "dofs": ["g1", "g2"], "mass": 80.0, "stiffness": 3e5}
    lumped = {
        "model": "lumped",
        "masses": {"g1": 80.0, "g2": 80.0},
        "springs": [["g1", "ground", 1e6], ["g2", "ground", 1e6], ["g1", "g2", 3e5]],
    }
    results = []
    for floor in ({**chain, "ground": 1e6}, lumped):
        config = config_from_document(*_floor_document(floor))
        results.append(run_study(config, out=tmp_path / floor["model"]))
    ours, theirs = results
    for method in theirs.coupled:
        np.testing.assert_array_equal(ours.coupled[method].values, theirs.coupled[method].values)
    assert float(np.max(ours.errors["lm-fbs"])) < 1e-9  # against the assembled model
    assert "model = chain" in (tmp_path / "chain" / "report.html").read_text()
    with pytest.raises(
        ConfigError, match=r"substructures\[2\]\.masses: applies to model = 'lumped'"
    ):
        config_from_document(*_floor_document({**chain, "masses": {"g1": 1.0}}))
    with pytest.raises(ConfigError, match=r"substructures\[2\]\.stiffness: missing required"):
        config_from_document(*_floor_document({"model": "chain", "dofs": ["g1"], "mass": 1.0}))
    with pytest.raises(ConfigError, match=r"substructures\[2\]\.mass: must be > 0 kg"):
        run_study(config_from_document(*_floor_document({**chain, "mass": 0.0})))


@dataclasses.dataclass(frozen=True)
class PeaksSection:
    """``[peaks]``: the resonances of one coupled component."""

    component: tuple[str, str] = config_parse.documented("(output, input) DoFs")
    prominence_db: float = config_parse.documented("minimum prominence, dB", 3.0)


def plan_peaks(section, setting, problems):
    unknown = [d for d in section.component if d not in setting.dofs]
    if unknown:
        problems.append(f"peaks.component: {unknown} are no DoF of the coupled result")
        return None
    return section


def run_peaks(section, coupled):
    frf = coupled.assembly
    found, _ = peaks(
        frf.frequency, frf.component(*section.component), prominence_db=section.prominence_db
    )
    return found


@pytest.fixture
def dummy_section(monkeypatch):
    """A config section is its entry in ANALYSIS_SECTIONS and its analysis in ANALYSES
    (and, for a report section, its entry in SECTIONS), for this test only."""
    monkeypatch.setitem(
        config_sections.ANALYSIS_SECTIONS, "peaks", config_parse.Section(PeaksSection, "peaks")
    )
    monkeypatch.setitem(
        analyses.ANALYSES,
        "peaks",
        analyses.Analysis(
            plan=plan_peaks,
            run=run_peaks,
            table=lambda found: pd.DataFrame({"frequency_hz": found}),
            summary=lambda found: {"resonances_hz": [round(float(f), 6) for f in found]},
            sources=lambda section: (),
            file="peaks.parquet",
        ),
    )

    def add_peaks(report, result):
        if "peaks" in result.analyses:
            report.section("Resonances")
            report.add_text(f"{len(result.analyses['peaks'])} resonances.")

    monkeypatch.setattr(validation, "SECTIONS", (*validation.SECTIONS, add_peaks))


def test_a_config_section_is_its_table_entry(dummy_section, tmp_path):
    path = data_path("lumped_chain.toml")
    document = tomllib.loads(path.read_text())
    document["peaks"] = {"component": ["e_f", "e_f"]}
    result = run_study(config_from_document(document, path), out=tmp_path)
    frf = result.coupled["lm-fbs"]
    expected, _ = peaks(frf.frequency, frf.component("e_f", "e_f"), prominence_db=3.0)
    assert expected.size >= 2  # the machine's heave and pitch, at least
    written = pd.read_parquet(tmp_path / "peaks.parquet")
    np.testing.assert_array_equal(written["frequency_hz"], expected)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["peaks"]["resonances_hz"] == [round(float(f), 6) for f in expected]
    assert summary["config"]["peaks"] == {"component": ["e_f", "e_f"], "prominence_db": 3.0}
    assert f"{expected.size} resonances." in (tmp_path / "report.html").read_text()
    document["peaks"] = {"component": ["e_f", "e_f"], "prominence": 3.0}
    with pytest.raises(ConfigError, match=r"peaks\.prominence: unknown key"):
        config_from_document(document, path)
    document["peaks"] = {"component": ["e_f", "nowhere"]}
    with pytest.raises(ConfigError, match=r"peaks\.component: \['nowhere'\] are no DoF"):
        run_study(config_from_document(document, path))
    assert "peaks" not in config_from_document(tomllib.loads(path.read_text()), path).analyses

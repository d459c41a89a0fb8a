"""The optional analyses a study runs after coupling: each one entry of :data:`ANALYSES`.

An analysis is a section of the study file (its key and dataclass in
:data:`pipeline.config_sections.ANALYSIS_SECTIONS`) and, here, what the study does with
it: ``plan`` reads and checks its inputs before anything is computed (problems
appended with their key paths), ``run`` computes it once the study has coupled, and its
result becomes a table (``file``), a ``summary.json`` entry under its key and, when
the report has a section for it (:data:`pipeline.report.validation.SECTIONS`), a
report section.  ``[tpa]`` (blocked-force TPA) and ``[[joints]]`` (joint
identification) are the shipped ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import registry
from pipeline.config import StudyConfig
from pipeline.frf import FRF
from pipeline.problems import Problems
from pipeline.tpa.study import TpaResult, plan_joints, plan_tpa, run_joints, run_tpa


@dataclass(frozen=True)
class Setting:
    """What an analysis' ``plan`` sees besides its section.

    Attributes
    ----------
    config : StudyConfig
        The study (paths resolve against its file).
    frequency : ndarray, shape (n_freq,)
        The study's axis, Hz.
    dofs : tuple of str
        DoFs of the coupled results.
    labels : tuple of str
        Every substructure's DoF labels.
    """

    config: StudyConfig
    frequency: np.ndarray
    dofs: tuple[str, ...]
    labels: tuple[str, ...]


@dataclass(frozen=True)
class Coupled:
    """What an analysis' ``run`` sees: the study's coupled results and its parts.

    Attributes
    ----------
    results : mapping of str to FRF
        The coupled assembly by method.
    parts : sequence of FRF
        Each substructure's receptance, as coupled.
    interfaces : tuple of (str, str)
        The ``[coupling]`` pairs.
    """

    results: Mapping[str, FRF]
    parts: Sequence[FRF]
    interfaces: tuple[tuple[str, str], ...]

    @property
    def assembly(self) -> FRF:
        """The coupled assembly: the ``lm-fbs`` result, else the first method's."""
        return self.results.get(registry.LM_FBS, next(iter(self.results.values())))


@dataclass(frozen=True)
class Analysis:
    """One optional analysis of a study.

    Attributes
    ----------
    plan : callable
        ``plan(section, setting, problems) -> inputs or None`` (None: problems appended).
    run : callable
        ``run(inputs, coupled) -> result``.
    table : callable
        ``table(result) -> DataFrame``, written as ``file``.
    summary : callable
        ``summary(result) -> JSON-ready value``, ``summary.json[key]``.
    sources : callable
        ``sources(inputs) -> tuple of Path``: the files it read, for provenance.
    file : str
        Its table's file name in the run folder.
    """

    plan: Callable[[Any, Setting, Problems], Any]
    run: Callable[[Any, Coupled], Any]
    table: Callable[[Any], pd.DataFrame]
    summary: Callable[[Any], Any]
    sources: Callable[[Any], tuple[Path, ...]]
    file: str


#: Every analysis by its section's key, in the order they run and are summarised.
ANALYSES: dict[str, Analysis] = {
    "tpa": Analysis(
        plan=lambda section, at, problems: plan_tpa(
            section, at.config, at.frequency, at.dofs, problems
        ),
        run=lambda inputs, coupled: run_tpa(inputs, coupled.assembly),
        table=TpaResult.table,
        summary=TpaResult.summary,
        sources=lambda inputs: inputs.sources,
        file="tpa.parquet",
    ),
    "joints": Analysis(
        plan=lambda sections, at, problems: (
            plan_joints(sections, at.config, at.frequency, at.labels, problems) or None
        ),
        run=lambda inputs, coupled: run_joints(inputs, coupled.parts, coupled.interfaces),
        table=lambda joints: pd.concat([j.table() for j in joints], ignore_index=True),
        summary=lambda joints: [j.summary() for j in joints],
        sources=lambda inputs: tuple(path for joint in inputs for path in joint.sources),
        file="joints.parquet",
    ),
}


def plan_analyses(setting: Setting, problems: Problems) -> dict[str, Any]:
    """The inputs of every analysis the study's file has a section for, by key."""
    planned = {}
    for key, section in setting.config.analyses.items():
        inputs = ANALYSES[key].plan(section, setting, problems)
        if inputs is not None:
            planned[key] = inputs
    return planned


def analysis_files() -> tuple[str, ...]:
    """The file names of every analysis' table."""
    return tuple(analysis.file for analysis in ANALYSES.values())

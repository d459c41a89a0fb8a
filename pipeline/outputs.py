"""The files of a run: their names, the refusal to overwrite, all-or-nothing writing.

Below the report and the runner: :mod:`pipeline.study` and :mod:`pipeline.sweep`
render their report, then hand the bytes, tables and summary to :func:`write_run`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from pipeline.analyses import analysis_files
from pipeline.io import run_folder

OUTPUT_FILES = ("report.html", "frf.parquet", "summary.json")
#: Written beside OUTPUT_FILES when the study has a [noise] section.
NOISE_FILE = "noise.parquet"
#: A sweep writes report.html, summary.json and these (see the README, "Noise studies and
#: sweeps on a Dask cluster").
SWEEP_FILE, SWEEP_NOISE_FILE = "sweep.parquet", "sweep_noise.parquet"


def run_files() -> tuple[str, ...]:
    """Every file a run of any kind writes (an analysis' table too, :mod:`pipeline.analyses`)."""
    return (*OUTPUT_FILES, NOISE_FILE, SWEEP_FILE, SWEEP_NOISE_FILE, *analysis_files())


@contextmanager
def timed(timings: dict[str, float], stage: str) -> Iterator[None]:
    """Add the wall time of the ``with`` block to ``timings[stage]`` (seconds)."""
    start = time.perf_counter()
    yield
    timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - start


def existing_outputs(out_dir: Path) -> list[Path]:
    """Output files of a previous run (of any kind) in ``out_dir``."""
    return run_folder.existing_outputs(out_dir, run_files())


def refuse_existing(out_dir: Path, overwrite: bool) -> None:
    """Raise if ``out_dir`` cannot be written, or holds a previous run and not ``overwrite``.

    Raises
    ------
    OutputTargetError
        ``out_dir`` is a file, or not writable.
    ConfigError
        Naming the files found and the fix.
    """
    run_folder.refuse_existing(out_dir, overwrite, run_files())


def write_run(
    out_dir: Path,
    report_html: bytes,
    tables: Mapping[str, pd.DataFrame],
    document: dict[str, Any],
    timings: dict[str, float],
    *,
    overwrite: bool = False,
) -> list[Path]:
    """Write a run's report, Parquet tables and summary into ``out_dir``, all or nothing.

    See :func:`pipeline.io.run_folder.commit_run`: under the folder's lock, every
    file is staged before any is moved into place, so a failure leaves the folder
    as it was.  Files of :func:`run_files` that this run does not write (a
    previous run's noise or sweep tables) are removed: they would be stale.
    ``document["timings_s"]`` is set from ``timings`` last, to include the writing.
    """

    def write_summary(path: Path) -> None:
        document["timings_s"] = {s: round(t, 4) for s, t in timings.items()}
        path.write_bytes(json.dumps(document, indent=2).encode("utf-8"))

    writers = {
        "report.html": lambda path: path.write_bytes(report_html),
        **{
            name: lambda path, frame=frame: frame.to_parquet(path, index=False)
            for name, frame in tables.items()
        },
        "summary.json": write_summary,
    }
    with timed(timings, "write"):
        return run_folder.commit_run(out_dir, writers, overwrite=overwrite, names=run_files())

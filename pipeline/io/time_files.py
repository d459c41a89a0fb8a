"""Time-data files: UFF dataset 58 time responses and CSV columns in, :class:`TimeData` out.

:func:`read_time` chooses the reader by extension: ``.uff``, ``.unv``, ``.ufb``
(:func:`read_time_uff`) or ``.csv``, ``.txt`` (:func:`read_time_csv`).  Both return
values in SI (N, m, m/s, m/s^2), channels labelled ``"node:dir"`` along the positive
axis (a negative direction flips the data's sign, as the FRF readers do), and one
record per hit of an impact test.

The formats' rules are in :mod:`pipeline.io.time_uff` and :mod:`pipeline.io.time_csv`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.errors import IngestError
from pipeline.io.time_common import CSV_SUFFIXES, UFF_SUFFIXES
from pipeline.io.time_csv import read_time_csv
from pipeline.io.time_uff import read_time_uff
from pipeline.timedata import TimeData


def read_time(path: str | Path, **options: Any) -> TimeData:
    """Read time histories from a UFF (``.uff``, ``.unv``, ``.ufb``) or CSV file.

    Parameters
    ----------
    path : str or Path
        The file; the extension chooses :func:`read_time_uff` or :func:`read_time_csv`.
    **options
        Options of that reader (``units=``, ``name=``; CSV: ``delimiter=``, ``encoding=``).

    Returns
    -------
    TimeData
        Records of shape (n_records, n_channels, n_samples) in SI units.

    Raises
    ------
    IngestError
        For an unknown extension, or from the reader.
    """
    suffix = Path(path).suffix.lower()
    if suffix in UFF_SUFFIXES:
        return read_time_uff(path, **options)
    if suffix in CSV_SUFFIXES:
        return read_time_csv(path, **options)
    raise IngestError(f"{path}: unknown time-data format {suffix!r}; expected a UFF file "
                      f"({', '.join(UFF_SUFFIXES)}) or a CSV file ({', '.join(CSV_SUFFIXES)})")

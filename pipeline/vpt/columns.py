"""The columns of a geometry table: pyFBS's ten, and a name for every other one.

pyFBS writes its channel, impact and VP tables with exactly the columns of
:data:`COLUMNS` (``pyFBS.utility.generate_channels_from_sensors``,
``generate_VP_from_position`` and the 3-D display's exports all use that list),
so a column outside it is a typing error more often than data: ``Quantitiy``
would otherwise be ignored and every row read as translational.  Every other
column is refused with its name, the nearest known column (:mod:`difflib`) and
the fix; columns a site keeps on purpose (a comment, a serial number) are
declared with ``extra_columns`` and ignored.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence

import pandas as pd

from pipeline.problems import Problems

POSITION = ("Position_1", "Position_2", "Position_3")
DIRECTION = ("Direction_1", "Direction_2", "Direction_3")
#: pyFBS's columns of channel, impact and VP tables.
COLUMNS = ("Name", "Description", "Quantity", "Grouping", *POSITION, *DIRECTION)
#: pyFBS's sensor (accelerometer) tables: Euler angles instead of a direction per channel.
_SENSOR_COLUMNS = ("Orientation_1", "Orientation_2", "Orientation_3")
#: The name pandas gives a column without a header (a DataFrame index saved with the table).
_HEADERLESS = re.compile(r"^Unnamed: \d+$")


def unknown_columns(
    where: str, table: pd.DataFrame, known: Sequence[str], extra: Sequence[str], problems: Problems
) -> None:
    """Append one problem per column of ``table`` that is neither known nor declared.

    Parameters
    ----------
    where : str
        The table (file name, sheet, ``"table"``), for messages.
    table : DataFrame
        The geometry table as read.
    known : sequence of str
        Its columns (:data:`COLUMNS` and the label column).
    extra : sequence of str
        Columns declared as extra (``extra_columns``): accepted and ignored.
    problems : Problems
        Appended to.
    """
    allowed = list(dict.fromkeys([*known, *extra]))
    for column in table.columns:
        name = str(column)
        if name in allowed:
            continue
        problems.add(
            where,
            f"unknown column {name!r}{_hint(name, known)}; a geometry "
            f"table has the columns {list(known)} (pyFBS's); rename it, or declare "
            f"it in extra_columns (vpt.extra_columns = [{name!r}]) to keep it "
            "unread",
        )


def _hint(name: str, known: Sequence[str]) -> str:
    """`` (did you mean 'Quantity'?)`` and the like, or ``""``."""
    if _HEADERLESS.match(name):
        return (
            " (a column without a header: a DataFrame index saved with the table? "
            "write it with index=False)"
        )
    if name in _SENSOR_COLUMNS:
        return (
            " (a pyFBS sensor table, with Euler angles: the channel table has one row per "
            "channel with Direction_1..3, pyFBS.utility.generate_channels_from_sensors "
            "makes it)"
        )
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=0.75)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


__all__ = ["COLUMNS", "DIRECTION", "POSITION", "unknown_columns"]

"""Geometry tables of virtual points: channels, impacts and the virtual points themselves.

The tables follow pyFBS's column convention, so tables kept for pyFBS load
unchanged: ``Name``, ``Description``, ``Quantity``, ``Grouping``,
``Position_1..3`` (m, global axes) and ``Direction_1..3`` (a vector along the
sensor's or impact's positive direction; normalised when read).

Channels (responses) and impacts (inputs)
    One row per measured channel or impact.  ``Name`` is the DoF label of the
    FRF output (channel) or input (impact) the row describes, e.g. ``"101:+X"``
    (``label_column`` selects another column, e.g. ``"Description"``).
    ``Grouping`` ties the row to the virtual point of that number; a row whose
    grouping is empty or names no virtual point passes through the
    transformation unchanged.  ``Quantity`` says what the row measures or
    applies: translational (``Acceleration``, ``Velocity``, ``Displacement``;
    ``Force`` for impacts; the default when empty) or rotational (``Angular
    Acceleration``, ``Angular Velocity``, ``Rotation``; ``Moment`` for impacts).
Virtual points
    One row per VP DoF.  ``Grouping`` is the VP number, and the VP's DoF labels
    are ``"<Grouping>:+X"`` ... ``"<Grouping>:+RZ"`` (the ``"node:dir"``
    convention of :mod:`pipeline.dofs`), flexible modes ``"<Grouping>:EX"`` etc.
    ``Description`` is the DoF: responses ``ux uy uz rx ry rz``, loads
    ``fx fy fz mx my mz``, and optionally the flexible interface modes
    ``ex ey ez`` (extension), ``tx ty tz`` (torsion) and ``sxy sxz syx syz szx
    szy`` (skew, ``s_ab``: displacement along ``a`` proportional to ``d_a d_b``),
    the same names for responses and loads (in one table, a flexible
    row with ``Quantity`` ``Force``/``Moment``/``Load`` is a load).  The three
    torsion fields sum to zero, so a VP carries at most two of them.  All rows
    of a VP share one position; VP DoFs are along the global axes.  As in pyFBS,
    a VP row's ``Direction`` is not used: a Direction that is not the global axis
    of its Description gives one :class:`~pipeline.errors.VirtualPointWarning`
    listing such rows (local VP frames are not supported).  ``node_offset`` adds
    a number to every VP's node in its labels (VP 1 with offset 100:
    ``"101:+X"``), so two substructures that both number their VPs 1-3 do not
    clash.

A column outside pyFBS's ten (:mod:`pipeline.vpt.columns`) is refused with the
nearest known name unless declared in ``extra_columns``.  Tables are read from
CSV, Parquet or Excel (``.xlsx``, with the optional ``excel`` extra: openpyxl).
:func:`load_geometry` checks every row and returns a :class:`Geometry`, defined with
the VP DoF names and labels in :mod:`pipeline.vpt.points`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import SupportsFloat, cast

import numpy as np
import pandas as pd

from pipeline.errors import IngestError, VirtualPointWarning
from pipeline.problems import Problems
from pipeline.vpt.columns import COLUMNS, DIRECTION, POSITION, unknown_columns
from pipeline.vpt.points import (
    FLEXIBLE,
    FLEXIBLE_MODES,
    RIGID_LABELS,
    RIGID_LOADS,
    RIGID_RESPONSES,
    Geometry,
    Placement,
    VirtualPoint,
    vp_label,
)
from pipeline.vpt.tables import Table, read_table, write_table

TRANSLATIONAL = ("", "acceleration", "velocity", "displacement", "force")
ROTATIONAL = ("angular acceleration", "angular velocity", "rotation", "moment")
_RIGID_AXIS = {name: i % 3 for i, name in enumerate(RIGID_RESPONSES + RIGID_LOADS)}


def load_geometry(
    channels: Table,
    impacts: Table,
    points: Table | list[Table],
    *,
    label_column: str = "Name",
    extra_columns: Sequence[str] = (),
    node_offset: int = 0,
) -> Geometry:
    """Read and check the three tables of a substructure.

    Parameters
    ----------
    channels, impacts : str, Path or DataFrame
        Channel and impact tables.
    points : str, Path, DataFrame, (path, sheet) or a list of them
        VP table(s): response and load rows in one table, or pyFBS's two tables
        (VP channels, VP reference channels) given as a list.
    label_column : str
        Column of the channel and impact tables holding the FRF DoF label.
    extra_columns : sequence of str
        Columns besides pyFBS's that the tables may carry (ignored); any other
        column is refused.
    node_offset : int
        Added to every VP number in its DoF labels (>= 0).

    Returns
    -------
    Geometry

    Raises
    ------
    IngestError
        Listing every problem (missing or unknown column, zero direction vector,
        unknown VP Description, VP rows at different positions, ...) with its
        table and row.

    Warns
    -----
    VirtualPointWarning
        Once, listing the VP rows whose Direction is not the global axis of their
        Description (not used, as in pyFBS).

    Examples
    --------
    The shipped half-car body's tables (found by :func:`pipeline.resources.data_path`):

    >>> from pipeline.resources import data_path
    >>> from pipeline.vpt import load_geometry
    >>> folder = data_path("half_car_vpt")
    >>> geometry = load_geometry(folder / "channels.csv", folder / "impacts.csv",
    ...                          folder / "points.csv")
    >>> [(vp.name, vp.labels("output")) for vp in geometry.points]
    [('front mount', ('1:+Z', '1:+RY')), ('rear mount', ('2:+Z', '2:+RY'))]
    >>> [channel.label for channel in geometry.members(geometry.points[0], "output")]
    ['101:+Z', '102:+Z', '103:+Z']
    """
    point_tables = points if isinstance(points, list) else [points]
    problems = Problems()
    if (
        isinstance(node_offset, bool)
        or not isinstance(node_offset, int | np.integer)
        or node_offset < 0
    ):
        problems.add("", f"node_offset must be an integer >= 0, got {node_offset!r}")
        node_offset = 0
    columns = _Columns(label_column, tuple(extra_columns))
    named = [
        _where(t) if len(point_tables) == 1 or not isinstance(t, pd.DataFrame) else f"VP table {i}"
        for i, t in enumerate(point_tables)
    ]
    vps = _points(
        [(where, read_table(t)) for where, t in zip(named, point_tables)],
        columns,
        int(node_offset),
        problems,
    )
    groups = {vp.grouping for vp in vps}
    geometry = Geometry(
        _placements(_where(channels), read_table(channels), columns, groups, "channel", problems),
        _placements(_where(impacts), read_table(impacts), columns, groups, "impact", problems),
        vps,
    )
    if problems:
        raise IngestError(problems.text("geometry tables refused:"))
    return geometry


@dataclass(frozen=True)
class _Columns:
    """The label column and the declared extra columns of a substructure's tables."""

    label: str
    extra: tuple[str, ...]

    def check(self, where: str, table: pd.DataFrame, problems: Problems) -> None:
        """Unknown columns of ``table`` (neither pyFBS's, the label's nor declared)."""
        unknown_columns(
            where, table, list(dict.fromkeys([*COLUMNS, self.label])), self.extra, problems
        )


def _where(source: Table) -> str:
    if isinstance(source, tuple):
        return f"{source[0]} (sheet {source[1]!r})"
    return "table" if isinstance(source, pd.DataFrame) else str(source)


def _missing_columns(
    where: str, table: pd.DataFrame, needed: Sequence[str], problems: Problems
) -> bool:
    missing = [c for c in needed if c not in table.columns]
    if missing:
        problems.add(where, f"missing columns {missing}; a geometry table has {list(COLUMNS)}")
    return bool(missing)


def _grouping(value: object, where: str, problems: Problems) -> int | None:
    if _blank(value):
        return None
    try:
        number = float(cast(SupportsFloat, value))  # any cell; a wrong type raises
    except (TypeError, ValueError):
        number = np.nan
    if not np.isfinite(number) or number != int(number):
        problems.add(where, f"Grouping must be an integer (or empty), got {value!r}")
        return None
    return int(number)


def _blank(value: object) -> bool:
    """True for an empty cell: None, NaN, pandas NA or a blank string."""
    return value is None or bool(pd.isna(value)) or str(value).strip() == ""


def _vector(
    row: pd.Series, columns: Sequence[str], where: str, problems: Problems
) -> np.ndarray | None:
    try:
        vector = row[list(columns)].to_numpy(dtype=np.float64)
    except (TypeError, ValueError):
        vector = np.full(3, np.nan)
    if not np.all(np.isfinite(vector)):
        problems.add(
            where, f"{'/'.join(columns)} must be finite numbers, got {row[list(columns)].tolist()}"
        )
        return None
    return vector


def _quantity(value: object, kind: str, where: str, problems: Problems) -> bool:
    text = "" if _blank(value) else str(value).strip().lower()
    if text in ROTATIONAL:
        return True
    if text not in TRANSLATIONAL:
        problems.add(
            where,
            f"Quantity {value!r} is not one of "
            f"{[q.title() for q in TRANSLATIONAL[1:] + ROTATIONAL]} for a {kind}",
        )
    return False


def _placements(
    where: str,
    table: pd.DataFrame,
    columns: _Columns,
    groups: set[int],
    kind: str,
    problems: Problems,
) -> tuple[Placement, ...]:
    label_column = columns.label
    needed = (label_column, "Grouping", *POSITION, *DIRECTION)
    columns.check(where, table, problems)
    if _missing_columns(where, table, needed, problems):
        return ()
    placements = []
    seen: dict[str, int] = {}
    for row_index, row in table.iterrows():  # labels of a RangeIndex (Hashable to the stubs)
        here = f"{where}, {kind} row {row_index} ({label_column} {row[label_column]!r})"
        label = str(row[label_column]).strip()
        if label in seen:
            problems.add(here, f"label also on row {seen[label]}; each FRF DoF is one row")
        seen[label] = int(cast(int, row_index))
        position = _vector(row, POSITION, here, problems)
        direction = _vector(row, DIRECTION, here, problems)
        rotational = _quantity(row.get("Quantity"), kind, here, problems)
        grouping = _grouping(row["Grouping"], here, problems)
        if direction is not None and np.linalg.norm(direction) == 0.0:
            problems.add(
                here, f"Direction_1..3 is the zero vector; give the {kind}'s positive direction"
            )
            direction = None
        if position is None or direction is None:
            continue
        placements.append(
            Placement(
                label,
                int(cast(int, row_index)),
                grouping if grouping in groups else None,
                position,
                direction / np.linalg.norm(direction),
                rotational,
                where,
            )
        )
    return tuple(placements)


def _points(
    tables: Sequence[tuple[str, pd.DataFrame]], columns: _Columns, offset: int, problems: Problems
) -> tuple[VirtualPoint, ...]:
    rows: dict[int, list[tuple[str, int, pd.Series]]] = {}
    for where, table in tables:
        columns.check(where, table, problems)
        if _missing_columns(where, table, ("Name", "Description", "Grouping", *POSITION), problems):
            continue
        for row_index, row in table.iterrows():  # labels of a RangeIndex (Hashable to the stubs)
            here = f"{where}, VP row {row_index} (Name {row['Name']!r})"
            grouping = _grouping(row["Grouping"], here, problems)
            if grouping is None:
                problems.add(here, "a VP row needs its Grouping number")
            elif grouping < 1:
                problems.add(
                    here, f"Grouping must be >= 1 (it numbers the VP's DoF labels), got {grouping}"
                )
            else:
                rows.setdefault(grouping, []).append((where, int(cast(int, row_index)), row))
    turned: list[tuple[str, int, str, np.ndarray]] = []
    points = tuple(
        vp for g in sorted(rows) if (vp := _point(g, rows[g], offset, turned, problems)) is not None
    )
    if turned and not problems:
        warnings.warn(_turned_message(turned), VirtualPointWarning, stacklevel=3)
    return points


def _point(
    grouping: int,
    rows: list[tuple[str, int, pd.Series]],
    offset: int,
    turned: list[tuple[str, int, str, np.ndarray]],
    problems: Problems,
) -> VirtualPoint | None:
    positions, responses, loads = [], [], []
    for where, row_index, row in rows:
        here = f"{where}, VP row {row_index} (Name {row['Name']!r})"
        description = str(row["Description"]).strip().lower()
        position = _vector(row, POSITION, here, problems)
        if position is not None:
            positions.append((here, position))
        if description in RIGID_RESPONSES:
            responses.append(description)
        elif description in RIGID_LOADS:
            loads.append(description)
        elif description in FLEXIBLE:
            target = loads if _is_load(row) else responses
            target.append(description)
        else:
            problems.add(
                here,
                f"Description {row['Description']!r} is not a VP DoF; "
                f"use {list(RIGID_RESPONSES)} (responses), {list(RIGID_LOADS)} "
                f"(loads) or the flexible modes {list(FLEXIBLE)}",
            )
            continue
        given = _turned(row, description)
        if given is not None:
            turned.append((where, row_index, description, given))
    for kind, names in (("response", responses), ("load", loads)):
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            problems.add(f"VP {grouping}", f"{kind} DoFs {repeated} are listed more than once")
    if not positions:
        return None
    first_where, first = positions[0]
    for here, position in positions[1:]:
        if not np.allclose(position, first, rtol=0.0, atol=1e-12):
            problems.add(
                here,
                f"position {position.tolist()} differs from "
                f"{first.tolist()} of {first_where}; all rows of a VP share one "
                "position",
            )
    return VirtualPoint(
        grouping, str(rows[0][2]["Name"]), first, tuple(responses), tuple(loads), offset
    )


def _is_load(row: pd.Series) -> bool:
    quantity = str(row.get("Quantity", "")).strip().lower()
    return quantity in ("force", "moment", "load")


def _turned(row: pd.Series, description: str) -> np.ndarray | None:
    """A rigid VP row's Direction when it is given and not its global axis, else None."""
    if description not in _RIGID_AXIS or not all(c in row.index for c in DIRECTION):
        return None
    try:
        given = row[list(DIRECTION)].to_numpy(dtype=np.float64, na_value=np.nan)
    except (TypeError, ValueError):
        return None  # not numbers: not read, like pyFBS
    if np.all(np.isnan(given)) or np.all(given == 0):
        return None
    axis = np.eye(3)[_RIGID_AXIS[description]]
    norm = np.linalg.norm(given)
    if np.isfinite(norm) and np.allclose(given / norm, axis, atol=1e-9):
        return None
    return given


def _turned_message(turned: Sequence[tuple[str, int, str, np.ndarray]]) -> str:
    """One message for every VP row whose Direction is not its global axis."""
    tables: dict[str, list[int]] = {}
    for where, row, _, _ in turned:
        tables.setdefault(where, []).append(row)
    listed = "; ".join(f"{where} rows {_ranges(rows)}" for where, rows in tables.items())
    where, row, description, given = turned[0]
    axis = np.eye(3)[_RIGID_AXIS[description]]
    return (
        f"{len(turned)} VP rows have a Direction that is not the global axis of their "
        f"Description ({listed}; e.g. {where} row {row} {description!r}: Direction "
        f"{given.tolist()}, its axis {axis.tolist()}): as in pyFBS, the Direction of a VP "
        "row is not used and the VP DoFs are along the global axes (local VP frames are "
        "not supported: express the other side's interface DoFs in global axes). Write "
        "each row's global axis, or leave Direction empty, to silence this"
    )


def _ranges(rows: Sequence[int]) -> str:
    """``"0-2, 5, 7-8"``: sorted row numbers as ranges."""
    ordered = sorted(set(rows))
    spans: list[list[int]] = []
    for row in ordered:
        if spans and row == spans[-1][1] + 1:
            spans[-1][1] = row
        else:
            spans.append([row, row])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in spans)


__all__ = [
    "COLUMNS",
    "DIRECTION",
    "FLEXIBLE",
    "FLEXIBLE_MODES",
    "POSITION",
    "RIGID_LABELS",
    "RIGID_LOADS",
    "RIGID_RESPONSES",
    "Geometry",
    "Placement",
    "Table",
    "VirtualPoint",
    "load_geometry",
    "read_table",
    "vp_label",
    "write_table",
]

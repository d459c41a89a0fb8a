"""Virtual points: couple measured substructures at points nobody could measure.

Sensors and impacts around an interface are projected, through interface
displacement modes, onto a virtual point (VP) with 3 translations and 3
rotations (and optionally flexible modes); coupling then happens at the VP DoFs.

- :mod:`pipeline.vpt.geometry`: channel, impact and VP tables (pyFBS columns).
- :mod:`pipeline.vpt.transform`: ``R``, ``T_u``, ``T_f`` and ``Y_qm = T_u Y T_f^T``.
- :mod:`pipeline.vpt.consistency`: overall and specific sensor/impact consistency.
- :mod:`pipeline.vpt.synth`: a synthetic engine-on-mounts rig with its tables.
- :mod:`pipeline.vpt.half_car`: the paper's car body measured through planar VPs.
- :mod:`pipeline.vpt.layout`: over-determined against minimal layouts under rig noise.
- :mod:`pipeline.vpt.substructure`: the ``vpt`` table of a study's file substructure.

:func:`transform_substructure` transforms an FRF and rates its consistency; a study
reaches it (and the layout check) through :mod:`pipeline.vpt.substructure`.
"""

from __future__ import annotations

from collections.abc import Mapping

from pipeline.frf import FRF
from pipeline.vpt.consistency import (DEFAULT_THRESHOLD, PointConsistency, check_consistency,
                                      consistency, consistency_summary)
from pipeline.vpt.geometry import Geometry, Table, load_geometry
from pipeline.vpt.transform import Transformation, transformation


def transform_substructure(
    frf: FRF, channels: Table, impacts: Table, points: Table | list[Table], *,
    weights: Mapping[str, float] | None = None, label_column: str = "Name",
    threshold: float | None = DEFAULT_THRESHOLD,
) -> tuple[FRF, tuple[PointConsistency, ...]]:
    """Transform a measured FRF to its virtual points and rate its consistency.

    Parameters
    ----------
    frf : FRF
        Measured FRF, shape (n_freq, n_channels, n_impacts); any kind (the
        transformation is linear and frequency-independent).
    channels, impacts : str, Path, DataFrame or (path.xlsx, sheet)
        Channel and impact tables (CSV, Parquet, ``.xlsx``).
    points : table or list of tables
        VP table(s) (pyFBS's VP channel and VP reference tables as a list); each
        VP's rows give its response and load DoFs (its interface modes: rigid
        ``ux .. rz``/``fx .. mz``, optionally flexible).
    weights : mapping of str to float, optional
        Weight per channel or impact label (default 1; 0 leaves it out).
    label_column : str
        Column of the channel and impact tables holding the FRF DoF label.
    threshold : float or None
        Band overall consistency below which a
        :class:`~pipeline.errors.VirtualPointWarning` names the VP's worst channel
        or impact; None: no check.

    Returns
    -------
    transformed : FRF
        ``T_u Y T_f^T``: VP DoFs ``"<Grouping>:+X"`` ... ``"<Grouping>:+RZ"`` then
        pass-through channels and impacts, same kind and axis as ``frf``.
    consistency : tuple of PointConsistency
        Per VP and line; :func:`consistency_summary` makes its JSON block.

    Raises
    ------
    IngestError
        Tables that cannot be read or disagree with the FRF (every problem listed,
        each with its table row or VP).
    """
    geometry = load_geometry(channels, impacts, points, label_column=label_column)
    return transform_with(frf, geometry, weights=weights, threshold=threshold)


def transform_with(frf: FRF, geometry: Geometry, *, weights: Mapping[str, float] | None = None,
                   threshold: float | None = DEFAULT_THRESHOLD
                   ) -> tuple[FRF, tuple[PointConsistency, ...]]:
    """:func:`transform_substructure` with the tables already loaded (``geometry``)."""
    transform = transformation(frf, geometry, weights=weights)
    points_consistency = consistency(frf, transform)
    if threshold is not None:
        check_consistency(points_consistency, threshold=threshold, source=frf.name)
    return transform.apply(frf), points_consistency


__all__ = ["Geometry", "PointConsistency", "Transformation", "check_consistency",
           "consistency", "consistency_summary", "load_geometry", "transform_substructure",
           "transform_with", "transformation"]

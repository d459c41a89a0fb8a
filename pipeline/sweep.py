"""Parameter sweeps: one full study per value of one config parameter.

A ``[sweep]`` section names a config key (``parameter``) and a list of
``values``.  Each value gives a *point*: the study file with that key set to the
value (and without the ``[sweep]`` section), validated as a whole like any
study.  Every point runs the whole study (couple, references, compare, noise)
through the same backend, one after the other; its noise tasks run in parallel
on a Dask backend.

Parameter paths address the TOML document: dotted keys with ``[i]`` indices, e.g.
``study.overrides.K_sf``, ``noise.cases[0].levels[0]``,
``noise.cases[1].test_rig.averages``.  Short forms: a bare name (``K_sf``,
``m_d``) is a parameter-set override, ``study.overrides.<name>``; ``noise.level``
sets the levels of every noise case to the one value.
"""

from __future__ import annotations

import copy
import logging
import re
import time
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any, cast

from pipeline.compute import Backend
from pipeline.config import StudyConfig, config_from_document
from pipeline.errors import ConfigError
from pipeline.outputs import SWEEP_FILE, SWEEP_NOISE_FILE, refuse_existing, write_run
from pipeline.plan import Plan, check_study
from pipeline.problems import Problems
from pipeline.report.findings import add_findings
from pipeline.report.sweep import build_sweep_report
from pipeline.study import run
from pipeline.sweep_results import (
    SweepPlan,
    SweepResult,
    sweep_noise_table,
    sweep_summary,
    sweep_table,
)

logger = logging.getLogger(__name__)

#: Every noise case's levels (short form of the sweep parameter).
NOISE_LEVEL = "noise.level"
#: Sections a sweep cannot vary.
FIXED_SECTIONS = ("sweep", "compute")
_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")

Step = str | int


def parameter_path(parameter: str) -> list[Step]:
    """The steps of a parameter path: keys (str) and indices (int).

    Raises
    ------
    ValueError
        When ``parameter`` is not of the form ``key.key[i].key``.
    """
    if "." not in parameter and "[" not in parameter:
        parameter = f"study.overrides.{parameter}"
    steps: list[Step] = []
    for part in parameter.split("."):
        match = _STEP.fullmatch(part)
        if match is None:
            raise ValueError(
                f"{parameter!r} is not a key path; write keys joined by '.' with "
                "[i] indices, e.g. 'noise.cases[0].levels[0]' or "
                "'study.overrides.K_sf'"
            )
        steps.append(match.group(1))
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", match.group(2))]
    return steps


def _text(steps: Sequence[Step]) -> str:
    return "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in steps).lstrip(".")


def _unwrap(hint: Any) -> Any:
    """``X`` for ``X | None``."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if typing.get_origin(hint) in (typing.Union, types.UnionType) else hint


def target_type(steps: Sequence[Step]) -> type:
    """The Python type (int or float) of the config value that ``steps`` addresses.

    Raises
    ------
    ValueError
        When the path leaves the schema, or addresses a table, a list or text.
    """
    hint: Any = StudyConfig
    for i, step in enumerate(steps):
        hint, here = _unwrap(hint), _text(steps[: i + 1])
        origin, args = typing.get_origin(hint), typing.get_args(hint)
        if isinstance(step, int):
            if origin is not tuple:
                raise ValueError(f"{here}: {_text(steps[:i])} is not a list")
            hint = args[0] if args[-1] is Ellipsis else args[min(step, len(args) - 1)]
        elif is_dataclass(hint):
            names = {f.name for f in fields(hint) if not f.metadata.get("internal")}
            if step not in names:
                raise ValueError(f"{here}: unknown key; allowed keys here: {sorted(names)}")
            hint = typing.get_type_hints(hint)[step]
        elif origin is dict:
            hint = args[1]
        else:
            raise ValueError(f"{here}: {_text(steps[:i])} is a value, not a table")
    hint = _unwrap(hint)
    if hint not in (int, float):
        raise ValueError(
            f"{_text(steps)} is not a number; sweep a numeric key (index a list, "
            "e.g. noise.cases[0].levels[0], or use 'noise.level')"
        )
    return hint


def _set(document: dict[str, Any], steps: Sequence[Step], value: float) -> None:
    """Set the value at ``steps``, creating missing tables (not list entries)."""
    node: Any = document
    for i, step in enumerate(steps[:-1]):
        if isinstance(step, int):
            if not isinstance(node, list) or step >= len(node):
                raise ValueError(f"{_text(steps[: i + 1])}: the config has no such entry")
            node = node[step]
        else:
            node = node.setdefault(step, [] if isinstance(steps[i + 1], int) else {})
    last = steps[-1]
    if isinstance(last, int) and (not isinstance(node, list) or last >= len(node)):
        raise ValueError(f"{_text(steps)}: the config has no such entry")
    node[last] = value


def point_document(document: Mapping[str, Any], parameter: str, value: float) -> dict[str, Any]:
    """The study document of one sweep point: ``parameter`` set to ``value``, no [sweep].

    Raises
    ------
    ValueError
        Naming the key path, when the parameter cannot take the value.
    """
    point = copy.deepcopy(dict(document))
    point.pop("sweep", None)
    if parameter == NOISE_LEVEL:
        cases = point.get("noise", {}).get("cases")
        if not cases:
            raise ValueError(
                "'noise.level' sets the levels of the [[noise.cases]], and the "
                "config has none; add a [noise] section"
            )
        for case in cases:
            case["levels"] = [value]
        return point
    steps = parameter_path(parameter)
    if steps[0] in FIXED_SECTIONS:
        raise ValueError(f"{_text(steps)}: the [{steps[0]}] section cannot be swept")
    if target_type(steps) is int:
        if not float(value).is_integer():
            raise ValueError(f"{_text(steps)} takes an integer, got {value}")
        value = int(value)
    _set(point, steps, value)
    return point


def _label(parameter: str, index: int, value: float) -> str:
    return f"sweep.values[{index}] ({parameter} = {value:g})"


def _check_section(config: StudyConfig) -> Problems:
    sweep = config.sweep
    assert sweep is not None  # a sweep config
    problems = Problems()
    if not sweep.values:
        problems.add("sweep.values", "give at least one value")
    if len(set(sweep.values)) != len(sweep.values):
        problems.add("sweep.values", f"give each value once, got {list(sweep.values)}")
    try:
        point_document(config.document, sweep.parameter, sweep.values[0] if sweep.values else 0.0)
    except ValueError as err:
        problems.add("sweep.parameter", str(err))
    return problems


def prepare_sweep(config: StudyConfig) -> SweepPlan:
    """Validate the ``[sweep]`` section and every point's study.

    A problem that every point shares is reported once; the others name their
    point, ``sweep.values[i] (parameter = value): ...``.

    Raises
    ------
    ConfigError
        Listing every problem of the section and of the points.
    """
    sweep = config.sweep
    assert sweep is not None  # a sweep config
    problems = _check_section(config)
    plans: list[Plan | None] = []
    by_point: list[Problems] = []
    for value in sweep.values if not problems else ():
        found = Problems()
        try:
            point = config_from_document(
                point_document(config.document, sweep.parameter, value), config.source
            )
        except (ValueError, ConfigError) as err:
            found.add("", str(err).replace(f"{config.source}: ", "", 1))
        else:
            plans.append(check_study(point, found))
        by_point.append(found)
    shared = set.intersection(*map(set, by_point)) if len(by_point) > 1 else set()
    problems += sorted(shared, key=str)
    for i, (value, found) in enumerate(zip(sweep.values, by_point)):
        for problem in found:
            if problem not in shared:
                problems.add(_label(sweep.parameter, i, value), str(problem))
    if problems:
        raise ConfigError(problems.text(f"{config.source}: invalid sweep:"), problems)
    # no problems: every point was planned
    return SweepPlan(config, sweep.parameter, tuple(sweep.values), tuple(cast(list[Plan], plans)))


def run_sweep(plan: SweepPlan, *, backend: Backend | None = None) -> SweepResult:
    """Run the study of every point, one after the other, on ``backend``."""
    points, start = [], time.perf_counter()
    for i, (value, point) in enumerate(zip(plan.values, plan.points)):
        logger.info("sweep point %d of %d: %s = %g", i + 1, len(plan.points), plan.parameter, value)
        points.append(run(point, backend=backend))
    return SweepResult(plan, points, {"sweep": time.perf_counter() - start})


def write_sweep_outputs(
    result: SweepResult, out_dir: Path, *, overwrite: bool = False
) -> list[Path]:
    """Write ``report.html``, ``sweep.parquet`` (and ``sweep_noise.parquet``) and
    ``summary.json`` of a sweep into ``out_dir``, all or nothing."""
    refuse_existing(out_dir, overwrite)
    start = time.perf_counter()
    report_html = build_sweep_report(result).render().encode("utf-8")
    result.timings["report"] = time.perf_counter() - start
    tables = {SWEEP_FILE: sweep_table(result)}
    noise = sweep_noise_table(result)
    if noise is not None:
        tables[SWEEP_NOISE_FILE] = noise
    document = sweep_summary(result)
    for point, block in zip(result.points, document["points"]):
        add_findings(block, point.noise)
    return write_run(out_dir, report_html, tables, document, result.timings, overwrite=overwrite)

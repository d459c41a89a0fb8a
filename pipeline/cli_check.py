"""``grcfbs check``: validate a study file as ``grcfbs run`` does, computing nothing.

Every problem is listed at once with its key path, as ``run`` would list them before
it starts; ``--json`` prints them as records (``{"path", "message"}``) for a script, an
editor or a CI job. The exit code is 2 for an invalid file, 0 for a valid one.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from pipeline.errors import ConfigError, PipelineError
from pipeline.problems import Problem
from pipeline.resources import data_path

EXIT_VALID, EXIT_INVALID = 0, 2


def check(args: argparse.Namespace) -> int:
    """Validate ``args.config`` (default: the built-in paper study); print the verdict."""
    from pipeline import plan as planning
    from pipeline import sweep
    from pipeline.config import load_config
    from pipeline.sweep_results import SweepPlan

    path = Path(args.config or data_path("half_car.toml"))
    try:
        config = load_config(path)
        found = (sweep.prepare_sweep if config.sweep is not None else planning.prepare)(config)
    except PipelineError as err:
        if not args.json:
            raise  # the command's usual error output, exit code 2
        problems = err.problems if isinstance(err, ConfigError) else ()
        _print_records(path, problems or (Problem("", str(err)),))
        return EXIT_INVALID
    if args.json:
        _print_records(path, ())
    elif isinstance(found, SweepPlan):
        print(f"{path}: valid: a sweep of {found.parameter} over {len(found.values)} values")
    else:
        print(
            f"{path}: valid: {len(found.substructures)} substructures, "
            f"{found.frequency.size} lines, methods {', '.join(config.coupling.methods)}"
        )
    return EXIT_VALID


def _print_records(path: Path, problems: Sequence[Problem]) -> None:
    records = [{"path": p.path, "message": p.message} for p in problems]
    print(json.dumps({"config": str(path), "valid": not records, "problems": records}, indent=2))


def add_check_command(commands: argparse._SubParsersAction) -> None:
    """The ``check`` subcommand."""
    parser = commands.add_parser(
        "check",
        help="validate a study config as run does (every problem with its key path), "
        "computing and writing nothing",
    )
    parser.add_argument("config", nargs="?", help="study TOML (default: data/half_car.toml)")
    parser.add_argument(
        "--json",
        action="store_true",
        help='print {"config", "valid", "problems": [{"path", "message"}]} on stdout',
    )
    parser.set_defaults(handler=check)

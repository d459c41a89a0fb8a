"""The ``grcfbs`` command."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pipeline import __version__, warnings_log
from pipeline.choices import PRECISIONS, SYNTH_NOISE_MODELS
from pipeline.cli_check import add_check_command
from pipeline.cli_runtime import PoorFits, Terminated, interrupted, quiet_dask, sigterm_raises
from pipeline.config import StudyConfig
from pipeline.errors import OutputWriteError, PipelineError
from pipeline.kinds import KINDS
from pipeline.resources import data_path
from pipeline.timedata import ESTIMATORS, TESTS

#: Exit codes (README, "Exit codes"): success; the outputs could not be written after
#: the computation; bad input (config, files, --out target, folder in use); SIGINT; SIGTERM.
EXIT_OK, EXIT_WRITE_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM


def default_config() -> Path:
    """The built-in paper study, ``data/half_car.toml``."""
    return data_path("half_car.toml")


def _with_scheduler(config: StudyConfig, scheduler: str | None) -> StudyConfig:
    """``config`` with ``compute.scheduler`` replaced by the --scheduler option."""
    if scheduler is None:
        return config
    from pipeline.compute import SchedulerSpec

    try:
        SchedulerSpec.parse(scheduler)
    except ValueError as err:
        raise PipelineError(f"--scheduler: {err}") from err
    return dataclasses.replace(
        config, compute=dataclasses.replace(config.compute, scheduler=scheduler)
    )


def _run(args: argparse.Namespace) -> int:
    from pipeline.config import load_config

    config = _with_scheduler(load_config(args.config or default_config()), args.scheduler)
    if config.noise is not None:  # numba compiles the noise kernel while the rest loads
        from pipeline.noise.kernel_problem import warm_up

        warm_up(len(config.substructures))
    from pipeline import plan as planning
    from pipeline import study, sweep
    from pipeline.compute import open_backend
    from pipeline.io.run_folder import run_lock
    from pipeline.outputs import refuse_existing

    is_sweep = config.sweep is not None
    # The three stages are picked together (a sweep's or a single study's): their plan and
    # result types go along, which mypy cannot follow through the conditional.
    stages: tuple[Callable[[StudyConfig], Any], Callable[..., Any], Callable[..., Any]] = (
        (sweep.prepare_sweep, sweep.run_sweep, sweep.write_sweep_outputs)
        if is_sweep
        else (planning.prepare, study.run, study.write_outputs)
    )
    prepare, run, write = stages
    plan = prepare(config)
    out_dir = args.out_dir = Path(args.out) if args.out else Path("reports") / config.study.name
    refuse_existing(out_dir, args.overwrite)
    logging.info(
        "running study %r (%s) on %s", config.study.name, config.source, config.compute.scheduler
    )
    with run_lock(out_dir), open_backend(config.compute, progress=not args.quiet) as backend:
        result = run(plan, backend=backend)
        written = write(result, out_dir, overwrite=args.overwrite)
    for path in written:
        print(path)
    points = result.points if is_sweep else [result]
    for point in points:
        worst = {name: f"{err.max():.2e}" for name, err in point.errors.items()}
        print(
            f"max relative error vs {point.plan.reference}: {worst}"
            if worst
            else "no reference: nothing validates the coupled results"
        )
    return EXIT_OK


def _inspect_time(args: argparse.Namespace) -> int:
    from pipeline.io import read_time
    from pipeline.io.commands import parse_read_options

    for path in args.files:
        time = read_time(path, **parse_read_options(args.read))
        units = list(time.metadata.get("units", {}).values())
        print(
            f"{path}: {time.n_records} record(s) of {time.n_samples} samples at "
            f"{time.sample_rate_hz:g} Hz ({time.n_samples / time.sample_rate_hz:g} s)"
        )
        for i, (label, quantity) in enumerate(zip(time.channels, time.quantities)):
            peak = float(abs(time.records[:, i]).max())
            unit = f", written in {units[i]}" if i < len(units) else ""
            print(f"  {label:>10}  {quantity:<12} peak {peak:.4g} (SI){unit}")
    return EXIT_OK


def _inspect(args: argparse.Namespace) -> int:
    from pipeline.io.commands import inspect_files, parse_read_options

    if args.time:
        return _inspect_time(args)
    table, messages = inspect_files(args.files, **parse_read_options(args.read))
    shown = table if len(args.files) > 1 else table.drop(columns="file")
    if not shown.empty:  # a file refused before any record was read has no rows
        print(shown.to_string(index=False, na_rep="", float_format=lambda v: f"{v:g}"))
    for message in messages:
        kind = "" if message.startswith("refused: ") else "warning: "
        print(f"grcfbs: {kind}{message}", file=sys.stderr)
    return EXIT_BAD_INPUT if table.attrs["refused"] else EXIT_OK


def _convert(args: argparse.Namespace) -> int:
    from pipeline.io import file_format
    from pipeline.io.commands import convert_file, parse_read_options

    options = {}
    if args.precision is not None:
        if file_format(args.output) != "uff":
            raise PipelineError(f"--precision applies to UFF outputs only, not {args.output}")
        options["precision"] = args.precision
    frf = convert_file(
        args.input,
        args.output,
        kind=args.kind,
        overwrite=args.overwrite,
        drop_zero_hz=args.drop_zero_hz,
        read_options=parse_read_options(args.read),
        **options,
    )
    print(
        f"{args.output}: {frf.kind}, {len(frf.outputs)} x {len(frf.inputs)}, "
        f"{frf.frequency.size} lines, {frf.frequency[0]:g}-{frf.frequency[-1]:g} Hz"
    )
    return EXIT_OK


def _synth(args: argparse.Namespace) -> int:
    from pipeline.synth import synthesize

    config = args.config or data_path("half_car_from_files.toml")
    out_dir = Path(args.out) if args.out else Path.cwd()  # never into the installed package
    if args.time is None:
        written = synthesize(
            config,
            out_dir,
            noise=args.noise,
            seed=args.seed,
            precision=args.precision,
            overwrite=args.overwrite,
            noise_model=args.noise_model,
        )
    else:
        from pipeline.estimation.simulate import SimulatedTest
        from pipeline.synth import synthesize_time

        test = SimulatedTest(
            test=args.time, averages=args.averages, level=args.noise, resolution_hz=args.resolution
        )
        written = synthesize_time(
            config,
            out_dir,
            test,
            seed=args.seed,
            only=args.only.split(",") if args.only else (),
            overwrite=args.overwrite,
        )
    for path in written:
        print(path)
    return EXIT_OK


def _estimate(args: argparse.Namespace) -> int:
    from pipeline.estimation import estimate_frf
    from pipeline.io import read_time, write_frf
    from pipeline.io.commands import parse_read_options

    time = read_time(args.time_file, **parse_read_options(args.read))
    frf = estimate_frf(
        time,
        args.excitation,
        estimator=args.estimator,
        window=args.window,
        nperseg=args.nperseg,
        overlap=args.overlap,
        test=args.test,
    )
    write_frf(frf, args.out, overwrite=args.overwrite)
    facts = frf.metadata["estimation"]
    rejected = frf.metadata.get("rejected_records") or {}
    print(
        f"{args.out}: {args.estimator} {frf.kind}, {len(frf.outputs)} x {len(frf.inputs)}, "
        f"{frf.frequency.size} lines, {facts['segments']} segments "
        f"({facts['effective_averages']:.1f} effective averages)"
        + "".join(f"; record {r} left out: {why}" for r, why in rejected.items())
    )
    return EXIT_OK


def _add_estimate_command(commands: argparse._SubParsersAction) -> None:

    parser = commands.add_parser(
        "estimate",
        help="estimate FRFs (with coherence) from a time-data file (UFF 58 time "
        "records, CSV, NI TDMS) and write them (.uff .ufb .csv .parquet)",
    )
    parser.add_argument("time_file", help="time-data file to read")
    _add_read_option(parser)
    parser.add_argument(
        "--excitation",
        action="append",
        required=True,
        metavar="DOF",
        help="a force channel (repeatable: MIMO)",
    )
    parser.add_argument("--out", required=True, help="FRF file to write")
    parser.add_argument(
        "--estimator", choices=ESTIMATORS, default="H1", help="H1 (default), H2 or Hv"
    )
    parser.add_argument(
        "--test",
        choices=TESTS,
        default="random",
        help="random (Welch segments, default) or impact (each record a hit)",
    )
    parser.add_argument("--window", default="hann", help="segment window (default hann)")
    parser.add_argument(
        "--nperseg", type=int, help="samples per segment (default: 8 segments per record)"
    )
    parser.add_argument(
        "--overlap",
        type=float,
        default=0.5,
        help="share of a segment shared with the next (default 0.5)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing file")
    parser.set_defaults(handler=_estimate)


def _add_read_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--read",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option of the file's reader, as in a study's read table "
        "(repeatable; value a TOML literal, else text): e.g. --read "
        "encoding=latin-1 --read 'delimiter=\"\\t\"' --read skiprows=9 "
        "--read header=false",
    )


def _add_file_commands(commands: argparse._SubParsersAction) -> None:
    inspect_parser = commands.add_parser(
        "inspect", help="list the records of FRF files (UFF, CSV, Parquet) and their problems"
    )
    inspect_parser.add_argument("files", nargs="+", help="files to inspect")
    inspect_parser.add_argument(
        "--time",
        action="store_true",
        help="the files hold time data (UFF 58 time records, CSV, "
        "NI TDMS): "
        "list their channels, quantities and records",
    )
    _add_read_option(inspect_parser)
    inspect_parser.set_defaults(handler=_inspect)
    convert_parser = commands.add_parser(
        "convert",
        help="convert an FRF file; formats from the extensions (.uff .unv .ufb .csv .parquet)",
    )
    convert_parser.add_argument("input", help="FRF file to read")
    _add_read_option(convert_parser)
    convert_parser.add_argument("output", help="file to write (.ufb: binary UFF)")
    convert_parser.add_argument("--kind", choices=KINDS, help="convert to this kind")
    convert_parser.add_argument(
        "--drop-zero-hz",
        action="store_true",
        help="drop a 0 Hz line (needed to convert towards receptance)",
    )
    convert_parser.add_argument(
        "--precision", choices=PRECISIONS, help="UFF output precision (default double)"
    )
    convert_parser.add_argument(
        "--overwrite", action="store_true", help="replace an existing output file"
    )
    convert_parser.set_defaults(handler=_convert)
    synth_parser = commands.add_parser(
        "synth",
        help="write a study's analytic substructures as test-rig files (accelerance, "
        "UFF 58 and CSV, optionally noisy): the half-car's body and suspension, or, for a study "
        "with reference model = assembled, every substructure (UFF and tab-separated Latin-1 "
        "text exports, one per FRF) and the assembly (assembly.uff)",
    )
    synth_parser.add_argument(
        "config",
        nargs="?",
        help="study whose parameters and frequency "
        "axis to use (default: built-in data/half_car_from_files.toml)",
    )
    synth_parser.add_argument("--out", help="output folder (default: the current folder)")
    synth_parser.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="noise level (default 0): relative std (proportional) or "
        "sensor noise RMS / response RMS (test-rig)",
    )
    synth_parser.add_argument(
        "--noise-model",
        choices=SYNTH_NOISE_MODELS,
        default="proportional",
        help="measurement noise: proportional "
        "(default) or a simulated shaker test with Welch averaging",
    )
    synth_parser.add_argument(
        "--time",
        choices=TESTS,
        help="write the time data of a "
        "simulated test instead of FRFs: random (all inputs driven at "
        "once, <name>_time.uff) or impact (a roving hammer, "
        "<name>_hit_<dof>.uff per input); --noise is then the sensor "
        "noise RMS / response RMS",
    )
    synth_parser.add_argument(
        "--averages",
        type=int,
        default=16,
        help="with --time: Welch segments (random) or hits per input (impact) (default 16)",
    )
    synth_parser.add_argument(
        "--resolution",
        type=float,
        help="with --time: line spacing of a segment or record, Hz (default: the study's)",
    )
    synth_parser.add_argument(
        "--only",
        help="with --time: comma-separated substructures to "
        "simulate ('assembly': the assembly) (default: all)",
    )
    synth_parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    synth_parser.add_argument(
        "--precision", choices=PRECISIONS, default="double", help="UFF precision (default double)"
    )
    synth_parser.add_argument("--overwrite", action="store_true", help="replace existing files")
    synth_parser.set_defaults(handler=_synth)
    _add_estimate_command(commands)


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of the ``grcfbs`` command."""
    parser = argparse.ArgumentParser(
        prog="grcfbs",
        description="Frequency-based substructuring of measured and analytic "
        "subsystem FRFs (LM-FBS, Jetmundsen), validated against exact solutions.",
    )
    parser.add_argument("--version", action="version", version=f"grcfbs {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bar (it is shown only on a terminal anyway)",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser(
        "run", help="run a study config (default: the paper's half-car study)"
    )
    run_parser.add_argument(
        "config", nargs="?", help="study TOML (default: built-in data/half_car.toml)"
    )
    run_parser.add_argument("--out", help="output folder (default: reports/<study name>/)")
    run_parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the outputs of a previous run in the folder",
    )
    run_parser.add_argument(
        "--scheduler",
        help="where the noise-study tasks run: 'local' "
        "(in-process, the default), 'tcp://host:port' (a running Dask "
        "scheduler) or 'local-cluster:N' (N Dask workers for this run); "
        "overrides compute.scheduler",
    )
    run_parser.set_defaults(handler=_run)
    add_check_command(commands)
    _add_file_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (see :data:`EXIT_OK` and the README)."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    poor_fits = PoorFits()
    handlers = logging.getLogger().handlers
    for handler in handlers:  # -v is for the pipeline, not Dask's chatter
        if quiet_dask not in handler.filters:
            handler.addFilter(quiet_dask)
        if not args.verbose:
            handler.addFilter(poor_fits)
    try:
        with sigterm_raises(), warnings_log.collect():
            code = args.handler(args)
        if poor_fits.summary():
            print(f"grcfbs: {poor_fits.summary()}", file=sys.stderr)
        return code
    except OutputWriteError as err:
        print(f"grcfbs: error: {err}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except PipelineError as err:
        print(f"grcfbs: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"grcfbs: {interrupted(args)}", file=sys.stderr)
        return EXIT_SIGINT
    except Terminated:
        print(f"grcfbs: {interrupted(args)}", file=sys.stderr)
        return EXIT_SIGTERM
    finally:
        for handler in handlers:
            handler.removeFilter(poor_fits)


if __name__ == "__main__":
    sys.exit(main())

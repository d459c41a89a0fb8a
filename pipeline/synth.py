"""``grcfbs synth``: analytic substructures as a test rig would deliver them.

For a half-car study, the trimmed body A and the suspension B are computed on the
study's frequency axis with its parameter set, converted to accelerance (what
accelerometers and a force cell measure), relabelled with rig DoF labels
(``"node:dir"``, :data:`RIG_LABELS`) and written as UFF 58 and wide CSV files,
optionally with proportional measurement noise.  ``data/half_car_from_files.toml``
reads the body back from such a file and couples it with the analytic suspension.

For any other study with ``[reference] model = "assembled"`` (:func:`synthesize_rig`),
every substructure is written as a UFF 58 file and as a set of one-file-per-FRF text
exports the way acquisition front ends write them (tab-separated, Latin-1, nine
header lines, g/N), and the assembly as ``assembly.uff``: a measured reference.
Noise is proportional or a simulated shaker test (:class:`pipeline.noise.TestRig`).

:func:`synthesize_time` writes, instead of FRFs, the time data of a simulated shaker
or hammer test of every substructure and of the assembly (UFF 58 time records).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from pipeline.choices import HALF_CAR_MODULES, SYNTH_NOISE_MODELS
from pipeline.config import load_config
from pipeline.errors import ConfigError
from pipeline.estimation.simulate import SimulatedTest, simulate_test
from pipeline.frf import FRF
from pipeline.io import write_frf
from pipeline.io.atomic import atomic_write_bytes
from pipeline.io.common import prepare_target
from pipeline.io.uff_write import write_time_uff
from pipeline.models import half_car
from pipeline.models.half_car import MODULES, HalfCarParameters
from pipeline.modules import parameter_file
from pipeline.noise.models import TestRig
from pipeline.plan import Plan, prepare
from pipeline.reference import solve
from pipeline.timedata import TimeData

#: Study labels of the paper -> rig labels (:data:`pipeline.models.half_car.RIG_LABELS`).
RIG_LABELS: Mapping[str, str] = half_car.RIG_LABELS
#: Substructures written, by file stem: the analytic module each comes from.
SUBSTRUCTURES: Mapping[str, str] = half_car.EXAMPLE_FILES
SUFFIXES = (".uff", ".csv")
#: Standard gravity, m/s^2: the text exports hold accelerance in g/N.
G = 9.80665
#: Header lines of a text export (Latin-1, as a front end writes them); ``read``
#: options ``skiprows = 9``, ``header = false``, ``delimiter = "\t"``.
EXPORT_HEADER = (
    "Übertragungsfunktion (FRF), Export\n"
    "Prüfstand:\tGRCFBS synth\n"
    "Antwort:\t{output}\n"
    "Anregung:\t{input}\n"
    "Größe:\tBeschleunigung / Kraft\n"
    "Einheit:\tg/N\n"
    "Mittelungen:\t{averages}\n"
    "Temperatur:\t21 °C\n"
    "Frequenz [Hz]\tReal\tImaginär\n"
)
if TYPE_CHECKING:  # a runtime tuple in a Literal is beyond mypy: a str to it
    NoiseModel = str
else:
    NoiseModel = Literal[SYNTH_NOISE_MODELS]


def _noisy(frf: FRF, noise: float, noise_model: NoiseModel, rng: np.random.Generator | None) -> FRF:
    """Receptance with measurement noise: proportional, or a simulated shaker test."""
    if noise == 0:
        return frf
    if noise < 0:
        raise ConfigError(f"noise needs a level >= 0, got {noise}")
    assert rng is not None  # the callers refuse noise without a generator
    if noise_model == "test-rig":
        return frf.with_values(TestRig(noise).perturb(frf.values, frf.frequency, rng))
    pair = rng.standard_normal((2, *frf.shape))
    return frf.with_values(frf.values * (1 + noise * (pair[0] + 1j * pair[1]) * np.sqrt(0.5)))


def rig_frf(
    module: str,
    parameters: HalfCarParameters,
    frequency: np.ndarray,
    *,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> FRF:
    """One module's accelerance with rig labels, optionally with proportional noise.

    Parameters
    ----------
    module : str
        An analytic module name (``"half-car-body"``, ...).
    parameters : HalfCarParameters
        The parameter set.
    frequency : ndarray, shape (n_freq,)
        Frequency lines in Hz, > 0.
    noise : float
        Relative level: each value gets complex circular Gaussian noise of
        standard deviation ``noise * |value|``.
    rng : numpy.random.Generator, optional
        Source of the noise (required when ``noise > 0``).

    Returns
    -------
    FRF
        Accelerance, (m/s^2)/N, shape (n_freq, n_dofs, n_dofs).
    """
    frf = MODULES[module](parameters).frf(frequency).to_kind("accelerance")
    frf = replace(frf.relabel(RIG_LABELS), name=module)
    if noise and rng is None:
        raise ConfigError("noise needs a numpy.random.Generator")
    return _noisy(frf, noise, "proportional", rng)


def synthesize(
    config_path: str | Path,
    out_dir: str | Path,
    *,
    noise: float = 0.0,
    seed: int = 0,
    precision: Literal["double", "single"] = "double",
    overwrite: bool = False,
    noise_model: NoiseModel = "proportional",
) -> list[Path]:
    """Write a study's substructures as rig files: the half-car's, or any assembled study's
    (:func:`synthesize_rig`).

    Uses the parameter set and ``[frequency]`` axis of the study config; its
    substructures may name the files this writes (they are not read).

    Parameters
    ----------
    config_path : str or Path
        A study config (TOML).
    out_dir : str or Path
        Folder to write ``half_car_body.uff``, ``half_car_body.csv``,
        ``half_car_suspension.uff`` and ``half_car_suspension.csv`` into.
    noise : float
        Relative proportional noise level (0: exact data).
    seed : int
        Seed of the noise generator.
    precision : {"double", "single"}
        UFF precision.
    overwrite : bool
        Replace existing files.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ConfigError
        If the config is invalid; ExportError if a file exists and
        ``overwrite`` is false (checked before anything is written).
    """
    config = load_config(config_path)
    if not any(s.model in HALF_CAR_MODULES for s in config.substructures):
        return synthesize_rig(
            config_path,
            out_dir,
            noise=noise,
            seed=seed,
            precision=precision,
            overwrite=overwrite,
            noise_model=noise_model,
        )
    if noise_model != "proportional":
        raise ConfigError("the half-car files take proportional noise only")
    parameters = HalfCarParameters.from_toml(
        parameter_file(config), overrides=config.study.overrides
    )
    axis = config.frequency
    assert axis is not None  # the half-car configs give [frequency]
    frequency = np.linspace(axis.start_hz, axis.stop_hz, axis.lines)
    if axis.lines < 2 or not 0 < axis.start_hz < axis.stop_hz:
        raise ConfigError(
            f"{config.source}: frequency: synth needs 0 < start_hz < stop_hz and "
            "lines >= 2 (the body is free-free)"
        )
    targets = [Path(out_dir) / f"{stem}{suffix}" for stem in SUBSTRUCTURES for suffix in SUFFIXES]
    for target in targets:
        prepare_target(target, overwrite=overwrite)
    rng = np.random.default_rng(seed)
    written = []
    for stem, module in SUBSTRUCTURES.items():
        frf = rig_frf(module, parameters, frequency, noise=noise, rng=rng)
        written.append(
            write_frf(frf, Path(out_dir) / f"{stem}.uff", precision=precision, overwrite=overwrite)
        )
        written.append(
            write_frf(frf, Path(out_dir) / f"{stem}.csv", layout="wide", overwrite=overwrite)
        )
    return written


def export_name(name: str, output: str, input_: str) -> str:
    """File name of one FRF's text export: ``<name>_<output>_<input>.txt``, no ':'."""
    return f"{name}_{output}_{input_}.txt".replace(":", "")


def export_text(frf: FRF, output: str, input_: str, *, averages: int = 16) -> bytes:
    """One FRF entry as a front end exports it: header lines, then frequency, real and
    imaginary parts in g/N, tab-separated, Latin-1."""
    values = frf.component(output, input_) / G
    lines = [f"{f:.10g}\t{v.real:.17g}\t{v.imag:.17g}\n" for f, v in zip(frf.frequency, values)]
    text = EXPORT_HEADER.format(output=output, input=input_, averages=averages) + "".join(lines)
    return text.encode("latin-1")


def synthesize_rig(
    config_path: str | Path,
    out_dir: str | Path,
    *,
    noise: float = 0.0,
    seed: int = 0,
    precision: Literal["double", "single"] = "double",
    overwrite: bool = False,
    noise_model: NoiseModel = "proportional",
) -> list[Path]:
    """Write an assembled study's substructures and assembly as test-rig files.

    Every substructure becomes ``<name>.uff`` (accelerance, UFF 58) and one text
    export per FRF entry (:func:`export_name`, :func:`export_text`); the directly
    solved assembly becomes ``assembly.uff``.  Noise (independent draws, in that
    order, from one generator seeded with ``seed``) is added to the receptance.

    Parameters
    ----------
    config_path : str or Path
        A study whose substructures are analytic and whose reference is ``assembled``.
    out_dir : str or Path
        Folder to write into.
    noise : float
        Level: relative std (proportional) or sensor noise RMS / response RMS (test-rig).
    seed : int
        Seed of the noise generator.
    precision : {"double", "single"}
        UFF precision.
    overwrite : bool
        Replace existing files (checked for every file before any is written).
    noise_model : {"proportional", "test-rig"}
        The measurement noise.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ConfigError
        Invalid config, or a reference that is not ``assembled``.
    """
    plan = _assembled(config_path)
    out_dir, frequency = Path(out_dir), plan.frequency
    frfs = {model.name: model.frf(frequency) for model in plan.substructures}
    texts = {
        out_dir / export_name(name, o, i): (name, o, i)
        for name, frf in frfs.items()
        for o in frf.outputs
        for i in frf.inputs
    }
    uffs = [out_dir / f"{name}.uff" for name in frfs] + [out_dir / "assembly.uff"]
    for target in (*texts, *uffs):
        prepare_target(target, overwrite=overwrite)
    rng = np.random.default_rng(seed)
    assert plan.truth is not None  # _assembled checked it
    frfs["assembly"] = solve(plan.truth, "direct", frequency)
    measured = {
        name: _noisy(frf, noise, noise_model, rng).to_kind("accelerance")
        for name, frf in frfs.items()
    }
    written = []
    for target, (name, output, input_) in texts.items():
        atomic_write_bytes(target, export_text(measured[name], output, input_))
        written.append(target)
    for name, frf in measured.items():
        written.append(
            write_frf(
                replace(frf, name=name),
                out_dir / f"{name}.uff",
                precision=precision,
                overwrite=overwrite,
            )
        )
    return written


def _assembled(config_path: str | Path) -> Plan:
    """The plan of a study with an assembled reference (what synth can write)."""
    plan = prepare(load_config(config_path))
    reference = plan.config.reference
    if plan.truth is None or reference is None or reference.model != "assembled":
        raise ConfigError(
            f"{plan.config.source}: synth writes the substructures of a study "
            'with [reference] model = "assembled" (or of the half-car)'
        )
    return plan


def time_file_name(data: TimeData, test: SimulatedTest, name: str) -> str:
    """``<name>_time.ufb`` (random) or ``<name>_hit_<dof>.ufb`` (impact), no ":"."""
    if test.test == "random":
        return f"{name}_time.ufb"
    return f"{name}_hit_{data.channels[0]}.ufb".replace(":", "")


def synthesize_time(
    config_path: str | Path,
    out_dir: str | Path,
    test: SimulatedTest,
    *,
    seed: int = 0,
    only: Sequence[str] = (),
    overwrite: bool = False,
) -> list[Path]:
    """Write the time data of a simulated test of every substructure and of the assembly.

    :func:`pipeline.estimation.simulate.simulate_test` on each substructure's model
    and on the directly solved assembly (in that order, one generator seeded with
    ``seed``), written as UFF 58b time records (:func:`time_file_name`); a study reads
    them back with ``time = {...}`` entries (``data/rig_timedata.toml``).

    Parameters
    ----------
    config_path : str or Path
        A study whose substructures are analytic and whose reference is ``assembled``.
    out_dir : str or Path
        Folder to write into.
    test : SimulatedTest
        The test: random (one file per substructure) or impact (one file per input).
    seed : int
        Seed of the forces, hit times and sensor noise.
    only : sequence of str
        Simulate these substructures (``"assembly"``: the assembly) only; default all.
    overwrite : bool
        Replace existing files (checked for every file before any is written).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ConfigError
        Invalid config, a reference that is not ``assembled``, an unknown name in ``only``.
    """
    plan = _assembled(config_path)
    rng = np.random.default_rng(seed)
    receptances = {model.name: model.frf for model in plan.substructures}
    assert plan.truth is not None  # _assembled checked it
    receptances["assembly"] = functools.partial(solve, plan.truth, "direct")
    unknown = sorted(set(only) - set(receptances))
    if unknown:
        raise ConfigError(
            f"{plan.config.source}: only: no substructure {unknown}; the study "
            f"has {list(receptances)}"
        )
    receptances = {k: v for k, v in receptances.items() if not only or k in only}
    files = {
        Path(out_dir) / time_file_name(data, test, name): data
        for name, receptance in receptances.items()
        for data in simulate_test(receptance, plan.frequency, test, rng, name=name)
    }
    for target in files:
        prepare_target(target, overwrite=overwrite)
    return [
        write_time_uff(data, target, binary=True, overwrite=overwrite)
        for target, data in files.items()
    ]

"""Noise models for subsystem FRFs, and where they are applied.

A noise model turns the clean receptance block of one substructure, for one
Monte Carlo trial, into a noisy one; every random number comes from the trial's
generators (:class:`TrialRandom`).  Models compose: a
:class:`Perturbation` applies its models in order, keeps the clean value outside
its placement mask and, when asked, makes the result reciprocal.

Models (``level`` is dimensionless):

``proportional``
    Complex circular Gaussian error with std ``level * |Y_ij(f)|`` per entry and
    line.
``floor``
    Additive complex Gaussian error with std ``level * max_f |Y_ij|`` per entry.
``calibration``
    A real gain error ``~ N(0, level^2)`` per response channel and per reference
    channel, constant over frequency: ``Y_ij (1 + g_i) (1 + g_j)``.
``test-rig``
    A simulated measurement: band-limited random force, responses by exact
    (circular) convolution, white sensor noise on each response with RMS
    ``level`` times the response RMS (SNR = -20 log10(level) dB), FRF estimated
    with the H1 estimator by Welch averaging (:func:`scipy.signal.csd`,
    :func:`scipy.signal.welch`), with its ordinary coherence.  The error is
    largest where the response is small: at anti-resonances and low coherence.

Random streams: per-line noise (``proportional``, ``floor``) is drawn in blocks
of :data:`STREAM_LINES` lines, each block of each trial from a generator of its
own, so a chunk of lines draws only the blocks it covers and the noise of a line
does not depend on which other lines are drawn; draws that span the axis (gain
errors, simulated test records) come from the trial's ``whole`` generator.

Noise is drawn independently for every entry, so noisy data is not reciprocal
(``Y_ij != Y_ji``) unless ``reciprocal=True`` copies the upper triangle of each
block onto the lower one (only the entries ``i <= j`` are "measured").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
import scipy.fft
import scipy.signal

from pipeline.errors import DimensionError
from pipeline.frf import FRF

NOISE_MODELS = ("proportional", "floor", "calibration", "test-rig")
PLACEMENTS = ("all", "interface", "internal", "substructures")
#: Sample rate of the simulated test rig relative to the highest line (analyser convention).
OVERSAMPLING = 2.56


#: Lines per random stream of per-line noise (see the module docstring).
STREAM_LINES = 512


class TrialRandom:
    """The random generators of one Monte Carlo trial.

    ``whole``, from ``SeedSequence(seed, spawn_key=key)``, serves the draws that
    span the whole axis; block ``j`` of :data:`STREAM_LINES` lines has its own
    generator, from ``SeedSequence(seed, spawn_key=key + (j,))``, for per-line
    noise.  Generators are created on first use and advance as they are drawn
    from, so one instance must be drawn from in a fixed order
    (:meth:`Perturbation.draw_trials` does).

    Parameters
    ----------
    seed : int
        Root of the seed sequence.
    key : tuple of int
        The trial's spawn key (the study's: case, level, trial).
    """

    def __init__(self, seed: int, key: Sequence[int]) -> None:
        self.seed, self.key = seed, tuple(key)
        self.whole = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=self.key))
        self._blocks: dict[int, np.random.Generator] = {}

    def block(self, index: int) -> np.random.Generator:
        """The generator of lines ``index * STREAM_LINES`` to ``(index + 1) * STREAM_LINES``."""
        if index not in self._blocks:
            self._blocks[index] = np.random.default_rng(
                np.random.SeedSequence(self.seed, spawn_key=self.key + (index,)))
        return self._blocks[index]


def complex_normal(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Circular complex standard normal numbers, ``E|z|^2 = 1``, of the given shape."""
    return _unit_complex(rng.standard_normal(tuple(shape) + (2,)))


def _unit_complex(pairs: np.ndarray) -> np.ndarray:
    """Standard normal (real, imaginary) pairs on the last axis as ``E|z|^2 = 1`` complex."""
    values = pairs.view(np.complex128)[..., 0]
    values *= np.sqrt(0.5)
    return values


def line_normals(trials: Sequence[TrialRandom], lines: slice, shape: tuple[int, ...],
                 n_lines: int) -> np.ndarray:
    """Circular complex standard normal numbers per trial and line, ``E|z|^2 = 1``.

    Each block of :data:`STREAM_LINES` lines that ``lines`` touches draws all its
    lines (up to the end of the axis) from its own generator, ``shape`` numbers
    per line, and the touched lines are kept: a line's numbers do not depend on
    ``lines``.

    Parameters
    ----------
    trials : sequence of TrialRandom
    lines : slice
        Consecutive lines of the axis, ``start`` and ``stop`` given.
    shape : tuple of int
        Numbers per line.
    n_lines : int
        Lines of the whole axis.

    Returns
    -------
    ndarray, shape (len(trials), lines.stop - lines.start) + shape, complex
    """
    pairs = np.empty((len(trials), lines.stop - lines.start) + tuple(shape) + (2,))
    for j in range(lines.start // STREAM_LINES, (lines.stop - 1) // STREAM_LINES + 1):
        start, stop = j * STREAM_LINES, min((j + 1) * STREAM_LINES, n_lines)
        low, high = max(start, lines.start), min(stop, lines.stop)
        for trial, out in zip(trials, pairs):
            if (low, high) == (start, stop):   # a whole block: straight into place
                trial.block(j).standard_normal(out=out[low - lines.start:high - lines.start])
            else:
                block = trial.block(j).standard_normal((stop - start,) + tuple(shape) + (2,))
                out[low - lines.start:high - lines.start] = block[low - start:high - start]
    return _unit_complex(pairs)


class NoiseModel(ABC):
    """One source of FRF noise at a dimensionless ``level``."""

    level: float
    #: Whether the noise on a line depends only on the values on that line (then a
    #: chunk of lines is perturbed without the rest of the axis).
    line_local: ClassVar[bool] = True

    @abstractmethod
    def perturb(self, values: np.ndarray, frequency: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
        """Noisy copy of one substructure's receptance, drawing from ``rng``.

        Parameters
        ----------
        values : ndarray, shape (n_freq, n_out, n_in), complex
            Receptance in m/N.
        frequency : ndarray, shape (n_freq,)
            Hz.
        rng : numpy.random.Generator
            The model draws a fixed amount from it.

        Returns
        -------
        ndarray, shape (n_freq, n_out, n_in), complex
        """

    def perturb_trials(self, values: np.ndarray, frequency: np.ndarray,
                       trials: Sequence[TrialRandom], lines: slice, n_lines: int
                       ) -> np.ndarray:
        """Noisy copies for a batch of trials on a run of lines (the study's draws).

        Parameters
        ----------
        values : ndarray, shape (n_lines, n_out, n_in) or (n_trials, n_lines, n_out, n_in)
            Receptance (m/N) on ``lines``, the same for every trial or one per trial.
        frequency : ndarray, shape (n_lines,)
            Hz, on ``lines``.
        trials : sequence of TrialRandom
            One per trial.
        lines : slice
            Where ``values`` lie on the whole axis; the whole axis unless
            :attr:`line_local`.
        n_lines : int
            Lines of the whole axis.

        Returns
        -------
        ndarray, shape (n_trials, n_lines, n_out, n_in), complex

        This default draws :meth:`perturb` from each trial's ``whole`` generator.
        """
        return np.stack([self.perturb(values if values.ndim == 3 else values[t], frequency,
                                      trial.whole) for t, trial in enumerate(trials)])

    def variance(self, values: np.ndarray) -> np.ndarray | None:
        """``E|dY_ij|^2`` per line and entry, shape (n_freq, n_out, n_in), in (m/N)^2.

        None when the model's errors are not independent zero-mean per entry
        (then linear propagation does not apply).
        """
        return None


class AdditiveGaussian(NoiseModel):
    """Independent circular complex Gaussian error per entry, line and trial.

    Subclasses give its standard deviation (:meth:`std`); drawing and the
    first-order variance are shared.
    """

    @abstractmethod
    def std(self, values: np.ndarray) -> np.ndarray:
        """Standard deviation of the error (m/N), broadcastable to ``values``."""

    def perturb(self, values: np.ndarray, frequency: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
        return values + self.std(values) * complex_normal(rng, values.shape)

    def perturb_trials(self, values: np.ndarray, frequency: np.ndarray,
                       trials: Sequence[TrialRandom], lines: slice, n_lines: int
                       ) -> np.ndarray:
        noise = line_normals(trials, lines, values.shape[-2:], n_lines)
        noise *= self.std(values)
        noise += values
        return noise

    def variance(self, values: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.std(values) ** 2, values.shape)


@dataclass(frozen=True)
class Proportional(AdditiveGaussian):
    """Complex Gaussian error with std ``level * |Y_ij(f)|``."""

    level: float

    def std(self, values: np.ndarray) -> np.ndarray:
        return self.level * np.abs(values)


@dataclass(frozen=True)
class Floor(AdditiveGaussian):
    """Additive complex Gaussian error with std ``level * max_f |Y_ij|``."""

    level: float
    line_local: ClassVar[bool] = False  # its std is a maximum over the axis

    def std(self, values: np.ndarray) -> np.ndarray:
        return self.level * np.abs(values).max(axis=-3, keepdims=True)


@dataclass(frozen=True)
class Calibration(NoiseModel):
    """Real gain errors per response and reference channel, constant over frequency."""

    level: float

    def perturb(self, values: np.ndarray, frequency: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
        response = 1.0 + self.level * rng.standard_normal(values.shape[-2])
        reference = 1.0 + self.level * rng.standard_normal(values.shape[-1])
        return values * response[:, None] * reference[None, :]


@dataclass(frozen=True)
class TestRig(NoiseModel):
    """A simulated shaker test: random force, noisy responses, H1 by Welch averaging.

    Each reference (input) channel is excited in its own run by a band-limited
    white random force whose spectrum covers the study's lines; the responses
    are computed by exact circular convolution (no leakage in the simulation
    itself) and receive white Gaussian sensor noise.  The estimate is
    ``H1 = P_xy / P_xx`` with Welch's averaged periodograms (equal to
    :func:`scipy.signal.csd` / :func:`scipy.signal.welch` without detrending, each
    segment transformed once), interpolated (real and imaginary parts, linearly)
    onto the study's lines.

    Parameters
    ----------
    level : float
        Sensor noise RMS / response RMS of every response sensor (its largest
        response RMS over the references' runs); SNR = -20 log10(level) dB.
    averages : int
        Welch segments.
    overlap : float
        Fraction of a segment shared by neighbours, 0 <= overlap < 1.
    window : str
        Window of the segments (any :func:`scipy.signal.get_window` name).
    quantity : {"accelerance", "receptance"}
        What the response sensors measure (accelerometers: accelerance).
    """

    __test__ = False  # not a pytest test class, despite its name
    line_local: ClassVar[bool] = False  # one time record spans every line

    level: float
    averages: int = 16
    overlap: float = 0.5
    window: str = "hann"
    quantity: Literal["accelerance", "receptance"] = "accelerance"

    def grid(self, frequency: np.ndarray) -> tuple[float, int, int, int]:
        """``(sample rate Hz, segment length, overlap samples, record length in samples)``.

        The segment length makes the Welch line spacing equal to the study's.

        Raises
        ------
        DimensionError
            If the frequency axis is not uniformly spaced.
        """
        step = np.diff(frequency)
        if step.size == 0 or not np.allclose(step, step[0], rtol=1e-9, atol=0.0):
            raise DimensionError("the test-rig noise model simulates a Welch estimate, which "
                                 "needs a uniformly spaced frequency axis; resample the FRFs "
                                 "onto a linear axis first")
        segment = int(np.ceil(OVERSAMPLING * frequency[-1] / step[0]))
        segment += segment % 2
        sample_rate = segment * step[0]
        shared = int(round(self.overlap * segment))
        hop = segment - shared
        return sample_rate, segment, shared, segment + (self.averages - 1) * hop

    def _sensor_factor(self, frequency: np.ndarray) -> np.ndarray:
        """Receptance -> sensor quantity factor, shape (n_freq, 1, 1)."""
        if self.quantity == "receptance":
            return np.ones((frequency.size, 1, 1))
        return -((2.0 * np.pi * frequency[:, None, None]) ** 2)

    def noise_to_signal(self, values: np.ndarray, frequency: np.ndarray) -> np.ndarray:
        """Expected ``S_nn / (|H|^2 S_xx)`` per line and entry of the simulation.

        With a band-limited white force over ``B = f_max - f_min`` and sensor noise
        white up to Nyquist, ``S_nn / S_xx = 2 level^2 B max_j mean_B(|H_ij|^2) / f_s``
        (the noise floor of response sensor ``i`` is set by its largest response), so the
        ordinary coherence is ``1 / (1 + ratio)`` and, for ``n`` non-overlapping
        averages, the H1 error has ``E|H1 - H|^2 / |H|^2 = ratio / (n - 1)``.

        Returns
        -------
        ndarray, shape (n_freq, n_out, n_in)
        """
        sample_rate = self.grid(frequency)[0]
        power = np.abs(self._sensor_factor(frequency) * values) ** 2
        band = frequency[-1] - frequency[0]
        sensor = power.mean(axis=0).max(axis=-1, keepdims=True)  # per response sensor
        return 2.0 * self.level**2 * band * sensor / (sample_rate * power)

    def measure(self, values: np.ndarray, frequency: np.ndarray,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Simulate the test and estimate the FRF.

        Parameters
        ----------
        values : ndarray, shape (n_freq, n_out, n_in), complex
            True receptance, m/N.
        frequency : ndarray, shape (n_freq,)
            Uniformly spaced lines, Hz.
        rng : numpy.random.Generator

        Returns
        -------
        estimate : ndarray, shape (n_freq, n_out, n_in), complex
            H1 receptance estimate, m/N.
        coherence : ndarray, shape (n_freq, n_out, n_in)
            Estimated ordinary coherence, 0..1.
        """
        sample_rate, segment, shared, n_samples = self.grid(frequency)
        factor = self._sensor_factor(frequency)
        force, response = self._record(factor * values, frequency, sample_rate, n_samples, rng)
        lines, estimate, coherence = self._welch_h1(force, response, sample_rate, segment,
                                                    segment - shared)
        in_band = (lines >= frequency[0] - lines[1]) & (lines <= frequency[-1] + lines[1])
        estimate = _interpolate(frequency, lines[in_band], estimate[in_band])
        coherence = np.clip(_interpolate(frequency, lines[in_band], coherence[in_band]), 0, 1)
        return estimate / factor, coherence

    def _record(self, sensor: np.ndarray, frequency: np.ndarray, sample_rate: float,
                n_samples: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Force and noisy response signals of one run per reference.

        Returns
        -------
        force : ndarray, shape (n_in, n_samples)
        response : ndarray, shape (n_in, n_out, n_samples)
            Sensor quantity (e.g. acceleration) plus white sensor noise.
        """
        record = np.fft.rfftfreq(n_samples, 1.0 / sample_rate)
        band = np.flatnonzero((record >= frequency[0]) & (record <= frequency[-1]))
        n_out, n_in = sensor.shape[1:]
        force = np.zeros((n_in, record.size), dtype=np.complex128)
        force[:, band] = complex_normal(rng, (n_in, band.size))
        spectrum = np.zeros((n_in, n_out, record.size), dtype=np.complex128)
        frf = _interpolate(record[band], frequency, sensor)          # (band, out, in)
        spectrum[..., band] = frf.transpose(2, 1, 0) * force[:, None, band]
        x = scipy.fft.irfft(force, n_samples, axis=-1)
        y = scipy.fft.irfft(spectrum, n_samples, axis=-1)
        # each response sensor has one noise floor, set by its largest response RMS
        rms = np.sqrt(np.mean(y**2, axis=-1, keepdims=True)).max(axis=0, keepdims=True)
        return x, y + self.level * rms * rng.standard_normal(y.shape)

    def _welch_h1(self, x: np.ndarray, y: np.ndarray, sample_rate: float, segment: int,
                  hop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H1 and coherence from averaged periodograms.

        Returns
        -------
        lines : ndarray, shape (segment // 2 + 1,)
            Welch grid, Hz.
        estimate, coherence : ndarray, shape (n_lines_w, n_out, n_in)
        """
        window = scipy.signal.get_window(self.window, segment)
        x_segments = _segment_spectra(x, window, hop, self.averages)[:, None]
        y_segments = _segment_spectra(y, window, hop, self.averages)
        pxx = np.mean(np.abs(x_segments) ** 2, axis=-2)      # (n_in, 1, n_lines_w)
        pyy = np.mean(np.abs(y_segments) ** 2, axis=-2)      # (n_in, n_out, n_lines_w)
        pxy = np.mean(np.conj(x_segments) * y_segments, axis=-2)
        power = pxx * pyy
        coherence = np.divide(np.abs(pxy) ** 2, power, where=power > 0,
                              out=np.zeros(power.shape))
        estimate = np.divide(pxy, pxx, where=pxx > 0, out=np.zeros(pxy.shape, complex))
        return (np.fft.rfftfreq(segment, 1.0 / sample_rate), estimate.transpose(2, 1, 0),
                coherence.transpose(2, 1, 0))

    def perturb(self, values: np.ndarray, frequency: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
        return self.measure(values, frequency, rng)[0]


def _segment_spectra(signal: np.ndarray, window: np.ndarray, hop: int, count: int
                     ) -> np.ndarray:
    """Spectra of ``count`` windowed segments ``hop`` samples apart (Welch's, no detrend).

    Parameters
    ----------
    signal : ndarray, shape (..., n_samples)
    window : ndarray, shape (segment,)

    Returns
    -------
    ndarray, shape (..., count, segment // 2 + 1), complex
        Unscaled: H1 and coherence are ratios, so the scale of
        :func:`scipy.signal.csd` cancels.
    """
    segments = np.lib.stride_tricks.sliding_window_view(signal, window.size, axis=-1)
    return scipy.fft.rfft(segments[..., :count * hop:hop, :] * window, axis=-1)


def _interpolate(new: np.ndarray, old: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation along axis 0 (real and imaginary parts), any trailing shape."""
    flat = values.reshape(old.size, -1)
    weights = np.interp(new, old, np.arange(old.size, dtype=np.float64))
    left = np.clip(np.floor(weights).astype(np.intp), 0, max(old.size - 2, 0))
    fraction = (weights - left)[:, None]
    right = np.minimum(left + 1, old.size - 1)
    result = flat[left] * (1.0 - fraction) + flat[right] * fraction
    return result.reshape((new.size,) + values.shape[1:])


#: Noise model classes by config name.
MODEL_CLASSES: dict[str, type[NoiseModel]] = {
    "proportional": Proportional,
    "floor": Floor,
    "calibration": Calibration,
    "test-rig": TestRig,
}


def interface_dofs(interfaces: Sequence[Sequence[str]]) -> frozenset[str]:
    """Every DoF that appears in an interface pair."""
    return frozenset(label for pair in interfaces for label in pair)


def placement_masks(frfs: Sequence[FRF], interfaces: Sequence[Sequence[str]],
                    placement: str, substructures: Sequence[str] = ()) -> tuple[np.ndarray, ...]:
    """Which entries of each substructure block receive noise.

    Parameters
    ----------
    frfs : sequence of FRF
        The substructures.
    interfaces : sequence of (dof_a, dof_b)
    placement : {"all", "interface", "internal", "substructures"}
        ``interface``: entries whose output and input are both interface DoFs
        (the entries of ``B Y B^T``); ``internal``: every other entry;
        ``substructures``: every entry of the substructures named in
        ``substructures``.
    substructures : sequence of str
        Names (``FRF.name``) for ``placement="substructures"``.

    Returns
    -------
    tuple of ndarray of bool, each shape (n_out_s, n_in_s)
    """
    if placement not in PLACEMENTS:
        raise DimensionError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    shared = interface_dofs(interfaces)
    masks = []
    for frf in frfs:
        on_interface = (np.isin(frf.outputs, list(shared))[:, None]
                        & np.isin(frf.inputs, list(shared))[None, :])
        mask = {"all": np.ones_like(on_interface), "interface": on_interface,
                "internal": ~on_interface,
                "substructures": np.full_like(on_interface, frf.name in substructures)}
        masks.append(mask[placement])
    return tuple(masks)


def make_reciprocal(values: np.ndarray) -> np.ndarray:
    """Copy the upper triangle (``i < j``) onto the lower one, shape (..., n, n)."""
    if values.shape[-1] != values.shape[-2]:
        raise DimensionError(f"reciprocal noise needs square blocks with the same output and "
                             f"input DoFs, got shape {values.shape[-2:]}; set reciprocal = "
                             "false for this case")
    rows, cols = np.tril_indices(values.shape[-1], -1)
    result = values.copy()
    result[..., rows, cols] = values[..., cols, rows]
    return result


@dataclass(frozen=True)
class Perturbation:
    """Composed noise models, a placement and the reciprocity option.

    Parameters
    ----------
    models : tuple of NoiseModel
        Applied in order to each substructure block.
    masks : tuple of ndarray of bool, each shape (n_out_s, n_in_s)
        Entries that receive noise (see :func:`placement_masks`).
    reciprocal : bool
        Make every noisy block symmetric (see :func:`make_reciprocal`).
    """

    models: tuple[NoiseModel, ...]
    masks: tuple[np.ndarray, ...] = field(repr=False)
    reciprocal: bool = False

    def draw(self, blocks: Sequence[np.ndarray], frequency: np.ndarray,
             trial: TrialRandom) -> list[np.ndarray]:
        """One trial's noisy blocks on the whole axis.

        Parameters
        ----------
        blocks : sequence of ndarray, each shape (n_freq, n_out_s, n_in_s)
            Clean receptances, m/N.
        frequency : ndarray, shape (n_freq,)
        trial : TrialRandom
            The trial's generators.  The amount drawn does not depend on the
            placement, so the same seed gives the same draws for any mask.

        Returns
        -------
        list of ndarray, each shape (n_freq, n_out_s, n_in_s)
        """
        return [block[0] for block in self.draw_trials(blocks, frequency, [trial])]

    def draw_trials(self, blocks: Sequence[np.ndarray], frequency: np.ndarray,
                    trials: Sequence[TrialRandom], lines: slice = slice(None)
                    ) -> list[np.ndarray]:
        """The noisy blocks of a batch of trials on ``lines``: those of :meth:`draw` there.

        When every model is :attr:`NoiseModel.line_local`, only the lines asked for
        are perturbed (and only their random streams drawn); otherwise the whole
        axis is, and ``lines`` kept.

        Parameters
        ----------
        blocks : sequence of ndarray, each shape (n_freq, n_out_s, n_in_s)
            Clean receptances, m/N.
        frequency : ndarray, shape (n_freq,)
        trials : sequence of TrialRandom
            One per trial.
        lines : slice
            Consecutive lines (default: all).

        Returns
        -------
        list of ndarray, each shape (n_trials, n_lines, n_out_s, n_in_s)
        """
        lines = slice(*lines.indices(frequency.size)[:2])
        span = lines if all(m.line_local for m in self.models) else slice(0, frequency.size)
        noisy = []
        for block, mask in zip(blocks, self.masks):
            values = clean = block[span]
            for model in self.models:
                values = model.perturb_trials(values, frequency[span], trials, span,
                                              frequency.size)
            if not mask.all():
                values = np.where(mask, values, clean)
            if self.reciprocal:
                values = make_reciprocal(values)
            noisy.append(values[:, lines.start - span.start:lines.stop - span.start])
        return noisy

    def variance(self, blocks: Sequence[np.ndarray]) -> list[np.ndarray] | None:
        """First-order ``E|dY|^2`` per block (zero outside the mask), or None.

        Returns
        -------
        list of ndarray, each shape (n_freq, n_out_s, n_in_s), or None when a
        model's errors are not independent per entry.
        """
        result = []
        for block, mask in zip(blocks, self.masks):
            parts = [model.variance(block) for model in self.models]
            if any(part is None for part in parts):
                return None
            result.append(np.where(mask, sum(parts), 0.0))
        return result

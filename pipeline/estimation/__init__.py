"""FRFs estimated from a test's time data: H1, H2 and Hv with coherence.

With the averaged spectral matrices of :mod:`pipeline.estimation.spectra`
(``S_ab = <a b^H>``; responses ``x``, forces ``f``), per line:

``H1 = S_xf S_ff^-1``
    Unbiased by response noise; biased low by force noise. SISO: ``csd(f, x) /
    welch(f)``. The condition number of ``S_ff`` per line is in the metadata
    (``force_condition``): a large one means correlated forces.
``H2 = S_xx S_fx^-1``
    Unbiased by force noise; biased high by response noise. Needs as many responses
    as forces (SISO: one of each per estimate, so every response with one force).
``Hv``
    Total least squares: per response, the eigenvector of the smallest eigenvalue of
    the Hermitian matrix of ``[f; x_o]``; between H1 and H2 when both signals are noisy.

The 0 Hz line is left out (each segment's mean is removed). ``coherence`` is the
ordinary coherence ``|S_xf|^2 / (S_xx S_ff)`` with one force, the
multiple coherence ``(H1 S_ff H1^H)_oo / S_xx,oo`` of each response (the same for
every force) with several. The FRF's kind follows the response quantity
(displacement, velocity, acceleration over force); ``metadata["estimation"]`` holds
every processing parameter and the number of averages, segments and effective ones.
An impact test (``test="impact"``, :mod:`pipeline.estimation.impact`) transforms each
hit whole with force and exponential windows, checks every record for overload and
double hits, and records the exponential window's ``sigma`` (the FRF is then at
``sigma + j w``) and the rejected records.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from pipeline.errors import DimensionError
from pipeline.estimation.impact import ImpactOptions, impact_spectra
from pipeline.estimation.spectra import cross_spectra
from pipeline.frf import FRF, frozen
from pipeline.timedata import ESTIMATORS, KIND_OF_RESPONSE, TESTS, TimeData

Estimator = Literal[ESTIMATORS]
#: Segments the default ``nperseg`` aims at (with 50 % overlap) in each record.
DEFAULT_SEGMENTS = 8


def default_nperseg(n_samples: int, overlap: float) -> int:
    """The largest power of two giving :data:`DEFAULT_SEGMENTS` segments per record."""
    longest = n_samples / (1 + (DEFAULT_SEGMENTS - 1) * (1 - overlap))
    return int(2 ** np.floor(np.log2(max(longest, 2))))


def _h1(s_xf: np.ndarray, s_ff: np.ndarray) -> np.ndarray:
    return np.linalg.solve(np.swapaxes(s_ff, 1, 2), np.swapaxes(s_xf, 1, 2)).swapaxes(1, 2)


def _h2(s_xx: np.ndarray, s_fx: np.ndarray) -> np.ndarray:
    return np.linalg.solve(np.swapaxes(s_fx, 1, 2), np.swapaxes(s_xx, 1, 2)).swapaxes(1, 2)


def _hv(matrix: np.ndarray, forces: list[int], responses: list[int]) -> np.ndarray:
    n_in = len(forces)
    values = np.empty((matrix.shape[0], len(responses), n_in), dtype=np.complex128)
    for o, response in enumerate(responses):
        rows = forces + [response]
        _, vectors = np.linalg.eigh(matrix[:, rows][:, :, rows])
        smallest = vectors[:, :, 0]
        values[:, o] = -np.conj(smallest[:, :n_in]) / np.conj(smallest[:, n_in:])
    return values


def _coherence(s_ff: np.ndarray, s_xx: np.ndarray, s_xf: np.ndarray,
               h1: np.ndarray | None = None) -> np.ndarray:
    """Ordinary coherence with one force, else each response's multiple coherence
    (``h1``: the H1 estimate where it is already computed)."""
    auto_x = np.einsum("foo->fo", s_xx).real
    if s_ff.shape[1] == 1:
        return np.abs(s_xf) ** 2 / (auto_x[:, :, None] * s_ff[:, :, 0].real[:, None, :])
    h1 = _h1(s_xf, s_ff) if h1 is None else h1
    explained = np.einsum("foi,fij,foj->fo", h1, s_ff, h1.conj()).real
    return np.repeat((explained / auto_x)[:, :, None], s_ff.shape[1], axis=2)


def estimate_frf(time: TimeData, excitation: Sequence[str], *,
                 estimator: Estimator = "H1", window: str | tuple = "hann",
                 nperseg: int | None = None, overlap: float = 0.5,
                 responses: Sequence[str] | None = None,
                 test: Literal[TESTS] = "random",
                 impact: ImpactOptions | None = None) -> FRF:
    """Estimate FRFs from time data by Welch averaging.

    Parameters
    ----------
    time : TimeData
        Force and response channels, one or more records (all are averaged).
    excitation : sequence of str
        The force channels (the FRF's inputs).
    estimator : {"H1", "H2", "Hv"}
        See the module notes.
    window : str or tuple
        Segment window (:func:`scipy.signal.get_window`; periodic).
    nperseg : int, optional
        Samples per segment (default :func:`default_nperseg`); at most a record.
    overlap : float
        Share of a segment shared with the next.
    responses : sequence of str, optional
        Response channels (default: every channel that is not a force).
    test : {"random", "impact"}
        ``impact``: every record is one hit, transformed whole with the force and
        exponential windows of ``impact`` and checked (:mod:`pipeline.estimation.impact`);
        ``window``, ``nperseg`` and ``overlap`` are then not used.
    impact : ImpactOptions, optional
        The impact test's windows and checks (default :class:`ImpactOptions`).

    Returns
    -------
    FRF
        Values (n_freq, n_out, n_in) in the kind of the responses' quantity, SI units;
        ``coherence`` as in the module notes; ``metadata["estimation"]``.

    Raises
    ------
    DimensionError
        An unknown estimator, responses of mixed quantities, MIMO H2 with other than
        as many responses as forces, segments longer than a record.
    UnknownDofError
        An excitation that is no force channel, a response that is no response channel.
    """
    if estimator not in ESTIMATORS:
        raise DimensionError(f"estimator must be one of {list(ESTIMATORS)}, got {estimator!r}")
    forces = time.index(excitation, force=True)
    responses = time.responses if responses is None else tuple(responses)
    outputs = time.index(responses, force=False)
    kinds = {time.quantities[i] for i in outputs}
    if len(kinds) != 1:
        raise DimensionError(f"time data {time.name!r}: the responses must be of one quantity "
                             f"(an FRF has one kind), got {sorted(kinds) or 'none'}; choose "
                             "them with responses=")
    if test == "impact":
        options = impact or ImpactOptions()
        spectra, sigma, rejected = impact_spectra(time, forces, options)
        processing = {"test": "impact", "decay": options.decay,
                      "force_window_s": options.force_window_s,
                      "double_hit_share": options.double_hit_share, "reject": options.reject}
    elif test == "random":
        segment = nperseg or default_nperseg(time.n_samples, overlap)
        spectra = cross_spectra(time.records, time.sample_rate_hz, window=window,
                                nperseg=segment, overlap=overlap)
        processing = {"test": "random", "nperseg": segment, "overlap": overlap,
                      "window": window if isinstance(window, str) else list(window)}
    else:
        raise DimensionError(f"test must be one of {list(TESTS)}, got {test!r}")
    spectra = spectra.without_dc()
    s = spectra.matrix
    s_ff, s_xx = s[:, forces][:, :, forces], s[:, outputs][:, :, outputs]
    s_xf, s_fx = s[:, outputs][:, :, forces], s[:, forces][:, :, outputs]
    values = _estimate(s, forces, outputs, estimator, (s_ff, s_xx, s_xf, s_fx))
    condition = np.linalg.cond(s_ff) if len(forces) > 1 else np.ones(s.shape[0])
    metadata = {"estimation": {
        "estimator": estimator, **processing, "sample_rate_hz": time.sample_rate_hz,
        "records": time.n_records, "segments": spectra.segments,
        "effective_averages": spectra.effective_averages,
        "force_condition_max": float(condition.max()),
        "coherence": "ordinary" if len(forces) == 1 else "multiple"}}
    if test == "impact":
        metadata["exponential_window"] = {"sigma_per_s": sigma, "decay": options.decay}
        metadata["rejected_records"] = {str(r): reason for r, reason in rejected.items()}
    coherence = _coherence(s_ff, s_xx, s_xf, values if estimator == "H1" else None)
    return FRF(spectra.frequency, frozen(values), tuple(responses), tuple(excitation),
               kind=KIND_OF_RESPONSE[kinds.pop()], name=time.name,
               coherence=np.clip(coherence, 0.0, 1.0), metadata=metadata)


def _estimate(s: np.ndarray, forces: list[int], outputs: list[int], estimator: str,
              blocks: tuple[np.ndarray, ...]) -> np.ndarray:
    """The estimator's values (n_freq, n_out, n_in) from the spectral matrix ``s`` and
    its blocks ``(S_ff, S_xx, S_xf, S_fx)``."""
    s_ff, s_xx, s_xf, s_fx = blocks
    if estimator == "H1":
        return _h1(s_xf, s_ff)
    if estimator == "Hv":
        return _hv(s, forces, outputs)
    if len(forces) == 1:
        return np.einsum("foo->fo", s_xx)[:, :, None] / s_fx[:, 0, :, None]
    if len(outputs) != len(forces):
        raise DimensionError(f"MIMO H2 needs as many responses as forces ({len(forces)}), got "
                             f"{len(outputs)}; give responses= or use H1 or Hv")
    return _h2(s_xx, s_fx)

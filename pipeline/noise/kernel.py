"""Compiled Monte Carlo kernel: runs a coupling program on every tile and stores the errors.

A noise study couples ``n_trials x n_lines`` tiny systems (the half-car: 6 DoFs,
2 interface pairs) by four methods and keeps two float32 numbers per method,
component, trial and line.  Evaluated with numpy, every step is a pass over
memory of its own (about a thousand per system); here one compiled function
(numba) takes a tile of :data:`TILE` lines of one trial at a time, loads its
block entries, runs the problem's program (:mod:`pipeline.noise.program`: every
method as a list of complex operations on vectors of the tile's lines) and
writes the errors: nothing of the size of the coupled results reaches memory.
Every operation is a loop over the tile's lanes, so it is vectorised, and free of
per-line branches (pivoting is compare-and-select).

The interpreter is the same function for every problem, so numba compiles it
once per Python environment (cached on disk; the benchmark's cold-start case
measures what that costs), whatever the number of substructures, DoFs or methods.
"""


from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from pipeline.noise.program import ACC, COPY, MSUB, MUL, ONE, PIVOT, RECIP, SWAP

#: Lines per tile: every register of a tile stays in the core's cache (a
#: compile-time constant of the kernel).
TILE = 64
_JIT = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": True}


class KernelBatch(NamedTuple):
    """One batch of trials: the data the kernel reads on the batch's lines, and its stores.

    Attributes
    ----------
    bushing : ndarray, shape (2, n_lines, k)
        Bushing receptance (real and imaginary parts).
    exact : ndarray, shape (2, n_comp, n_lines)
        ``H_exact`` (parts).
    scale : ndarray, shape (n_comp, n_lines)
        ``1 / |H_exact|``.
    peak : ndarray, shape (n_comp,)
        ``max_f |H_exact|``.
    error, magnitude : ndarray, shape (n_methods, n_comp, n_trials, n_lines), float32
        The stores.
    first : int
        Trial index of the batch's first trial in the stores.
    differences : ndarray, shape (n_batch, n_methods)
        Receives the largest ``|H_m - H_first| / peak`` per trial.
    """

    bushing: np.ndarray
    exact: np.ndarray
    scale: np.ndarray
    peak: np.ndarray
    error: np.ndarray
    magnitude: np.ndarray
    first: int
    differences: np.ndarray


# ------------------------------------------------------------ compiled part
# Registers are held as an array of shape (2 * n_registers, TILE): the real
# parts of a register, then its imaginary parts, each row's lanes contiguous, so
# the loops over the lanes are plain float64 vector code.  Operations run on every lane of a tile
# (a constant trip count); the lanes past the end of the axis are never stored.

@numba.njit(**_JIT)
def run_program(program, blocks, batch, regs, select):  # pragma: no cover (compiled)
    """The program on every tile of every trial of a batch.

    One function without callees, with few array views and no numpy calls but
    ``sqrt``: numba's time to compile it grows with its code (each callee, or each
    view, adds to it), and the first study in a new environment pays it.

    Parameters
    ----------
    program : pipeline.noise.program.Program
    blocks : tuple of ndarray, each shape (n_batch, n_lines, n_out_s, n_in_s), complex
        Noisy receptances (m/N) on the batch's lines.
    batch : KernelBatch
        Written: ``error``, ``magnitude`` (at trials ``first:first + n_batch``) and
        ``differences``.
    regs : ndarray, shape (2 * n_registers, TILE)
        Scratch registers, row ``2 r`` the real and ``2 r + 1`` the imaginary parts
        of register ``r``; zero where the program never writes (``ZERO``).
    select : ndarray of bool, shape (TILE,)
        Scratch: the lanes that the last ``PIVOT`` selected.
    """
    ops, scale, loads, bushings, results = (program.ops, program.scale, program.loads,
                                            program.bushings, program.results)
    exact, inverse, peak, error, magnitude = (batch.exact, batch.scale, batch.peak,
                                              batch.error, batch.magnitude)
    n_batch, n_lines = blocks[0].shape[0], blocks[0].shape[1]
    for t in range(n_batch):
        trial = batch.first + t
        for start in range(0, n_lines, TILE):
            w = TILE if start + TILE <= n_lines else n_lines - start
            # indices below run from 0 (views of the tile): numba's negative-index
            # handling of `start + lane` would keep the loops from vectorising
            for q in range(loads.shape[0]):
                i, j, reg = loads[q, 1], loads[q, 2], loads[q, 3]
                values = blocks[loads[q, 0]][t, start:start + w]
                for lane in range(w):
                    v = values[lane, i, j]
                    regs[2 * reg, lane], regs[2 * reg + 1, lane] = v.real, v.imag
            for q in range(bushings.shape[0]):
                pair, reg = bushings[q, 0], bushings[q, 1]
                for part in range(2):
                    tile = batch.bushing[part, start:start + w]
                    for lane in range(w):
                        regs[2 * reg + part, lane] = tile[lane, pair]
            for o in range(ops.shape[0]):
                code, d, a, b = ops[o, 0], ops[o, 1], ops[o, 2], ops[o, 3]
                if code == MSUB:  # one store per loop: few enough aliasing checks to vectorise
                    for lane in range(TILE):
                        regs[2 * d, lane] -= regs[2 * a, lane] * regs[2 * b, lane] - regs[2 * a + 1, lane] * regs[2 * b + 1, lane]
                    for lane in range(TILE):
                        regs[2 * d + 1, lane] -= regs[2 * a, lane] * regs[2 * b + 1, lane] + regs[2 * a + 1, lane] * regs[2 * b, lane]
                elif code == ACC:
                    for lane in range(TILE):
                        regs[2 * d, lane] += scale[o] * regs[2 * a, lane]
                        regs[2 * d + 1, lane] += scale[o] * regs[2 * a + 1, lane]
                elif code == COPY:
                    for lane in range(TILE):
                        regs[2 * d, lane] = scale[o] * regs[2 * a, lane]
                        regs[2 * d + 1, lane] = scale[o] * regs[2 * a + 1, lane]
                elif code == MUL:
                    for lane in range(TILE):
                        ar, ai = regs[2 * a, lane], regs[2 * a + 1, lane]
                        br, bi = regs[2 * b, lane], regs[2 * b + 1, lane]
                        regs[2 * d, lane] = ar * br - ai * bi
                        regs[2 * d + 1, lane] = ar * bi + ai * br
                elif code == PIVOT:
                    for lane in range(TILE):
                        ar, ai = regs[2 * a, lane], regs[2 * a + 1, lane]
                        br, bi = regs[2 * b, lane], regs[2 * b + 1, lane]
                        select[lane] = ar * ar + ai * ai > br * br + bi * bi
                elif code == SWAP:
                    for part in range(2):
                        for lane in range(TILE):
                            x, y = regs[2 * a + part, lane], regs[2 * b + part, lane]
                            regs[2 * a + part, lane] = y if select[lane] else x
                            regs[2 * b + part, lane] = x if select[lane] else y
                elif code == RECIP:
                    for lane in range(TILE):
                        ar, ai = regs[2 * a, lane], regs[2 * a + 1, lane]
                        size = ar * ar + ai * ai
                        regs[2 * d, lane], regs[2 * d + 1, lane] = ar / size, -ai / size
                elif code == ONE:
                    for lane in range(TILE):
                        regs[2 * d, lane], regs[2 * d + 1, lane] = 1.0, 0.0
            for q in range(results.shape[1]):
                h0 = results[0, q]
                for m in range(results.shape[0]):
                    h = results[m, q]
                    errors = error[m, q, trial, start:start + w]
                    ratios = magnitude[m, q, trial, start:start + w]
                    largest = 0.0
                    for lane in range(w):
                        hr, hi = regs[2 * h, lane], regs[2 * h + 1, lane]
                        er, ei = hr - exact[0, q, start + lane], hi - exact[1, q, start + lane]
                        errors[lane] = np.sqrt(er * er + ei * ei) * inverse[q, start + lane]
                        ratios[lane] = np.sqrt(hr * hr + hi * hi) * inverse[q, start + lane]
                        dr, di = hr - regs[2 * h0, lane], hi - regs[2 * h0 + 1, lane]
                        square = dr * dr + di * di
                        if square > largest:
                            largest = square
                    difference = np.sqrt(largest) / peak[q]
                    if difference > batch.differences[t, m]:
                        batch.differences[t, m] = difference


@numba.njit(**_JIT)
def transpose(values: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover (compiled)
    """``out[j, i] = values[i, j]`` for 2-D arrays, in cache-sized 32 x 32 blocks.

    About 3x faster than numpy's copy of a transposed view for the (n_trials,
    n_lines) float32 stores of the noise study.
    """
    rows, cols = values.shape
    for i0 in range(0, rows, 32):
        for j0 in range(0, cols, 32):
            for i in range(i0, min(i0 + 32, rows)):
                for j in range(j0, min(j0 + 32, cols)):
                    out[j, i] = values[i, j]

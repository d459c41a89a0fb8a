"""Benchmark: ingest a 2,000-record UFF file against pyuff's bare read, and Parquet.

Writes a synthetic FRF matrix (40 responses x 50 references = 2,000 dataset 58
records) into a temporary folder as ASCII UFF (double precision) and as binary
UFF (58b), then times, best of ``--repeat`` runs:

- ``pyuff``: ``pyuff.UFF(path).read_sets()``, the bare read (a list of dicts);
- ``grcfbs``: ``pipeline.io.read_frf(path)``, which runs the same pyuff read and
  then checks every record and assembles the FRF matrix;
- ``parquet``: ``read_frf`` of the same FRF written as tidy Parquet.

Times are CPU seconds of this process, best of the rounds, pyuff and grcfbs
alternating.

Not a timed test: run it by hand and read the table::

    python -m benchmarks.ingest [--records 2000] [--lines 400] [--repeat 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyuff

from pipeline.frf import FRF
from pipeline.io import read_frf, write_frf

RESPONSES = 40


def synthetic(records: int, lines: int) -> FRF:
    """An accelerance matrix with ``records`` entries on a 0.5 Hz grid, seeded."""
    references = records // RESPONSES
    rng = np.random.default_rng(2000)
    shape = (lines, RESPONSES, references)
    values = rng.normal(size=shape) + 1j * rng.normal(size=shape)
    return FRF(0.5 * np.arange(1, lines + 1), values,
               tuple(f"{n}:+Z" for n in range(1, RESPONSES + 1)),
               tuple(f"{100 + n}:+X" for n in range(1, references + 1)),
               kind="accelerance", name="benchmark")


def best(tasks: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """Shortest CPU time (s) of each task over ``repeat`` rounds, the tasks alternating.

    CPU time of this process and alternating rounds keep the comparison fair on a
    machine that other work slows down.
    """
    times: dict[str, list[float]] = {name: [] for name in tasks}
    for _ in range(repeat):
        for name, task in tasks.items():
            start = time.process_time()
            task()
            times[name].append(time.process_time() - start)
    return {name: min(values) for name, values in times.items()}


def main() -> None:
    """Run the benchmark and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=2000)
    parser.add_argument("--lines", type=int, default=400)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    frf = synthetic(args.records, args.lines)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        parquet = write_frf(frf, Path(folder) / "benchmark.parquet")
        for suffix, label in ((".uff", "UFF 58 ASCII double"), (".ufb", "UFF 58b binary double")):
            path = write_frf(frf, Path(folder) / f"benchmark{suffix}")
            times = best({"pyuff": lambda: pyuff.UFF(str(path)).read_sets(),
                          "grcfbs": lambda: read_frf(path)}, args.repeat)
            rows.append(f"| {label} | {path.stat().st_size / 1e6:.1f} | {times['pyuff']:.2f} | "
                        f"{times['grcfbs']:.2f} | "
                        f"{100 * (times['grcfbs'] / times['pyuff'] - 1):+.0f} % |")
        reread = best({"parquet": lambda: read_frf(parquet)}, args.repeat)["parquet"]
        rows.append(f"| tidy Parquet (same FRF) | {parquet.stat().st_size / 1e6:.1f} | - | "
                    f"{reread:.2f} | - |")
    print(f"{args.records} records x {args.lines} lines; CPU seconds, best of {args.repeat}\n")
    print("| file | MB | pyuff read_sets | grcfbs read_frf | overhead |")
    print("|---|---:|---:|---:|---:|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()

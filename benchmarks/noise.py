"""Monte Carlo throughput of the noise study: batched trials against a per-trial loop.

The half-car (body + suspension, 3000 lines 0.05-30 Hz by default), 1 % proportional
noise on every entry, four methods (lm-fbs, jetmundsen, jetmundsen-measured, primal)
on the same draws, statistics for the 16 components.  The loop runs the same code
with one trial per batch, i.e. a Python loop over trials around the same maths.
Not a timed test: run it by hand,

    PYTHONPATH=. python benchmarks/noise.py [--lines 3000] [--trials 300] [--loop-trials 60]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.noise_helpers import (ALL_COMPONENTS, half_car_problem,  # noqa: E402
                                 proportional_everywhere)
from pipeline.compute import LocalBackend  # noqa: E402
from pipeline.noise_study import NOISE_METHODS, TrialSet, run_trial_sets  # noqa: E402


def throughput(problem, noise, trials: int, batch_trials: int, budget_mb: float) -> float:
    """Trials per second of one Monte Carlo run."""
    start = time.perf_counter()
    run_trial_sets(problem, [TrialSet(noise, 1, (0, 0), trials, NOISE_METHODS, budget_mb,
                                      batch_trials)], LocalBackend())
    return trials / (time.perf_counter() - start)


def main() -> None:
    """Print trials per second, batched and looped."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=3000)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--loop-trials", type=int, default=60)
    parser.add_argument("--memory-budget-mb", type=float, default=1024.0)
    args = parser.parse_args()
    problem = half_car_problem(np.linspace(0.05, 30.0, args.lines), ALL_COMPONENTS)
    noise = proportional_everywhere(problem)
    batched = throughput(problem, noise, args.trials, 0, args.memory_budget_mb)
    looped = throughput(problem, noise, args.loop_trials, 1, args.memory_budget_mb)
    print(f"half-car, {args.lines} lines, {len(NOISE_METHODS)} methods, "
          f"{len(ALL_COMPONENTS)} components")
    print(f"batched   ({args.trials} trials): {batched:8.1f} trials/s")
    print(f"per-trial ({args.loop_trials} trials): {looped:8.1f} trials/s")
    print(f"speed-up: {batched / looped:.2f}x")


if __name__ == "__main__":
    main()

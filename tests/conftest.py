"""Shared fixtures: the real files under tests/data and small synthetic FRFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.frf import FRF

DATA = Path(__file__).parent / "data"


def real(name: str) -> Path:
    """Path of a real file copied from ../shared/data/real (see tests/data/LICENSES.md)."""
    path = DATA / name
    assert path.is_file(), path
    return path


@pytest.fixture
def random_frf() -> FRF:
    """A 2 x 3 mobility FRF on an even axis, with coherence, seeded."""
    rng = np.random.default_rng(7)
    frequency = np.arange(1, 38) * 2.5
    values = rng.normal(size=(37, 2, 3)) + 1j * rng.normal(size=(37, 2, 3))
    coherence = rng.uniform(size=(37, 2, 3))
    return FRF(frequency, values, ("1:+X", "2:+Y"), ("3:+Z", "4:+RX", "5:+RZ"),
               kind="mobility", name="random", coherence=coherence)

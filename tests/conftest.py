"""Shared fixtures: the paper's parameter set and frequency axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.models.half_car import HalfCarParameters

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"


@pytest.fixture(scope="session")
def paper() -> HalfCarParameters:
    return HalfCarParameters.from_toml(DATA / "parameters" / "paper.toml")


@pytest.fixture(scope="session")
def axis() -> np.ndarray:
    return np.linspace(0.05, 30.0, 3000)

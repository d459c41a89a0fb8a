"""Figures of the validation report (matplotlib, no pyplot state)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

#: Line styles per method, so every figure draws a method the same way.
STYLES = {
    "direct": {"color": "black", "lw": 2.6, "ls": "-"},
    "determinant": {"color": "#999999", "lw": 1.6, "ls": (0, (6, 3))},
    "lm-fbs": {"color": "#1f77b4", "lw": 1.4, "ls": "-"},
    "jetmundsen": {"color": "#ff7f0e", "lw": 1.2, "ls": (0, (3, 2))},
    "modal-complex": {"color": "#2ca02c", "lw": 1.0, "ls": (0, (1, 1))},
    "modal-real": {"color": "#d62728", "lw": 1.2, "ls": "-."},
}


def _style(method: str) -> dict:
    return STYLES.get(method, {"lw": 1.0})


def frf_overlay(frequency: np.ndarray, curves: Mapping[str, np.ndarray], title: str,
                unit: str = "m/N") -> Figure:
    """Magnitude (log) and phase of one FRF component, one curve per method.

    Parameters
    ----------
    frequency : ndarray, shape (n_freq,)
        Hz.
    curves : mapping of method name to ndarray, shape (n_freq,), complex
    title : str
    unit : str
        Unit of the FRF magnitude.
    """
    figure = Figure(figsize=(7.0, 4.6))
    magnitude, phase = figure.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    for method, values in curves.items():
        magnitude.semilogy(frequency, np.abs(values), label=method, **_style(method))
        phase.plot(frequency, np.degrees(np.angle(values)), **_style(method))
    magnitude.set_ylabel(f"|H| [{unit}]")
    magnitude.set_title(title)
    magnitude.grid(True, which="both", alpha=0.3)
    magnitude.legend(fontsize=8, ncol=3)
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    phase.set_yticks([-180, -90, 0, 90, 180])
    phase.grid(True, alpha=0.3)
    figure.tight_layout()
    return figure


def error_versus_frequency(frequency: np.ndarray, errors: Mapping[str, np.ndarray],
                           title: str) -> Figure:
    """Relative error against the reference per method, log scale.

    Parameters
    ----------
    errors : mapping of method name to ndarray, shape (n_freq,)
        Dimensionless error (largest over the components at each line).
    """
    figure = Figure(figsize=(7.0, 3.6))
    axes = figure.subplots()
    floor = np.finfo(np.float64).eps
    for method, error in errors.items():
        axes.semilogy(frequency, np.maximum(error, floor), label=method, **_style(method))
    axes.set_xlabel("frequency [Hz]")
    axes.set_ylabel("relative error [-]")
    axes.set_title(title)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8, ncol=3)
    figure.tight_layout()
    return figure

"""Frequency-based substructuring: coupling and decoupling of labelled FRFs."""

from pipeline.coupling.assembly import Bushing
from pipeline.coupling.methods import METHODS, couple, decouple, point_masses

__all__ = ["METHODS", "Bushing", "couple", "decouple", "point_masses"]

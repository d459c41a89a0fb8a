"""Exception and warning hierarchy of the pipeline.

Every error derives from :class:`PipelineError` and also from the builtin it
refines, so callers may catch either.  Messages name what was expected, what
arrived, and the fix.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.problems import Problem


class PipelineError(Exception):
    """Base class of every error raised by the pipeline."""


class DimensionError(PipelineError, ValueError):
    """Array shapes or label counts do not agree."""


class InvalidOptionError(PipelineError, ValueError):
    """An option has a value outside what it allows (an unknown method, estimator or
    variant, a parameter out of range); shapes are :class:`DimensionError`."""


class UnknownDofError(PipelineError, KeyError):
    """A DoF label was asked for that the FRF or model does not have."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class FrequencyMismatchError(PipelineError, ValueError):
    """Two FRFs that must share a frequency axis do not."""


class ConfigError(PipelineError, ValueError):
    """A study configuration is invalid; the message lists every problem.

    Attributes
    ----------
    problems : tuple of Problem
        Each problem with its key path (``grcfbs check --json`` lists them); empty when
        the file could not be read or parsed as TOML (the message says why).
    """

    def __init__(self, message: str, problems: Sequence[Problem] = ()) -> None:
        super().__init__(message)
        self.problems = tuple(problems)


class IngestError(PipelineError, ValueError):
    """A file could not be read; the message names the file and record."""


class FilterError(PipelineError, ValueError):
    """A noise filter cannot run on the FRF or parameters it was given."""


class SingularInterfaceError(PipelineError, ValueError):
    """The interface matrix cannot be solved at some frequency lines."""


class SingularMatrixError(PipelineError, ValueError):
    """A model's (dynamic) stiffness matrix cannot be factorised at some line."""


class ResourceError(PipelineError, MemoryError):
    """A computation would need more memory than the machine has; refused before it runs."""


class ComputeError(PipelineError, RuntimeError):
    """The compute backend (a Dask scheduler or cluster) cannot run the study's tasks."""


class IllConditionedInterfaceWarning(UserWarning):
    """The interface matrix is badly conditioned; results may amplify noise."""


class DofLabelError(PipelineError, ValueError):
    """A DoF label is not of the form ``"node:dir"`` (for example ``"22:+X"``)."""


class ExportError(PipelineError, ValueError):
    """An output cannot be written (it exists, or the format cannot hold the FRF)."""


class IngestWarning(UserWarning):
    """A file was read, but something in it was repaired, skipped or assumed."""


class ExportWarning(UserWarning):
    """A file was written, but the format could not hold everything exactly."""


class VirtualPointWarning(UserWarning):
    """A virtual point's channels or impacts are inconsistent with its interface modes."""


class SemmConsistencyWarning(UserWarning):
    """A measured channel of a SEMM substructure disagrees with the hybrid of the others."""


class InvalidTrialsWarning(UserWarning):
    """Noise-study trials whose coupled result is not finite; their lines' statistics are NaN."""


class OutputTargetError(PipelineError, ValueError):
    """The output folder cannot be used: a file, not writable, or in use by another run."""


class OutputWriteError(PipelineError, OSError):
    """Writing the outputs failed after the computation (disk full, permissions changed)."""

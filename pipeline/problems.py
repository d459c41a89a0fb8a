"""Problems found while checking a study or reading a file: each where and what.

Validation never stops at the first problem: every check adds what it finds to a
:class:`Problems` list as a :class:`Problem` (a key path such as
``substructures[1].springs[0]``, or a file's ``record 3``, and the message), and the
caller raises them together (:meth:`Problems.text`).  A check that must know whether
its own part failed collects that part in a scope of its own, whose problems also go to
the caller's list when the scope ends::

    with problems.scoped() as found:
        check_springs(entry, where, found)
    if found:
        return None

(File readers list their problems as the lines of one
:class:`~pipeline.errors.IngestError`, each naming its record.)
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem.

    Attributes
    ----------
    path : str
        Where: a config key path (``substructures[1].springs[0]``), a file's record
        (``record 3``); ``""`` for the whole config or file.
    message : str
        What was expected, what arrived, and the fix.
    """

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class Problems(list[Problem]):
    """The problems found so far, in the order they were found."""

    def add(self, path: str, message: str) -> None:
        """Record a problem at ``path``."""
        self.append(Problem(path, message))

    @contextmanager
    def scoped(self) -> Iterator[Problems]:
        """A list of the problems found inside the ``with`` block, added to this one
        when the block ends (also by ``return`` or an exception)."""
        found = Problems()
        try:
            yield found
        finally:
            self += found

    def text(self, heading: str) -> str:
        """``heading`` and one indented line per problem, for an error message."""
        return heading + "\n  " + "\n  ".join(map(str, self))

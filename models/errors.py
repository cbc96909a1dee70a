"""Exceptions raised by the domain packages (models/, solvers/).

    CdprError
    ├── DefinitionError        a robot-definition file is malformed or physically degenerate
    ├── InvalidInputError      an argument has the wrong shape, a NaN, or is out of range
    └── UnsupportedError       a method does not apply to this robot (polygon at redundancy != 2)

Infeasible physics is never an exception: solvers return a result with a status.
The service maps this tree to HTTP in one place (``service/errors.py``).
"""

from __future__ import annotations


class CdprError(Exception):
    """Base of every domain error. ``field`` names the offending input (dotted path) when known."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class DefinitionError(CdprError):
    """A robot definition is malformed or degenerate."""


class InvalidInputError(CdprError):
    """A call got a malformed argument (shape, NaN, out of range)."""


class UnsupportedError(CdprError):
    """The requested method does not apply to this robot or option set."""

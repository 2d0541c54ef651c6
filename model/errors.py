"""Errors raised by the model for input it cannot use.

The service maps :class:`ModelInputError` to HTTP 422 / CLI exit 2, using
``field`` to name what was wrong.
"""

from __future__ import annotations


class ModelInputError(ValueError):
    """Input that is physically or numerically unusable.

    Parameters
    ----------
    field:
        Name of the offending input (as the user wrote it, e.g. ``"L0_m"``).
    reason:
        Human-readable explanation of what is wrong and, where possible, what
        would be acceptable.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        # picklable with its two arguments, so it crosses process-pool and Dask boundaries
        return (type(self), (self.field, self.reason))


class ConvergenceError(RuntimeError):
    """An iterative solver did not converge (a defect of the inputs or the solver)."""

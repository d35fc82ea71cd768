"""User-facing errors: one line that names the place, the rule and the fix."""

from __future__ import annotations


class NetsimError(Exception):
    """An error caused by the user's model or data; the CLI prints it on one line, exit 2."""

    def __init__(self, message: str, where: str | None = None) -> None:
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)

    def located(self, where: str) -> NetsimError:
        """The same error with a place prefixed (a file, a file:line, a key path)."""
        return NetsimError(self.message, f"{where} {self.where}" if self.where else where)


class ReductionError(NetsimError):
    """The network's equations cannot be reduced to an ODE; ``nodes`` are the culprits."""

    def __init__(self, message: str, nodes: list[str]) -> None:
        self.nodes = nodes
        super().__init__(message)


class SolverError(NetsimError):
    """The integration failed or produced non-finite values."""


class AccuracyError(SolverError):
    """A finished run failed its checks (not finite, or its energy balance does not close):
    not the user's input, but not a result either.  The CLI exits with status 1."""

    exit_status = 1

"""User-facing errors and warnings: one line that names the place, the rule and the fix."""

from __future__ import annotations

import warnings


class NetsimError(Exception):
    """An error caused by the user's model or data; the CLI prints it on one line, exit 2."""

    def __init__(self, message: str, where: str | None = None) -> None:
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)

    def located(self, where: str) -> NetsimError:
        """The same error with a place prefixed (a file, a file:line, a key path).

        A copy of the same class, so callers can still catch the subclass and read its
        attributes (e.g. :attr:`ReductionError.nodes`).
        """
        # not copy.copy: it would call __init__ again, whose signature subclasses may change
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.where = f"{where} {self.where}" if self.where else where
        new.args = (f"{new.where}: {new.message}",)
        return new


class KeyPathError(NetsimError):
    """An error inside a value a user gave as a mapping or list (a curve, a time function):
    ``path`` is the key path inside that value (``("table", "t", 2)``), which the front end
    prefixes with where the value sits (``file:line elements.push.F.table.t[2]``)."""

    def __init__(self, message: str, path: tuple = ()) -> None:
        self.path = tuple(path)
        super().__init__(message)


class ReductionError(NetsimError):
    """The network's equations cannot be reduced to an ODE; ``nodes`` are the culprits."""

    def __init__(self, message: str, nodes: list[str]) -> None:
        self.nodes = nodes
        super().__init__(message)


class SolverError(NetsimError):
    """The integration failed or produced non-finite values (the CLI exits with status 1: the
    command was right, the run failed)."""

    exit_status = 1


class AccuracyError(SolverError):
    """A finished run failed its checks (not finite, or its energy balance does not close):
    not the user's input, but not a result either.  The CLI exits with status 1."""


class NetsimWarning(UserWarning):
    """Something the user should check, though netsim could go on (the CLI prints one line)."""


def warn(message: str, stacklevel: int = 1) -> None:
    """Issue a :class:`NetsimWarning`; ``netsim`` prints it as ``netsim: warning: message``.

    ``stacklevel`` 1 names the caller of ``warn`` as the warning's place, 2 its caller, ...
    """
    warnings.warn(message, NetsimWarning, stacklevel=stacklevel + 1)

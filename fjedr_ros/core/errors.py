"""Errors of the numerical core: one class per kind of fault, each a standard exception."""

from typing import Optional


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or shape, or out of range.

    The message names the parameter (``section.name``) and, when known, the file it came from.
    """

    def __init__(self, name: str, problem: str, source: Optional[str] = None) -> None:
        self.name = name
        self.problem = problem
        self.source = source
        where = f'{source}: ' if source else ''
        super().__init__(f"{where}parameter '{name}' {problem}")


class SimulationError(RuntimeError):
    """The simulation cannot go on (a non-finite state, an inconsistent input)."""

"""Errors of the numerical core: one class per kind of fault, each a standard exception."""

from typing import Optional

__all__ = [
    'ParameterError',
    'SimulationError',
    'ModelError',
    'NativeBuildError',
]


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


class ModelError(ValueError):
    """A robot model (a URDF) cannot serve as eq. (1): it does not parse, lacks an actuated joint,
    or has a bad inertia. The message names the file and the joint or link."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f'{source}: {problem}')


class NativeBuildError(RuntimeError):
    """The compiled arm period (core/native) cannot be built or loaded here: the message says
    what is missing (a compiler, Pinocchio's or Eigen's headers) or what the compiler said. The
    plant then keeps its Python path."""

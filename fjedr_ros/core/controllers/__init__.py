"""Decentralized voltage controllers, one law per joint, vectorized over the joints."""

from .base import ControllerState, lyapunov_solution
from .dafc import DAFCController
from .fat import FATController

__all__ = ['ControllerState', 'DAFCController', 'FATController', 'lyapunov_solution']

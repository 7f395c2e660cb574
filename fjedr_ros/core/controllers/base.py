"""What the DAFC and FAT controllers share: the Lyapunov matrix of their error dynamics, and
forward-Euler adaptation at the sample period.

A controller's `step(t, dt, reference, measurement) -> u` takes dt, the time since its previous
step (0 at the first). It first advances its adaptive states over that dt with the derivative it
computed at the previous sample (forward Euler, consistent with the sample period h), then
computes the command from the new sample and the derivative for the next interval.

`hold()` is an addition to the paper's laws (docs/hiccups.md): told that the command of the step
before was not applied (the actuator held 0 V: a stale command, strangers on its topic, a
command never sent), the next step does not carry the adaptive and integrator states over that
interval. They would otherwise learn from an error that no command of theirs made, and wind up:
after a 1 s pause of its process the FAT asked for thousands of volts.
"""

from dataclasses import dataclass
from typing import Callable, Dict, Optional, Protocol, Tuple

import numpy as np

from ..sensing import Measurement
from ..trajectory import Reference
from ..types import FloatArray, Vector

__all__ = [
    'lyapunov_solution',
    'ControllerState',
    'state_problem',
    'Controller',
    'hold_adaptation',
    'uses_applied',
    'set_run_time_gain',
    'GainSetter',
    'per_joint_array',
    'apply_gain',
    'AdaptiveController',
]


def lyapunov_solution(kp: float, kd: float, q_diag: Vector) -> FloatArray:
    """P with A^T P + P A = -Q for A = [[0, 1], [-kp, -kd]], Q = diag(q_diag), eqs. (27), (46)."""
    # here, not at the top: scipy.linalg is a third of a node's start, and only controllers use it
    from scipy.linalg import solve_continuous_lyapunov

    a = np.array([[0.0, 1.0], [-kp, -kd]])
    return solve_continuous_lyapunov(a.T, -np.diag(np.asarray(q_diag, dtype=float)))


@dataclass
class ControllerState:
    """The controller's view after a step, per joint: what its internal-state topic publishes."""

    e: np.ndarray
    edot: np.ndarray
    u: np.ndarray
    estimate: np.ndarray  # FAT: the uncertainty estimate; DAFC: the fuzzy output
    weights: np.ndarray  # the adaptive weights (n, Y) used for this step

    @property
    def weight_norm(self) -> FloatArray:
        """The norm of the adaptive weights, per joint (computed when asked: a batch run
        takes it from all the weights at once)."""
        return np.linalg.norm(self.weights, axis=1)


def _shape(value: object) -> Tuple[int, ...]:
    # an array's own shape at once: the batch simulator checks every step's state
    return value.shape if type(value) is np.ndarray else np.shape(np.asarray(value))


def state_problem(state: Optional[ControllerState], n: int) -> Optional[str]:
    """What is wrong with the state a step left, for n joints (None: nothing): a plug-in's state
    is published and recorded per joint, so a 0-d estimate once killed the controller node."""
    if state is None:
        return 'the step left no state'
    for name in ('e', 'edot', 'u', 'estimate'):
        shape = _shape(getattr(state, name, None))
        if shape != (n,):
            return f'the step left a state whose {name} has shape {shape}, not ({n},)'
    weights = _shape(getattr(state, 'weights', None))
    if len(weights) != 2 or weights[0] != n:
        return f'the step left a state whose weights have shape {weights}, not ({n}, Y)'
    return None


class Controller(Protocol):
    """The interface the DAFC and the FAT follow, and every controller the loop runs:
    `step(t, dt, reference, measurement) -> u` (dt: the time since the previous step, 0 at the
    first), `reset()`, and its view after a step (`state`) and adaptive weights."""

    state: Optional[ControllerState]  # None before the first step
    weights: FloatArray

    def reset(self) -> None: ...

    # optional: hold() -- the previous command was not applied (see hold_adaptation)
    # optional: uses_applied = True -- its step reads measurement.applied (see uses_applied)

    def step(
        self, t: float, dt: float, reference: Reference, measurement: Measurement
    ) -> FloatArray: ...


def uses_applied(controller: Controller) -> bool:
    """Whether a controller's step reads `Measurement.applied` (its class says so with
    `uses_applied = True`): the loop then gives it the voltage applied over the interval before
    each sample, and a node waits for the actuator's report of it (lock-step)."""
    return bool(getattr(controller, 'uses_applied', False))


def hold_adaptation(controller: Controller) -> bool:
    """Tell a controller that its previous command was not applied, so that its next step does
    not adapt over that interval; False if it has no `hold()` (a plug-in that does not offer it
    adapts on)."""
    hold = getattr(controller, 'hold', None)
    if not callable(hold):
        return False
    hold()
    return True


def set_run_time_gain(controller: Controller, name: str, value: Vector) -> None:
    """Change a gain of a running controller (one its plug-in declares dynamic).

    Raises:
        ValueError: the controller changes no gain while it runs, or not this one.
    """
    set_gain = getattr(controller, 'set_gain', None)
    if not callable(set_gain):
        raise ValueError(
            f'{type(controller).__name__} changes no gain while it runs, not {name!r}'
        )
    set_gain(name, value)


GainSetter = Callable[[FloatArray], None]


def per_joint_array(value: Vector, n: int) -> FloatArray:
    """A scalar or a per-joint sequence as a fresh float array of n values."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def apply_gain(
    controller: object, setters: Dict[str, GainSetter], name: str, value: Vector
) -> None:
    """`setters[name]` with `value` as one value per joint of `controller` (its `n`).

    Raises:
        ValueError: `name` is not among the setters.
    """
    setter = setters.get(name)
    if setter is None:
        raise ValueError(
            f'{type(controller).__name__} changes only {", ".join(setters)} while it '
            f'runs, not {name!r}'
        )
    setter(per_joint_array(value, getattr(controller, 'n')))


class AdaptiveController:
    """Forward-Euler integration of the adaptive weights (and any other integrator states)."""

    def __init__(
        self,
        n: int,
        weights_shape: int,
        lyapunov_gains: Tuple[Vector, Vector],
        lyapunov_q: Vector,
        adapt: bool,
        initial_weight: Vector,
    ) -> None:
        self.n = n
        self.adapt = bool(adapt)
        self.lyapunov_q = tuple(np.atleast_1d(np.asarray(lyapunov_q, dtype=float)))
        self._set_lyapunov(*lyapunov_gains)
        self._initial_weight = per_joint_array(initial_weight, n)
        self._weights_shape = weights_shape
        self.reset()

    def _set_lyapunov(self, kp, kd):
        kp, kd = per_joint_array(kp, self.n), per_joint_array(kd, self.n)
        self.lyapunov_gains = (kp, kd)
        p = np.array([lyapunov_solution(kp[i], kd[i], self.lyapunov_q) for i in range(self.n)])
        self.lyapunov_p = p
        # B^T P = H^T P: the second row of P, weights of the two error states in the update law
        self._p21 = p[:, 1, 0]
        self._p22 = p[:, 1, 1]

    def set_gain(self, name: str, value: Vector) -> None:
        """Change one of `run_time_gains` while running; the adaptive weights are kept.

        Raises:
            ValueError: `name` is not one of `run_time_gains`.
        """
        apply_gain(self, self.run_time_setters(), name, value)

    def run_time_setters(self) -> Dict[str, GainSetter]:
        """Each of `run_time_gains` with what changes it (a per-joint array)."""
        return {}

    run_time_gains: Tuple[str, ...] = ()  # the gains `set_gain` may change (a plug-in's dynamic)

    def reset(self) -> None:
        self.weights = np.repeat(self._initial_weight[:, None], self._weights_shape, axis=1)
        self._weight_rate = np.zeros_like(self.weights)
        self.state: Optional[ControllerState] = None
        self._held = False
        self._reset_extra()

    def _reset_extra(self):
        """Reset the controller's own integrator states."""

    def hold(self) -> None:
        """The previous command was not applied: the next step carries no state over its
        interval."""
        self._held = True

    def _advance(self, dt):
        """Carry the adaptive states over the interval that has just passed, unless it was held."""
        if self._held:
            self._held = False
            return
        if dt > 0:
            self._carry(dt)

    def _carry(self, dt):
        """The adaptive states over an interval of dt > 0 (subclasses add their integrators)."""
        self.weights = self.weights + dt * self._weight_rate

    def _error_gradient(self, x1, x2):
        """H^T P x (B^T P X), the scalar per joint that drives the update laws (29), (43)."""
        return self._p21 * x1 + self._p22 * x2

    def _record(self, e, edot, u, estimate):
        self.state = ControllerState(e, edot, u, estimate, self.weights)

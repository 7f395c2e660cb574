"""The command path between a controller and an actuator, without ROS: which voltage commands may
be applied, and when the last valid ones are too old to apply (then: zero volts).

As ros2_control's limiters are: pure, unit tested, and only called by the nodes (plant_simulator,
hardware_bridge). A command is rejected when it is not a finite number or (a whole-arm command)
does not name each joint once with one value each. Every finite command is applied, saturated by
the amplifier as eq. (3) says (core/actuator.py, the one limiter): a command beyond
`command_limit` in magnitude is counted and reported, and marks the run, but it is not turned
into 0 V. Refusing it did harm: a controller whose error grew during a hold asked for more than
the limit, got 0 V, and the error grew further (docs/hiccups.md). A rig that must cut its drive
on such a command opts in with `command_limit_action: cut` (then that joint gets 0 V).
"""

import math
from collections import Counter
from dataclasses import dataclass
from enum import Enum
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import NDArray

__all__ = [
    'Rejection',
    'BeyondLimit',
    'Rejected',
    'check_command',
    'CommandGate',
]


class Rejection(Enum):
    """Why a command was not applied (the diagnostics' rejected_<value> counts)."""

    NON_FINITE = 'non_finite'
    MALFORMED = 'malformed'


class BeyondLimit(Enum):
    """What a finite command beyond `command_limit` becomes (`command_limit_action`)."""

    SATURATE = 'saturate'  # applied as any command: the amplifier saturates it (eq. 3)
    CUT = 'cut'  # that joint gets 0 V: the drive is cut while the controller asks for it


@dataclass(frozen=True)
class Rejected:
    reason: Rejection
    field: str  # the message field: data, name, effort, effort[k]
    problem: str  # what is wrong, for the log


def check_command(value: object, field: str = 'data') -> Optional[Rejected]:
    """None if `value` may reach the actuator (any finite number of volts), else why not."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return Rejected(Rejection.NON_FINITE, field, f'is not a number ({value!r})')
    if not math.isfinite(number):
        return Rejected(Rejection.NON_FINITE, field, f'is not finite ({number})')
    return None


class CommandGate:
    """The latest valid command per joint, and the stale-command timeout.

    Times are the caller's clock in integer nanoseconds. A timeout of 0 never times out.
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        command_limit: float,
        timeout: float,
        beyond_limit: BeyondLimit = BeyondLimit.SATURATE,
    ) -> None:
        self.names: List[str] = list(joint_names)
        self.n = len(self.names)
        self.command_limit = float(command_limit)
        self.beyond_limit = beyond_limit
        self.beyond_limit_count = 0  # commands (per joint value) beyond command_limit so far
        self.largest_beyond_limit = 0.0  # V, the largest magnitude among them
        self.timeout = float(timeout)
        self.commands: NDArray[np.float64] = np.zeros(self.n)
        self.last_valid_ns: Optional[int] = None
        self.timed_out = False
        self.rejections: Counter = Counter()  # Rejection value -> count
        # why commands were not applied since the latest valid one: a hold's cause, when it
        # begins (a rejection's value, or a cause the node judged: late on its way)
        self.refused_since_valid: Counter = Counter()

    def set_timeout(self, seconds: float) -> None:
        """A new stale-command timeout (a run-time change, already checked against its spec)."""
        self.timeout = float(seconds)

    def set_command_limit(self, volts: float) -> None:
        """A new command limit (a run-time change, already checked against its spec)."""
        self.command_limit = float(volts)

    def check_joint_command(self, index: int, value: object) -> Union[Rejected, Dict[int, float]]:
        """A command on joint `index`'s own topic: {index: value}, or why it is rejected."""
        rejected = check_command(value)
        return rejected if rejected else {index: float(value)}  # type: ignore[arg-type]

    def check_arm_command(
        self, names: Sequence[str], effort: Sequence[object]
    ) -> Union[Rejected, Dict[int, float]]:
        """A whole-arm command (JointState: name, effort in volts): {index: value}, or why not."""
        names = list(names)
        if sorted(names) != sorted(self.names) or len(set(names)) != len(names):
            unknown = sorted(set(names) - set(self.names))
            what = (
                f'names unknown joint(s) {unknown}'
                if unknown
                else f'has {len(names)} name(s) for {self.n} joint(s)'
            )
            return Rejected(
                Rejection.MALFORMED, 'name', f'{what}; it must name each of {self.names} once'
            )
        if len(effort) != len(names):
            return Rejected(
                Rejection.MALFORMED, 'effort', f'has {len(effort)} values for {len(names)} names'
            )
        for k, value in enumerate(effort):
            rejected = check_command(value, f'effort[{k}]')
            if rejected:
                return rejected
        return {self.names.index(name): float(value) for name, value in zip(names, effort)}  # type: ignore[arg-type]

    def reject(self, rejected: Rejected) -> int:
        """Count a rejection; returns how many there were so far."""
        self.rejections[rejected.reason.value] += 1
        self.refused_since_valid[rejected.reason.value] += 1
        return sum(self.rejections.values())

    def refuse(self, cause: str) -> None:
        """Count a command the node did not apply for a cause of its own (its way here), so
        that a hold that follows names it."""
        self.refused_since_valid[cause] += 1

    def refusals_since_valid(self) -> str:
        """What came since the latest valid command and was not applied, for the log of a
        hold that begins ('' if nothing came: the commands stopped)."""
        if not self.refused_since_valid:
            return ''
        counts = ', '.join(
            f'{count} {cause.replace("_", " ")}'
            for cause, count in sorted(self.refused_since_valid.items())
        )
        return f' (since the latest valid one, commands came but were not applied: {counts})'

    def accept(self, values: Mapping[int, float], now_ns: int) -> bool:
        """Take valid commands; True if they end a timeout (valid commands are back). One beyond
        command_limit is counted (and, with BeyondLimit.CUT, taken as 0 V)."""
        for i, value in values.items():
            if abs(value) > self.command_limit:
                self.beyond_limit_count += 1
                self.largest_beyond_limit = max(self.largest_beyond_limit, abs(value))
                if self.beyond_limit is BeyondLimit.CUT:
                    value = 0.0
            self.commands[i] = value
        self.last_valid_ns = now_ns
        self.refused_since_valid.clear()
        ended = self.timed_out
        self.timed_out = False
        return ended

    def stale(self, now_ns: int) -> bool:
        if self.timeout <= 0:
            return False
        return self.last_valid_ns is None or (now_ns - self.last_valid_ns) * 1e-9 > self.timeout

    def current(
        self, now_ns: int, timeout_applies: bool = True
    ) -> Tuple[NDArray[np.float64], bool]:
        """The commands to apply now and whether a timeout just began: the latest valid ones, or
        zero volts once they are stale."""
        if timeout_applies and self.stale(now_ns):
            began = not self.timed_out
            self.timed_out = True
            return np.zeros(self.n), began
        return self.commands.copy(), False

"""Whether a controller's previous command was applied, judged by the controller without ROS.

In real time a controller's command can fail to reach the amplifier: the controller's process
paused (a hiccup), the link cut, its command came too late and was not sent (core/arrival.py),
or the plant held 0 V for strangers on the command topic. The plant then holds 0 V, the error
grows, and an adaptive law that goes on integrating learns from an error no command of its own
made: after a 1 s pause the FAT asked for thousands of volts (docs/hiccups.md). So the
controller node asks this watch, before each step, whether the interval just passed was held,
and if so tells the controller (`controllers.base.hold_adaptation`) not to adapt over it.

An interval counts as held when any of these says so:
- the previous step's command was not sent (late, or the step faulted);
- it was longer than `timeout` (the plant's command timeout: the launcher gives it as the
  controller's arrival_limit), so the plant must have held 0 V during part of it;
- the actuator's latest report (fjedr_msgs/ActuatorState, a sample behind) says it holds 0 V.
And for `recovery` seconds after the last held interval: the error then is the hold's own
transient, which the controller's feedback settles, not the plant's uncertainty. Learned from,
it kicks the estimate away and the error after it decays at the slow pace of adaptation: after a
1 s hold the FAT's max |e| 10 to 20 s later was 2.3x the run without it when it froze only over
the hold, 1.5x with 0.5 s of recovery (docs/hiccups.md).
Times are integer nanoseconds.
"""

from typing import Any, Mapping, Optional

__all__ = [
    'HoldWatch',
    'freezes_adaptation',
]


class HoldWatch:
    """One controller's view of whether its commands are applied. A timeout of 0 judges by the
    sent commands and the actuator's reports alone."""

    def __init__(self, timeout_s: float, recovery_s: float = 0.0) -> None:
        self.timeout_ns = round(timeout_s * 1e9)
        self.recovery_ns = round(recovery_s * 1e9)
        self._recover_until: Optional[int] = None
        self._unsent = False
        self._actuator_holds = False
        self._latest_report_ns: Optional[int] = None
        self.held_intervals = 0  # intervals over which the controller did not adapt

    def actuator_report(self, stamp_ns: int, holds: bool) -> None:
        """The actuator's report of the sample stamped `stamp_ns`: whether it held 0 V. An older
        report than the latest one (out of order) is ignored."""
        if self._latest_report_ns is not None and stamp_ns < self._latest_report_ns:
            return
        self._latest_report_ns = stamp_ns
        self._actuator_holds = bool(holds)

    def command_sent(self, sent: bool) -> None:
        """Whether the step just taken sent its command."""
        self._unsent = not sent

    def interval_held(self, stamp_ns: int, dt_ns: int) -> bool:
        """Before the step of the sample stamped `stamp_ns`, whether the interval of dt_ns before
        it is not to be adapted over: it was held, or it is within `recovery` of a held one."""
        held = (
            self._unsent
            or self._actuator_holds
            or (self.timeout_ns > 0 and dt_ns > self.timeout_ns)
        )
        if held:
            self._recover_until = stamp_ns + self.recovery_ns
        elif self._recover_until is not None and stamp_ns <= self._recover_until:
            held = True
        self.held_intervals += held
        return held


def freezes_adaptation(p: Mapping[str, Any]) -> bool:
    """Whether a controller with these parameters freezes its adaptation over held intervals:
    adaptation_during_hold 'freeze', or 'auto' in real time (arrival_limit > 0)."""
    mode = p['adaptation_during_hold']
    return mode == 'freeze' or (mode == 'auto' and p['arrival_limit'] > 0)

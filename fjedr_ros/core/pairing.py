"""Pairing a controller's inputs by stamp, without ROS: each joint state with the reference of the
same instant (lock-step: the plant's clock stamps both), or with the latest reference (real time);
and, for a controller that reads the applied voltage, the actuator's report of the interval before
it (AppliedReports).

What the controller node did in its callbacks, here so that it is tested without DDS.
"""

from typing import Dict, Generic, List, Optional, Tuple, TypeVar

__all__ = [
    'State',
    'Ref',
    'StampPairer',
    'AppliedReports',
]

State = TypeVar('State')
Ref = TypeVar('Ref')


class StampPairer(Generic[State, Ref]):
    """States wait for their reference; `ready` hands out the pairs in stamp order.

    exact: a state is answered only with the reference of its own stamp; a state whose reference
    will not come (a later reference already has) is dropped. Otherwise the latest reference
    serves. At most `keep` unanswered states are kept (nothing answers the older ones).
    """

    def __init__(self, exact: bool, keep: int = 100) -> None:
        self.exact = exact
        self.keep = keep
        self.states: Dict[int, State] = {}
        self.references: Dict[int, Ref] = {}
        self.latest_reference: Optional[Ref] = None

    def add_state(self, stamp: int, state: State) -> None:
        self.states[stamp] = state

    def add_reference(self, stamp: int, reference: Ref) -> None:
        self.latest_reference = reference
        if self.exact:
            self.references[stamp] = reference

    def ready(
        self, last_answered: Optional[int], most: Optional[int] = None
    ) -> List[Tuple[int, State, Ref]]:
        """The (stamp, state, reference) pairs that can be answered now, oldest first, at most
        `most` of them; what they leave behind is trimmed (references older than the last answered
        stamp)."""
        out: List[Tuple[int, State, Ref]] = []
        for stamp in sorted(self.states):
            if most is not None and len(out) >= most:
                break
            ref = self.references.pop(stamp, None) if self.exact else self.latest_reference
            if ref is None:
                if self.exact and any(s > stamp for s in self.references):
                    del self.states[
                        stamp
                    ]  # a later reference came: this one will not (started late)
                    continue
                break
            out.append((stamp, self.states.pop(stamp), ref))
        for old in sorted(self.states)[: -self.keep]:
            del self.states[old]
        last = out[-1][0] if out else last_answered
        if self.exact and last is not None:
            for old in [s for s in self.references if s < last]:
                del self.references[old]
        return out


class AppliedReports:
    """The actuator's reports of the voltage it applied for each sample (the interval from that
    sample to the next), for a controller that reads Measurement.applied.

    A step at stamp s is given the latest report of a sample before s. exact (lock-step): a step
    waits until the report of the sample it follows is in, so that it is given the interval just
    passed, as the batch simulator gives it (the plant sends that report right after the joint
    state). Otherwise (real time) nothing waits: a step is given the latest report it has, mostly
    the interval just passed too, an older one where the report came after the joint state (DDS
    does not order the two topics); ControllerState.applied_stamp says which, for the replay. At
    most `keep` reports are kept."""

    def __init__(self, exact: bool, keep: int = 100) -> None:
        self.exact = exact
        self.keep = keep
        self.reports: Dict[int, List[float]] = {}
        self.waived: Optional[int] = None  # the stepped sample whose report is waited for no more

    def add(self, stamp: int, applied: List[float]) -> None:
        self.reports[stamp] = applied
        for old in sorted(self.reports)[: -self.keep]:
            del self.reports[old]

    def ready(self, last_stepped: Optional[int]) -> bool:
        """Whether the next step may be taken: exact, the report of the last stepped sample (or a
        later one) is in; always, otherwise."""
        if not self.exact or last_stepped is None or self.waived == last_stepped:
            return True
        return any(s >= last_stepped for s in self.reports)

    def state_again(self, last_stepped: int) -> bool:
        """The plant published a waiting state again (it does after a second without commands):
        if the step still waits for the report of `last_stepped`, that report was lost (a reader
        that matched after it went out), and the step takes the latest it has rather than never
        coming; True then (only that run's exactness is lost: the node says so)."""
        if self.ready(last_stepped):
            return False
        self.waived = last_stepped
        return True

    def before(self, stamp: int) -> Optional[Tuple[int, List[float]]]:
        """The latest report of a sample before `stamp`: (its stamp, the volts); None if none."""
        earlier = [s for s in self.reports if s < stamp]
        if not earlier:
            return None
        latest = max(earlier)
        return latest, self.reports[latest]

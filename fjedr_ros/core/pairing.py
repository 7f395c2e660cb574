"""Pairing a controller's inputs by stamp, without ROS: each joint state with the reference of the
same instant (lock-step: the plant's clock stamps both), or with the latest reference (real time).

What the controller node did in its callbacks, here so that it is tested without DDS.
"""

from typing import Dict, Generic, List, Optional, Tuple, TypeVar

__all__ = [
    'State',
    'Ref',
    'StampPairer',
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

    def ready(self, last_answered: Optional[int]) -> List[Tuple[int, State, Ref]]:
        """The (stamp, state, reference) pairs that can be answered now, oldest first; what they
        leave behind is trimmed (references older than the last answered stamp)."""
        out: List[Tuple[int, State, Ref]] = []
        for stamp in sorted(self.states):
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

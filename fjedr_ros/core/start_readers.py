"""The readers a plant (or bridge) waits for before its first sample, beyond its own graph.

A start waits until this node's writers have matched every reader its graph lists
(nodes/actuator_node.py), but this node's graph can lack a reader the launcher already saw (on
two machines most of all), and then the first samples go to nobody. So the launcher, which knows
the run's graph, says how many readers each topic has (`start_readers`).

Not enough on its own: a writer can match a reader before that reader has matched the writer,
and a volatile reader gets nothing sent before its own match. Seen in fresh-clone runs: a short
lock-step run (3-4 s, on one host and on two) ended before the metrics node's readers matched,
no index came and the launcher stalled for 60 s, although the plant's writers had matched every
reader counted here (the tests issue, #28). The readers' side is the readers' nodes' to see: they
say so on /fjedr/ready, and the plant waits for those in `start_after` (nodes/readiness.py).
"""

from typing import Dict, Sequence

from .errors import ParameterError

__all__ = ['parse_start_readers']


def parse_start_readers(values: Sequence[str], name: str = 'start_readers') -> Dict[str, int]:
    """{topic: readers} from 'TOPIC=COUNT' items.

    Raises:
        ParameterError: an item is not TOPIC=COUNT with an absolute topic and a count >= 0
            (named, with the parameter).
    """
    readers: Dict[str, int] = {}
    for item in values:
        topic, sep, count = item.rpartition('=')
        if not sep or not topic.startswith('/') or not count.isdigit():
            raise ParameterError(
                name, f'items are TOPIC=COUNT (/fjedr/joint_states=2), not {item!r}'
            )
        readers[topic] = int(count)
    return readers

"""The readers a plant (or bridge) waits for before its first sample, beyond its own graph.

A start waits until this node's writers have matched every reader its graph lists
(nodes/actuator_node.py), but on two machines this node's graph can lack the other machine's
reader when the run starts: the launcher there saw the whole graph, this participant had not yet
heard of the metrics node, started, and that volatile reader matched only after a 4 s lock-step
run had ended (no index, the launcher stalled for 60 s, in a fresh-clone run). So the launcher,
which knows the run's graph, says how many readers each topic has (`start_readers`).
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

"""Whether a ROS domain is free for a run: no node the launcher did not start could act on it.

Leftovers of a killed run (its plant still publishing joint states and /clock, its controller
still commanding) or another person's graph in the same domain spoil a run without a word: our
controller steps on their plant's states, their controller is a stranger to our plant (0 V in 646
of 1,002 samples, exit 0, before this check). So once the run's own nodes are in the graph, and
before the plant starts, the launcher looks at the domain: a node that publishes a topic the run
reads is an intruder, and so is a second node under the name of one of the run's (a leftover of
the same run). A node that only listens (a probe on /clock, RViz on the joint states, a recorder)
cannot change the run and is left alone.
"""

from collections import Counter
from typing import Collection, Dict, List, Mapping, Sequence

from .run_plan import PUBLISHER, SUBSCRIPTION, Endpoint

__all__ = ['INTRUDER_LOOK', 'describe_intruders', 'full_name', 'intruders']

# s the launcher keeps looking once the run's own nodes are all in its graph: a participant
# announces itself every 0.5 s with the shipped Fast DDS profile, so a leftover that was not heard
# with the run's nodes is heard within one more announcement
INTRUDER_LOOK = 0.6


def full_name(namespace: str, name: str) -> str:
    """'/ns/name' as the graph lists a node (namespace '/' or '/ns')."""
    return namespace.rstrip('/') + '/' + name


def intruders(
    endpoints: Sequence[Endpoint],
    publishers: Mapping[str, Sequence[str]],
    own: Collection[str],
) -> Dict[str, List[str]]:
    """{node: what it does that would act on the run}. `endpoints`: the run's (its nodes by name,
    as `/name`); `publishers`: the graph's full node names per topic, one entry per endpoint;
    `own`: every node of the run and its launchers. An intruder publishes a topic the run reads
    and is not the run's, or is a second node under the name of one of the run's. (A leftover
    plant or bridge also reads the run's commands; it publishes the clock and the joint states
    the run reads, so it is found by what it publishes, whether it still sends or not.)"""
    found: Dict[str, List[str]] = {}

    def say(node: str, what: str) -> None:
        said = found.setdefault(node, [])
        if what not in said:
            said.append(what)

    planned = Counter((e.topic, f'/{e.node}') for e in endpoints if e.kind == PUBLISHER)
    read = sorted({e.topic for e in endpoints if e.kind == SUBSCRIPTION})
    for topic in read:
        for node in publishers.get(topic, ()):
            if node not in own:
                say(node, f'publishes {topic}')
    for topic, nodes in publishers.items():
        for node, count in Counter(nodes).items():
            expected = planned.get((topic, node), 0)
            if expected and count > expected:
                say(node, f'{count} nodes of that name publish {topic}')
    return found


def describe_intruders(domain: int, found: Mapping[str, Sequence[str]]) -> str:
    """What the launcher says when it refuses the domain, and what to do."""
    listed = '; '.join(f'{node} ({", ".join(what)})' for node, what in sorted(found.items()))
    return (
        f'ROS domain {domain} already holds nodes this launcher did not start that would act on '
        f'the run: {listed}. A killed run left them, or another graph runs there: stop them, or '
        'give another --domain-id (without one, and without ROS_DOMAIN_ID, fjedr-experiment '
        'picks a free domain)'
    )

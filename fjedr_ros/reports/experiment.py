"""Table 1 and Figures 4-11 from recorded bags (the library of fjedr-report).

Each bag is one run (one controller, one scenario), as fjedr-experiment records them. The
controller comes from its ControllerState messages, the scenario from the disturbance the actuator
reports (none: nominal). Samples are aligned by header stamp; the indexes are recomputed with the
core's accumulator over the window the metrics node used (recorded on /fjedr/indexes).
"""

import struct
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import yaml
from rosbags.highlevel import AnyReader, AnyReaderError

from ..recording.bags import typestore
from ..recording.messages import indexes_from_msg, ns_from_time
from ..recording.provenance import WINDOW_KEY, left_out_line, recorded_window, untrusted_spans
from ..core.metrics import RunHealth, RunHealthAccumulator, indexes_of_samples
from ..recording.topics import ACTUATOR, GROUND_TRUTH, INDEXES, JOINT_STATES, REFERENCE
from .tables import write_table1

Indexes = Dict[str, List[float]]


class ReportError(ValueError):
    """A bag that cannot be reported on: it names the bag and what is missing."""


@dataclass
class RecordedRun:
    bag: Path
    controller: str
    scenario: str
    names: list
    t: np.ndarray
    q_d: np.ndarray
    q: np.ndarray
    e: np.ndarray
    u: np.ndarray
    v: np.ndarray
    estimate: np.ndarray
    saturated: np.ndarray
    u_max: float
    sample_period: float
    window: tuple
    disturbance_time: Optional[float]  # None: no disturbance in the run
    metrics: dict  # the metrics node's last Indexes message, as indexes
    health: RunHealth  # what beside the controller acted on the run, from the actuator's samples
    held_at: np.ndarray  # s, the actuator's samples at which it held 0 V (stale or strangers)

    def indexes(self) -> Indexes:
        """As the metrics node computes them: each sample stands for the time since the previous
        one (the first for none), so samples a rig missed are accounted for the same way."""
        return indexes_of_samples(
            self.t, self.e, self.v, self.saturated, None, self.sample_period, self.window
        )

    def signals(self) -> Dict[str, np.ndarray]:
        return {
            't': self.t,
            'q_d': self.q_d,
            'q': self.q,
            'e': self.e,
            'v': self.v,
            'estimate': self.estimate,
        }


def _by_stamp(messages: List[Any]) -> Dict[int, Any]:
    """{stamp ns: message}, the first of each stamp (a lock-step plant may publish a sample
    twice)."""
    out: Dict[int, Any] = {}
    for msg in messages:
        out.setdefault(ns_from_time(msg.header.stamp), msg)
    return out


def read_run(bag: Union[str, Path]) -> 'RecordedRun':
    bag = Path(bag)
    messages, left_out = _read_messages(bag)
    # the simulator's ground truth; a rig has none, and its error is the measured one
    position_topic = GROUND_TRUTH if GROUND_TRUTH in messages else JOINT_STATES
    missing = [t for t in (position_topic, ACTUATOR, REFERENCE, 'controller') if t not in messages]
    if missing:
        raise ReportError(
            f'{bag} lacks {", ".join(missing)}: record the experiment with fjedr-experiment '
            'or the recorder node'
        )
    truth, act, ref, ctrl = (
        _by_stamp(messages[k]) for k in (position_topic, ACTUATOR, REFERENCE, 'controller')
    )
    stamps = sorted(set(truth) & set(act) & set(ref) & set(ctrl))
    if len(stamps) < 2:
        raise ReportError(f'{bag} has fewer than two complete samples')
    first = act[stamps[0]]
    controller = messages['controller'][0].controller
    arr = lambda store, field: np.array([list(getattr(store[s], field)) for s in stamps])  # noqa: E731
    t = np.array(stamps) * 1e-9
    q_d, q = arr(ref, 'position'), arr(truth, 'position')
    phi = arr(act, 'disturbance')
    disturbed = np.any(phi != 0.0, axis=1)
    indexes = messages.get(INDEXES, [])
    window = _window(bag, indexes)
    metrics = {}
    if indexes:
        metrics = indexes_from_msg(indexes[-1])
    return RecordedRun(
        bag=bag,
        controller=controller,
        scenario='disturbance' if disturbed.any() else 'nominal',
        names=list(first.name),
        t=t,
        q_d=q_d,
        q=q,
        e=q_d - q,
        u=arr(act, 'command'),
        v=arr(act, 'applied'),
        estimate=arr(ctrl, 'estimate'),
        saturated=arr(act, 'saturated').astype(bool),
        u_max=float(first.u_max),
        sample_period=float(np.median(np.diff(t))),
        window=window,
        disturbance_time=float(t[np.argmax(disturbed)]) if disturbed.any() else None,
        metrics=metrics,
        # every sample the actuator published: a stale episode has no controller state to pair
        health=replace(run_health([act[s] for s in sorted(act)]), left_out=tuple(left_out)),
        held_at=np.array(
            [
                s * 1e-9
                for s in sorted(act)
                if act[s].command_stale or getattr(act[s], 'held_for_strangers', False)
            ]
        ),
    )


def _window(bag: Path, indexes: Sequence[Any]) -> Tuple[float, float]:
    """The run's planned window, as its recorder kept it; for a bag from before that, the
    metrics node's last trusted Indexes' (15-30 s when there is none)."""
    try:
        window = recorded_window(_custom_data(bag))
    except (ValueError, TypeError):
        raise ReportError(
            f"{bag}: metadata.yaml's custom_data {WINDOW_KEY} is not [start, end] in s: the bag's "
            'metadata was edited; record the run again'
        ) from None
    if window is not None:
        return window
    return (indexes[-1].window_start, indexes[-1].window_end) if indexes else (15.0, 30.0)


def _custom_data(bag: Path) -> Optional[Dict[str, str]]:
    """The bag's custom_data (metadata.yaml), None when it has none or cannot be read."""
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text(encoding='utf-8'))
        return info['rosbag2_bagfile_information'].get('custom_data')
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return None


def _read_messages(bag: Path) -> Tuple[Dict[str, List[Any]], List[str]]:
    """The messages a report reads, by topic (every controller's state as 'controller'), but
    those its recorder did not trust (recording/provenance.py), and a line per topic of what was
    left out; ReportError for a folder that is not a bag or a bag that cannot be read."""
    if not (bag / 'metadata.yaml').is_file():
        raise ReportError(f'{bag} is not a rosbag2 bag (no metadata.yaml)')
    untrusted = untrusted_spans(_custom_data(bag))
    skipped: Dict[str, int] = {}
    wanted = {ACTUATOR, GROUND_TRUTH, JOINT_STATES, REFERENCE, INDEXES}
    messages: Dict[str, List[Any]] = {}
    try:
        with AnyReader([bag], default_typestore=typestore()) as reader:
            connections = [
                c
                for c in reader.connections
                if c.topic in wanted or c.topic.endswith('_controller/state')
            ]
            for conn, logged, raw in reader.messages(connections=connections):
                spans = untrusted.get(conn.topic, {}).get('spans', ())
                if any(a <= logged <= b for a, b in spans):
                    skipped[conn.topic] = skipped.get(conn.topic, 0) + 1
                    continue
                key = 'controller' if conn.topic.endswith('_controller/state') else conn.topic
                messages.setdefault(key, []).append(reader.deserialize(raw, conn.msgtype))
    except (AnyReaderError, OverflowError, struct.error, ValueError, KeyError, OSError) as exc:
        # a truncated or corrupted file: rosbags raises what it meets in the bytes
        raise ReportError(
            f'{bag} cannot be read ({type(exc).__name__}: {exc}): the bag is truncated or '
            'corrupted; if its recorder was killed, fjedr-bag-recover rebuilds it from its journal'
        ) from None
    left_out = [
        left_out_line(topic, count, untrusted[topic]['causes'])
        for topic, count in sorted(skipped.items())
    ]
    return messages, left_out


def run_health(actuator_states: Sequence[Any]) -> RunHealth:
    """What beside the controller acted on a run, from its actuator's reports in stamp order,
    counted as the metrics node counts it (each sample standing for the time since the previous
    one). A bag recorded before a field existed counts none of it."""
    health = RunHealthAccumulator()
    previous = None
    for msg in actuator_states:
        stamp = ns_from_time(msg.header.stamp)
        interval = 0.0 if previous is None else (stamp - previous) * 1e-9
        previous = stamp
        health.update(
            interval,
            bool(msg.command_stale),
            bool(getattr(msg, 'held_for_strangers', False)),
            int(getattr(msg, 'commands_beyond_limit', 0)),
            int(getattr(msg, 'late_samples', 0)),
            int(getattr(msg, 'missed_samples', 0)),
        )
    return health.health()


def report(
    bags: Sequence[Union[str, Path]], out_dir: Union[str, Path], reference: str = 'dafc'
) -> Tuple[List['RecordedRun'], Dict[str, Dict[str, Indexes]], list]:
    runs = [read_run(b) for b in bags]
    seen: Dict[Tuple[str, str], Path] = {}
    for r in runs:
        key = (r.scenario, r.controller)
        if key in seen:
            raise ReportError(
                f'{r.bag} and {seen[key]} are both {r.controller}/{r.scenario}: '
                'give one bag per run'
            )
        seen[key] = r.bag
    results: Dict[str, Dict[str, Indexes]] = {}
    signals: Dict[str, Dict[str, Dict[str, np.ndarray]]] = {}
    order = {'nominal': 0, 'disturbance': 1}
    from ..core.controllers.plugin import known_kinds

    kinds = known_kinds()
    # the paper's order, whatever the bags' names; controllers as registered, unknown ones last
    runs.sort(
        key=lambda r: (
            order[r.scenario],
            kinds.index(r.controller) if r.controller in kinds else len(kinds),
            r.controller,
        )
    )
    for r in runs:
        results.setdefault(r.scenario, {})[r.controller] = r.indexes()
        signals.setdefault(r.scenario, {})[r.controller] = r.signals()
    out = Path(out_dir)
    degraded = {(r.scenario, r.controller): r.health for r in runs}
    write_table1(out, results, runs[0].names, reference, degraded)
    from .figures import paper_figures

    disturbance_time = next(
        (r.disturbance_time for r in runs if r.disturbance_time is not None), None
    )
    figures = paper_figures(
        signals, out, runs[0].u_max, disturbance_time, joint_names=runs[0].names
    )
    return runs, results, figures

"""The reference a rig run is judged against: the same run replayed, the controller computed anew.

A run through the bridge and the emulated board differs from the lock-step simulator by when
things happened: each sample is taken when the bridge's timer fired (not at k h), each duty takes
effect when the controller's command reached the bridge, a command that came after the next tick
is replaced there by the previous one, a stale command by 0 V. On a busy machine these moves
change the indexes by per cent, so the simulator is no reference for a starved run. The replay
drives a fresh emulated board (the run's parameter files, the same ADC noise seed) through the
board's own protocol at the instants the run's board logged (rig_emulator_truth.jsonl: every
sample reply; rig_emulator_duty.jsonl: every duty frame with the sample it answers), turns its
counts into the bridge's joint state (the calibration, the velocity filter), computes the
controller's command from it, and applies the bridge's rule for that sample as the run's
/fjedr/actuator recorded it (own command, previous command when late, 0 V when held). What is
not replayed is decided by the run, so the comparison checks the loop: a wrong calibration, a
controller that computes something else, a limiter, a sign, a lost sample, all show.

Not modelled: a controller node that froze its adaptation over a hold (adaptation_during_hold);
a run with holds differs there, and its ActuatorState says so.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..core.actuator import Actuator
from ..core.builders import build_controller, build_disturbance, build_trajectory
from ..core.config import BRIDGE_NODE, METRICS_NODE, TRAJECTORY_NODE, ExperimentConfig
from ..core.errors import ParameterError
from ..core.controllers.base import hold_adaptation
from ..core.holds import HoldWatch, freezes_adaptation
from ..core.metrics import indexes_of_samples
from ..core.simulation import effective_window
from ..core.sensing import Measurement, VelocityFilter
from ..core.trajectory import Reference
from . import protocol as proto
from .calibration import Calibration
from .emulator import build_board

TRUTH_FILE = 'rig_emulator_truth.jsonl'
DUTY_FILE = 'rig_emulator_duty.jsonl'


@dataclass
class RigTimeline:
    """When things happened in one rig run, in the board's device seconds, and which command the
    bridge applied for each sample (k)."""

    hello_at: float
    replies: List[Tuple[int, float]]  # every sample reply (k, t) in the order the board sent them
    duty_at: Dict[int, float]  # k -> when the DUTY answering sample k took effect
    received: Set[int]  # samples whose reply the bridge took (it published their joint state)
    # k -> the sample whose command the bridge applied for k: k itself on time; an earlier one when
    # k's came late, or when an earlier late one came first (a Float64 command has no stamp: the
    # bridge applies the first to arrive); None when no command had come yet
    source: Dict[int, Optional[int]] = field(default_factory=dict)
    held: Set[int] = field(default_factory=set)  # the actuator held 0 V (stale, strangers)
    stepped: Set[int] = field(default_factory=set)  # samples the controller stepped on
    # of those, the ones whose command it did not send (its state came late, or its step took
    # longer than step_deadline): the ControllerState says so
    unsent: Set[int] = field(default_factory=set)


def _controller_topic(bag: Path) -> str:
    from rosbags.highlevel import AnyReader

    from ..bags import typestore

    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        topics = [c.topic for c in reader.connections if c.topic.endswith('_controller/state')]
    if len(topics) != 1:
        raise ParameterError(
            str(bag),
            f'has {len(topics)} controller state topics, not one: '
            'the replay needs the command of each sample',
        )
    return topics[0]


def read_timeline(run_dir: Path, bag: Path) -> RigTimeline:
    """The timeline of the run whose logs are in `run_dir` and whose bag is `bag`: the instants
    from the emulator's logs, the choice of command per sample from the bag (the actuator's
    command found among the controller's, bit for bit: timing, never a value, comes from the
    run).

    Raises:
        ParameterError: a log is missing (the run was not through fjedr-rig-emulator), the duty
            log has no seq (an emulator older than the replay), or the bag lacks a topic.
    """
    from ..bags import topic_messages
    from ..messages import ns_from_time
    from ..topics import ACTUATOR, JOINT_STATES

    def lines(name: str) -> List[dict]:
        path = Path(run_dir) / name
        if not path.is_file():
            raise ParameterError(
                str(path),
                'is missing: only a run through fjedr-rig-emulator '
                '(--rig emulator) can be replayed',
            )
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    duties = lines(DUTY_FILE)
    hellos = [e['t'] for e in duties if e['cause'] == 'hello']
    commands = [e for e in duties if e['cause'] == 'command']
    if not hellos or any('seq' not in e for e in commands):
        raise ParameterError(
            str(Path(run_dir) / DUTY_FILE),
            'has no hello, or duty frames '
            'without their seq: the run is not one this replay can follow',
        )
    states = topic_messages(bag, JOINT_STATES)
    stamps = sorted({ns_from_time(m.header.stamp) for m in states})
    if len(stamps) < 2:
        raise ParameterError(str(bag), 'has fewer than two joint states: nothing to replay')
    period_ns = min(b - a for a, b in zip(stamps, stamps[1:]))

    def k_of(msg) -> int:
        return round(ns_from_time(msg.header.stamp) / period_ns)

    controller_states = topic_messages(bag, _controller_topic(bag))
    computed = {k_of(m): tuple(m.command) for m in controller_states}
    sent = {k_of(m): m.command_sent for m in controller_states}
    received = {k_of(m) for m in states}
    source: Dict[int, Optional[int]] = {}
    held = set()
    for m in topic_messages(bag, ACTUATOR):
        k = k_of(m)
        if m.command_stale or m.held_for_strangers:
            held.add(k)
            continue
        applied = tuple(m.command)
        source[k] = next((j for j in range(k, k - 50, -1) if computed.get(j) == applied), None)
        if source[k] is None and any(c != 0.0 for c in applied):
            raise ParameterError(
                str(bag),
                f'sample {k} applied a command no controller state of '
                'the 50 samples before computed: not a run of this controller',
            )
    return RigTimeline(
        hello_at=hellos[-1],
        replies=[(e['seq'], e['t']) for e in lines(TRUTH_FILE)],
        duty_at={
            e['seq']: e['t'] for e in commands
        },  # a seq's last duty frame is the one in force
        received=received,
        source=source,
        held=held,
        stepped=set(computed),
        unsent={k for k, was_sent in sent.items() if not was_sent},
    )


@dataclass(frozen=True)
class Replayed:
    """The replayed run at the samples the bridge received: what the bridge would have measured,
    the true angle and the applied voltage."""

    k: np.ndarray  # (m,)
    t: np.ndarray  # (m,) k h
    q_measured: np.ndarray  # (m, n)
    q_true: np.ndarray  # (m, n)
    v: np.ndarray  # (m, n)
    e: np.ndarray  # (m, n) q_d - q_measured, the error the rig's metrics use

    def indexes(
        self, u_max: float, h: float, window: Tuple[float, float]
    ) -> Dict[str, List[float]]:
        """As the rig's metrics node computes them over the samples the bridge got."""
        return indexes_of_samples(self.t, self.e, self.v, None, u_max, h, window)


def replay(
    timeline: RigTimeline,
    param_files: Sequence[Path],
    controller_kind: str,
    seed: Optional[int] = None,
) -> Tuple[Replayed, Dict[str, List[float]]]:
    """The run replayed from `param_files` (the run's own: the launcher's override file last) and
    its indexes over the metrics window."""
    config = ExperimentConfig.from_files([str(p) for p in param_files])
    bridge = config.nodes[BRIDGE_NODE]
    board = build_board([str(p) for p in param_files], seed=seed)
    n, h, step = board.n, float(bridge['sample_period']), board.step
    calibration = Calibration.from_parameters(bridge)
    velocity = VelocityFilter(bridge['sensor.velocity_cutoff'])
    actuator = Actuator(bridge['u_max'], build_disturbance(bridge))
    trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
    controller_p = config.controller_params(controller_kind)
    controller = build_controller(controller_kind, controller_p, trajectory=None)  # as the node
    controller.reset()
    freezes = freezes_adaptation(controller_p)
    holds = HoldWatch(controller_p['arrival_limit'], controller_p['hold_recovery'])
    h_ns = round(h * 1e9)
    full_scale = board.model.duty_full_scale
    reader = proto.FrameReader(proto.device_frames(n))

    def at(t: float) -> float:
        # a logged instant is a point of the board's step grid, rounded to 1 us: half a step on
        # lands on that point again, never a step short or beyond
        return t + 0.5 * step

    board.receive(
        proto.hello(max(1, round(bridge['device_watchdog'] * 1000))), at(timeline.hello_at)
    )
    # a sample's request before its duty; a late duty (sent at the next tick) before that tick's
    # request
    events = sorted(
        [(t, k, 0) for k, t in timeline.replies] + [(t, k, 1) for k, t in timeline.duty_at.items()]
    )
    answered: Set[int] = set()
    commands: Dict[int, np.ndarray] = {}
    last_k: Optional[int] = None  # the bridge's last sample
    last_step: Optional[int] = None  # the controller's
    rows: Dict[int, Tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    q_true_at: Dict[int, np.ndarray] = {}
    for t, k, kind in events:
        if kind == 0:
            frames = reader.feed(
                board.receive(proto.encode(proto.SAMPLE_REQUEST, k & 0xFFFF), at(t))
            )
            if k in answered or k not in timeline.received:
                continue  # a repeated reply, or one the bridge did not take: noise drawn, no state
            answered.add(k)
            q_true_at[k] = board.plant.split(board.x)[0].copy()  # at the reply, as the truth log
            s = proto.parse_sample(next(f for f in frames if f.kind == proto.SAMPLE), n)
            theta_m, q = calibration.positions(s.motor_counts, s.joint_counts)
            # the bridge's joint state: its velocity filter runs over every sample it took
            dt = h * (k - last_k) if last_k is not None else 0.0
            last_k = k
            qdot = velocity.update(np.concatenate([q, theta_m]), dt, np.zeros(2 * n))[:n]
            q_d, qd_d, qdd_d = (a[0] for a in trajectory.sample(np.array([k * h])))
            rows[k] = (q, q_d - q, np.zeros(n))
            if k not in timeline.stepped:
                continue  # the controller never had this state
            # the controller node's step: dt from its own last step; over a held interval (the
            # actuator's report comes a sample behind) it does not adapt
            step_dt = h * (k - last_step) if last_step is not None else 0.0
            last_step = k
            if freezes and step_dt:
                holds.actuator_report((k - 1) * h_ns, (k - 1) in timeline.held)
                if holds.interval_held(k * h_ns, round(step_dt * 1e9)):
                    hold_adaptation(controller)
            zeros = np.zeros(n)
            commands[k] = controller.step(
                k * h, step_dt, Reference(q_d, qd_d, qdd_d), Measurement(q, qdot, zeros, zeros)
            )
            holds.command_sent(k not in timeline.unsent)
        else:
            j = timeline.source.get(k)
            if k in timeline.held:
                v = np.zeros(n)
            else:  # the command the bridge applied for k, as this controller computed it
                v = actuator(k * h, commands[j] if j is not None else np.zeros(n))
            duty = calibration.duty(v, full_scale)
            board.receive(proto.duty(k & 0xFFFF, duty), at(t))
            if k in rows:
                q, e, _ = rows[k]
                rows[k] = (q, e, calibration.volts(duty, full_scale))
    ks = np.array(sorted(rows))
    result = Replayed(
        k=ks,
        t=ks * h,
        q_measured=np.array([rows[k][0] for k in ks]),
        q_true=np.array([q_true_at[k] for k in ks]),
        v=np.array([rows[k][2] for k in ks]),
        e=np.array([rows[k][1] for k in ks]),
    )
    m = config.nodes[METRICS_NODE]
    duration = float(ks[-1] * h)
    window = effective_window((m['window_start'], m['window_end']), duration)
    return result, result.indexes(bridge['u_max'], h, window)

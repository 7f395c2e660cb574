"""A rig run replayed (the reference it is judged against; ../replay.py says why and how).

Beside the choices per sample that ../replay.py reads from the bag, a run through the emulated
board has its own instants: each sample is taken when the bridge's timer fired (not at k h), each
duty takes effect when the controller's command reached the bridge. The replay drives a fresh
emulated board (the run's parameter files, so the same ADC noise seed) through the board's own
protocol at the instants the run's board logged (rig_emulator_truth.jsonl: every sample reply;
rig_emulator_duty.jsonl: every duty frame with the sample it answers), turns its counts into the
bridge's joint state (the calibration, the velocity filter) and drives the controller and the
bridge's limiter with it. A calibration that is off is the same in the run and its replay: the
emulator's true angle catches it (test_bridge.py).
"""

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..recording.packages import ament_share
from ..core.actuator import Actuator
from ..core.builders import build_disturbance
from ..core.config import BRIDGE_NODE, METRICS_NODE, ExperimentConfig
from ..core.errors import ParameterError
from ..core.metrics import indexes_of_samples
from ..core.sensing import VelocityFilter
from ..core.simulation import effective_window
from ..studies.replay import CommandChoices, ControllerReplay, read_choices
from . import protocol as proto
from .calibration import Calibration
from .emulator import build_board

TRUTH_FILE = 'rig_emulator_truth.jsonl'
DUTY_FILE = 'rig_emulator_duty.jsonl'


@dataclass
class RigTimeline:
    """When things happened in one rig run, in the board's device seconds, and what the run
    decided per sample (k)."""

    hello_at: float
    replies: List[Tuple[int, float]]  # every sample reply (k, t) in the order the board sent them
    duty_at: Dict[int, float]  # k -> when the DUTY answering sample k took effect
    choices: CommandChoices


def read_timeline(run_dir: Path, bag: Path, h: float) -> RigTimeline:
    """The timeline of the run whose logs are in `run_dir` and whose bag is `bag` (sample period
    h): the instants from the emulator's logs, the choices from the bag (replay.py).

    Raises:
        ParameterError: a log is missing (the run was not through fjedr-rig-emulator), the duty
            log has no seq (an emulator older than the replay), or the bag lacks a topic.
    """
    from ..recording.topics import JOINT_STATES

    def lines(name: str) -> List[dict]:
        path = Path(run_dir) / name
        if not path.is_file():
            raise ParameterError(
                str(path),
                'is missing: only a run through fjedr-rig-emulator (--rig emulator) can be '
                'replayed',
            )
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    duties = lines(DUTY_FILE)
    hellos = [e['t'] for e in duties if e['cause'] == 'hello']
    commands = [e for e in duties if e['cause'] == 'command']
    if not hellos or any('seq' not in e for e in commands):
        raise ParameterError(
            str(Path(run_dir) / DUTY_FILE),
            'has no hello, or duty frames without their seq: the run is not one this replay '
            'can follow',
        )
    return RigTimeline(
        hello_at=hellos[-1],
        replies=[(e['seq'], e['t']) for e in lines(TRUTH_FILE)],
        # a seq's last duty frame is the one in force
        duty_at={e['seq']: e['t'] for e in commands},
        choices=read_choices(bag, h, JOINT_STATES),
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


def _on_the_grid(t: float, step: float) -> float:
    """A logged instant (a point of the board's step grid, rounded to 1 us) as the board has it:
    half a step on lands on that point again, never a step short or beyond."""
    return t + 0.5 * step


def _events(timeline: RigTimeline) -> List[Tuple[float, int, int]]:
    """(time, sample, 0 for its request or 1 for its duty) in the order the board had them: a
    sample's request before its duty; a late duty (sent at the next tick) before that tick's
    request."""
    return sorted(
        [(t, k, 0) for k, t in timeline.replies] + [(t, k, 1) for k, t in timeline.duty_at.items()]
    )


def _replayed(rows: Dict[int, Dict[str, np.ndarray]], h: float) -> 'Replayed':
    """The replayed samples in their order."""
    ks = np.array(sorted(rows))
    return Replayed(
        k=ks,
        t=ks * h,
        q_measured=np.array([rows[k]['q'] for k in ks]),
        q_true=np.array([rows[k]['q_true'] for k in ks]),
        v=np.array([rows[k]['v'] for k in ks]),
        e=np.array([rows[k]['e'] for k in ks]),
    )


def replay(
    run_dir: Path, bag: Path, param_files: Sequence[Path], controller_kind: str
) -> Tuple[Replayed, Dict[str, List[float]]]:
    """The rig run whose logs are in `run_dir` and bag is `bag`, replayed from `param_files` (the
    run's own: the launcher's override file last), and its indexes over the metrics window."""
    config = ExperimentConfig.from_files([str(p) for p in param_files], package_share=ament_share)
    bridge = config.nodes[BRIDGE_NODE]
    h = float(bridge['sample_period'])
    timeline = read_timeline(run_dir, bag, h)
    board = build_board([str(p) for p in param_files])
    n, step = board.n, board.step
    calibration = Calibration.from_parameters(bridge)
    velocity = VelocityFilter(bridge['sensor.velocity_cutoff'])
    actuator = Actuator(bridge['u_max'], build_disturbance(bridge))
    controller = ControllerReplay(config, controller_kind, timeline.choices, h)
    received = timeline.choices.received
    full_scale = board.model.duty_full_scale
    reader = proto.FrameReader(proto.device_frames(n))

    def at(t: float) -> float:
        return _on_the_grid(t, step)

    board.receive(
        proto.hello(max(1, round(bridge['device_watchdog'] * 1000))), at(timeline.hello_at)
    )
    events = _events(timeline)
    last_k: Optional[int] = None  # the bridge's last sample
    rows: Dict[int, Dict[str, np.ndarray]] = {}  # k -> q measured, q true, e, v
    for t, k, kind in events:
        if kind == 0:
            frames = reader.feed(
                board.receive(proto.encode(proto.SAMPLE_REQUEST, k & 0xFFFF), at(t))
            )
            if k in rows or k not in received:
                continue  # a repeated reply, or one the bridge did not take: noise drawn, no state
            q_true = board.plant.split(board.x)[0].copy()  # at the reply, as the truth log
            s = proto.parse_sample(next(f for f in frames if f.kind == proto.SAMPLE), n)
            theta_m, q = calibration.positions(s.motor_counts, s.joint_counts)
            # the bridge's joint state: its velocity filter runs over every sample it took
            dt = h * (k - last_k) if last_k is not None else 0.0
            last_k = k
            qdot = velocity.update(np.concatenate([q, theta_m]), dt, np.zeros(2 * n))[:n]
            e = controller.reference(k).q - q
            rows[k] = {'q': q, 'q_true': q_true, 'e': e, 'v': np.zeros(n)}
            controller.step(k, q, qdot)
        else:
            u = controller.applied(k, n)
            v = np.zeros(n) if u is None else actuator(k * h, u)
            duty = calibration.duty(v, full_scale)
            board.receive(proto.duty(k & 0xFFFF, duty), at(t))
            controller.record_applied(k, calibration.volts(duty, full_scale))
            if k in rows:
                rows[k]['v'] = controller.volts[k]
    result = _replayed(rows, h)
    m = config.nodes[METRICS_NODE]
    duration = float(result.k[-1] * h)
    window = effective_window((m['window_start'], m['window_end']), duration)
    return result, result.indexes(bridge['u_max'], h, window)

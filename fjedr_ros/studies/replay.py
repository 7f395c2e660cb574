"""A real-time run replayed: the reference a real-time run is judged against, on any machine.

A real-time run differs from the lock-step simulator by when things happened: a command that
came after the next tick is replaced there by the latest one the actuator had, a stale command by
0 V, a state the controller got late is stepped on but its command not sent, and the controller
then freezes its adaptation. On a busy machine these change the indexes by per cent, so the
lock-step simulator is no reference for such a run. The replay takes from the run's bag only
*which* sample's command the actuator applied for each sample (its ActuatorState's command found,
bit for bit, among the controller's ControllerState commands), whether it held 0 V, which states
the controller stepped on, which of their commands it sent and before which steps it did not
adapt (ControllerState.adaptation_held: the node judges that from the actuator reports it had
heard of by then, which is the machine's timing, not the core's); every value (the plant's state,
the measurement, the controller's command, the voltage) it computes anew in the core. A run
equals its replay to rounding; a controller node that computes other than the core, a limiter,
a disturbance, a sign or a sample applied to the wrong sample does not.

`replay_simulation` replays a run of plant_simulator (the zero-order hold from tick to tick);
rig/replay.py a run through the emulated board (its own instants, its ADC).
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from ..recording.packages import ament_share
from ..core.builders import (
    build_controller,
    build_plant,
    build_sensor,
    build_trajectory,
    initial_state,
)
from ..core.config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from ..core.controllers.base import hold_adaptation
from ..core.errors import ParameterError
from ..core.sensing import Measurement
from ..core.trajectory import Reference

SEARCH_BACK = 50  # samples: how far before a sample its applied command is looked for


@dataclass
class CommandChoices:
    """What the run decided per sample k, read from its bag."""

    received: Set[int]  # samples whose joint state the plant (or bridge) published
    stepped: Set[int]  # samples the controller stepped on, whether it sent the command or not
    # of those, the ones before whose step the controller did not adapt (core/holds.py)
    adaptation_held: Set[int] = field(default_factory=set)
    # k -> the sample whose command the actuator applied for k: k itself on time, an earlier one
    # when k's came late; None when none had come yet
    source: Dict[int, Optional[int]] = field(default_factory=dict)
    held: Set[int] = field(default_factory=set)  # the actuator held 0 V (stale, strangers)
    # k -> the sample whose applied voltage the step on k was given (a controller that reads it)
    applied_from: Dict[int, int] = field(default_factory=dict)


def _controller_topic(bag: Path) -> str:
    from rosbags.highlevel import AnyReader

    from ..recording.bags import typestore

    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        topics = {c.topic for c in reader.connections if c.topic.endswith('_controller/state')}
    if len(topics) != 1:
        raise ParameterError(
            str(bag),
            f'has {len(topics)} controller state topics, not one: the replay needs the command '
            'of each sample',
        )
    return topics.pop()


def read_choices(bag: Path, h: float, joint_states: str) -> CommandChoices:
    """The choices of the run recorded in `bag` (sample period h; `joint_states`: the topic the
    controller steps on).

    Raises:
        ParameterError: the bag lacks a topic, or an applied command is no controller's.
    """
    from ..recording.bags import topic_messages
    from ..recording.messages import ns_from_time
    from ..recording.topics import ACTUATOR

    h_ns = round(h * 1e9)

    def k_of(msg) -> int:
        return round(ns_from_time(msg.header.stamp) / h_ns)

    states = topic_messages(bag, joint_states)
    if not states:
        raise ParameterError(str(bag), f'has no {joint_states}: nothing to replay')
    controller_states = topic_messages(bag, _controller_topic(bag))
    # an applied command is looked for among the sent ones (one not sent never reached it)
    sent = {k_of(m): tuple(m.command) for m in controller_states if m.command_sent}
    choices = CommandChoices(
        received={k_of(m) for m in states},
        stepped={k_of(m) for m in controller_states},
        adaptation_held={k_of(m) for m in controller_states if m.adaptation_held},
        applied_from={
            k_of(m): round(ns_from_time(m.applied_stamp) / h_ns)
            for m in controller_states
            if m.applied_given
        },
    )
    for m in topic_messages(bag, ACTUATOR):
        k = k_of(m)
        if m.command_stale or m.held_for_strangers:
            choices.held.add(k)
            continue
        applied = tuple(m.command)
        window = range(k, k - SEARCH_BACK, -1)
        choices.source[k] = next((j for j in window if sent.get(j) == applied), None)
        if choices.source[k] is None and any(c != 0.0 for c in applied):
            raise ParameterError(
                str(bag),
                f'sample {k} applied a command that no controller sent in the {SEARCH_BACK} '
                'samples before: not a run of this controller, or not recorded whole',
            )
    return choices


def on_time_over(choices: CommandChoices, samples: range) -> CommandChoices:
    """`choices` with `samples` decided as by a loop that nothing disturbed: every state stepped
    on, its own command applied at its own sample, no hold, no freeze of the adaptation and, for a
    controller that reads the reports, each step given the report of the sample before. Replayed,
    it is the run as it would have gone without what happened over `samples` (a pause, say), the
    machine's timing everywhere else kept: what that event cost, judged on the run's own machine.
    """
    inside = set(samples)
    source = {k: j for k, j in choices.source.items() if k not in inside}
    source.update({k: k for k in inside})
    applied_from = {k: j for k, j in choices.applied_from.items() if k not in inside}
    if choices.applied_from:
        applied_from.update({k: k - 1 for k in inside if k > 0})
    return CommandChoices(
        received=choices.received | inside,
        stepped=choices.stepped | inside,
        adaptation_held=choices.adaptation_held - inside,
        source=source,
        held=choices.held - inside,
        applied_from=applied_from,
    )


class ControllerReplay:
    """The controller node of a run, replayed: the same steps (dt from its own last step), the
    same freezes of its adaptation, and the command the actuator applied for each sample."""

    def __init__(
        self, config: ExperimentConfig, kind: str, choices: CommandChoices, h: float
    ) -> None:
        p = config.controller_params(kind)
        self.controller = build_controller(kind, p, trajectory=None)  # as the node builds it
        self.controller.reset()
        self.trajectory = build_trajectory(config.nodes[TRAJECTORY_NODE])
        self.choices, self.h = choices, h
        self.commands: Dict[int, np.ndarray] = {}
        self.volts: Dict[int, np.ndarray] = {}  # k -> the voltage applied for k, as replayed
        self.last_step: Optional[int] = None

    def reference(self, k: int) -> Reference:
        q_d, qd_d, qdd_d = (a[0] for a in self.trajectory.sample(np.array([k * self.h])))
        return Reference(q_d, qd_d, qdd_d)

    def step(self, k: int, q: np.ndarray, qdot: np.ndarray) -> None:
        """The controller's step on sample k's joint state, if it stepped on it in the run."""
        if k not in self.choices.stepped:
            return
        dt = self.h * (k - self.last_step) if self.last_step is not None else 0.0
        self.last_step = k
        if k in self.choices.adaptation_held:
            hold_adaptation(self.controller)
        zeros = np.zeros(len(q))
        j = self.choices.applied_from.get(k)
        if j is not None and j not in self.volts:
            raise ParameterError(
                'applied_stamp',
                f'of the step on sample {k} names sample {j}, whose voltage the replay has not '
                'computed: not a run of this controller, or not recorded whole',
            )
        applied = None if j is None else self.volts[j]
        self.commands[k] = self.controller.step(
            k * self.h, dt, self.reference(k), Measurement(q, qdot, zeros, zeros, applied)
        )

    def record_applied(self, k: int, volts: np.ndarray) -> None:
        """The voltage the replayed actuator applied for sample k (a later step may be given it,
        as the run's was: CommandChoices.applied_from)."""
        self.volts[k] = np.array(volts, dtype=float)

    def applied(self, k: int, n: int) -> Optional[np.ndarray]:
        """The command the actuator applied for sample k, as this replay computed it; None when
        it held 0 V."""
        if k in self.choices.held:
            return None
        j = self.choices.source.get(k)
        return self.commands[j] if j is not None else np.zeros(n)


def replay_simulation(
    bag: Path,
    param_files: Sequence[Path],
    kind: str,
    samples: int,
    on_time: range = range(0),
) -> Tuple[np.ndarray, np.ndarray]:
    """A real-time run of plant_simulator replayed over `samples` samples from `param_files` (the
    run's own, the launcher's override file last): (k, the true q at each k), to compare with the
    run's /fjedr/ground_truth/joint_states; with the samples `on_time` as if nothing had
    disturbed them (`on_time_over`).

    As the node: each sample's measurement from the plant's sensor (one draw a sample), the
    voltage taken at the tick and held to the next one, exactly 0 V while held."""
    from ..recording.topics import JOINT_STATES

    config = ExperimentConfig.from_files([str(p) for p in param_files], package_share=ament_share)
    p = config.nodes[PLANT_NODE]
    h = float(p['sample_period'])
    plant, sensor = build_plant(p), build_sensor(p)
    x = initial_state(plant, p)
    sensor.reset()
    choices = on_time_over(read_choices(bag, h, JOINT_STATES), on_time)
    replayed = ControllerReplay(config, kind, choices, h)
    q_true: List[np.ndarray] = []
    for k in range(samples):
        m = sensor.measure(x, h if k else 0.0)
        q_true.append(plant.split(x)[0].copy())
        replayed.step(k, np.asarray(m.q), np.asarray(m.qdot))
        u = replayed.applied(k, plant.n)
        t = k * h
        replayed.record_applied(k, np.zeros(plant.n) if u is None else plant.actuate(t, u))
        x = plant.advance_at_zero_volts(t, x, h) if u is None else plant.advance(t, x, u, h)
    return np.arange(samples), np.array(q_true)


def difference_from_replay(
    bag: Path, param_files: Sequence[Path], kind: str, samples: int
) -> float:
    """max |q - q_replayed| (rad) over every joint and every one of `samples` samples of a
    real-time run of plant_simulator: its recorded ground truth (the recorder's readers are
    reliable, so every sample the plant published, also those the controller's best-effort reader
    missed) against `replay_simulation`.

    Raises:
        ParameterError: the bag's ground truth is not exactly the samples 0 .. samples-1.
    """
    from ..recording.bags import topic_messages
    from ..recording.messages import ns_from_time
    from ..recording.topics import GROUND_TRUTH

    k, q = replay_simulation(bag, param_files, kind, samples)
    h = float(
        ExperimentConfig.from_files(
            [str(p) for p in param_files], package_share=ament_share
        ).nodes[PLANT_NODE]['sample_period']
    )
    h_ns = round(h * 1e9)
    truth = {ns_from_time(m.header.stamp): m.position for m in topic_messages(bag, GROUND_TRUTH)}
    expected = [int(i) * h_ns for i in k]
    if sorted(truth) != expected:
        missing = sorted(set(expected) - set(truth))[:5]
        extra = sorted(set(truth) - set(expected))[:5]
        raise ParameterError(
            str(bag),
            f'its {GROUND_TRUTH} holds {len(truth)} samples, not the {samples} replayed '
            f'(missing stamps {missing}, others {extra}, ns): not the whole run',
        )
    recorded = np.array([truth[s] for s in expected])
    return float(np.max(np.abs(recorded - q)))

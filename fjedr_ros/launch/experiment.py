"""Every run of an experiment in turn: start its nodes, wait for the graph, run, stop them."""

import os
import random
import shutil
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Set, Tuple

from ..core.config import RECORDER_NODE
from ..core.errors import ParameterError
from ..core.metrics import RunHealth
from ..recording.journal import JOURNAL
from ..recording.messages import health_from_msg, indexes_from_msg
from ..studies.paper import Indexes, dds_profile, default_params
from ..recording.topics import INDEXES
from ..reports.experiment import ReportError, read_run
from ..reports.tables import Degraded
from .domain_check import describe_intruders
from .plan import ExperimentOptions, plan_experiment
from .run_plan import STAND_IN_BOARDS, RunPlan
from .processes import (
    GRACE_SIGINT,
    LaunchError,
    check_alive,
    raise_if_stopped,
    start_process,
    stop_processes,
)
from .supervisor import MATCH_TIMEOUT, Progress, Supervisor

# On two machines a message lost on the link is sent again at the writer's next heartbeat (3 s
# in Fast DDS), so a stopping node waits longer for its readers' acknowledgements (unless
# FJEDR_DELIVERY_TIMEOUT says otherwise), the launcher gives it that long after SIGINT, and the
# recorder waits for the other side's nodes to have gone.
TWO_MACHINE_DELIVERY = 15.0
DELIVERY_WAIT = TWO_MACHINE_DELIVERY + 10.0


@dataclass
class ExperimentOutcome:
    results: Dict[str, Dict[str, Indexes]]  # {scenario: {controller: indexes}}
    domain_id: int
    timing: str
    bags: List[Path]
    runs: List[Dict[str, Any]]  # per run: wall and CPU seconds, stale-command episodes
    joint_names: List[str]
    degraded: Degraded  # {(scenario, controller): what beside the controller acted on it}


def choose_domain(
    requested: Optional[int], environment: Mapping[str, str], side: str = 'all'
) -> int:
    """The requested domain, else the caller's ROS_DOMAIN_ID (a test run's), else a random one
    (on one machine only: the two machines of a run must be told the same).

    Raises:
        ParameterError: a side of a two-machine run without a domain.
    """
    if requested is not None:
        return requested
    env_domain = environment.get('ROS_DOMAIN_ID', '').strip()
    if env_domain.isdigit():
        return int(env_domain)
    if side != 'all':
        raise ParameterError(
            '--domain-id',
            f'must be given with --side {side} (or ROS_DOMAIN_ID set): both machines of the run '
            'use the same domain',
        )
    return random.randint(1, 101)


def discovery_environment(side: str, peers: Sequence[str]) -> Dict[str, str]:
    """How this launcher's nodes find the others. One machine: localhost only, no static peers.
    Two machines: the named peers (and localhost), or without peers multicast on the subnet."""
    if side == 'all' or peers:
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': ';'.join(peers)}
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': ''}


# the environment variables Fast DDS reads a profile from (2.x, and its later name)
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def dds_environment(environ: Mapping[str, str]) -> Dict[str, str]:
    """The shipped Fast DDS profile for the nodes, unless `environ` names a profile already (the
    user's own is kept whole: it may set more than the two timings ours does)."""
    if any(environ.get(name) for name in PROFILE_VARIABLES):
        return {}
    return {PROFILE_VARIABLES[0]: str(dds_profile())}


def show_progress(run: RunPlan, t: float, wall: float) -> None:
    """One line per run on standard error: the plant's time and how fast it goes."""
    rate = t / wall if wall > 0 else 0.0
    line = f'{run.label}: t = {t:6.2f} / {run.duration:g} s ({rate:6.3g}x real time)'
    done = t >= run.duration - 1e-9
    if sys.stderr.isatty():
        sys.stderr.write('\r' + line + ('\n' if done else ''))
    elif done or int(wall) % 10 == 0:
        sys.stderr.write(line + '\n')
    sys.stderr.flush()


def _start_emulator(run: RunPlan, env: Mapping[str, str]) -> None:
    """The board of a run (the device emulator or the firmware on simavr), fresh, with the plant
    at rest; waits for its port."""
    import time

    name = STAND_IN_BOARDS[run.rig]
    process = start_process(name, run.emulator_command(), run.run_dir / f'{name}.log', env)
    run.processes.append(process)
    deadline = time.monotonic() + MATCH_TIMEOUT
    while not os.path.islink(str(run.rig_port)):
        check_alive(run.processes, run.label)
        if time.monotonic() > deadline:
            raise LaunchError(
                f'the {name} did not open {run.rig_port}; its log ({process.log_path}):\n'
                f'{process.log_tail()}'
            )
        time.sleep(0.05)
        raise_if_stopped()


def start_nodes(run: RunPlan, env: Mapping[str, str]) -> None:
    """This side's nodes of the run (every node on one machine)."""
    if run.runs_emulator:
        _start_emulator(run, env)
    nodes = run.node_commands()
    if run.container:
        # one process: the recorder first, so that it is the last to stop (common.run_nodes)
        cmd = run.command('container', [n.node for n in nodes], nodes)
        run.processes.append(start_process('container', cmd, run.run_dir / 'container.log', env))
    else:
        for n in nodes:
            run.processes.append(
                start_process(
                    n.node, run.command(n.module, [], [n]), run.run_dir / f'{n.node}.log', env
                )
            )


def make_bag_folders(plans: Sequence[RunPlan]) -> None:
    """The folders the runs recorded here write their bags in."""
    for run in plans:
        if run.bag is not None and run.records_here:
            run.bag.parent.mkdir(parents=True, exist_ok=True)


def run_summaries(plans: Sequence[RunPlan], degraded: Degraded) -> List[Dict[str, Any]]:
    """Each run's times and health, as --json gives them."""
    return [
        {
            'scenario': run.scenario,
            'controller': run.controller,
            'wall_seconds': run.wall_seconds,
            'cpu_seconds': run.cpu_seconds,
            'stale_command_episodes': degraded.get(key, RunHealth()).stale_episodes,
            'stale_command_seconds': degraded.get(key, RunHealth()).stale_seconds,
            'samples': degraded.get(key, RunHealth()).samples,
            'late_samples': degraded.get(key, RunHealth()).late_samples,
            'missed_samples': degraded.get(key, RunHealth()).missed_samples,
            'degraded': degraded.get(key, RunHealth()).reasons(),
        }
        for run in plans
        for key in [(run.scenario, run.controller)]
    ]


def _node_environment(
    options: ExperimentOptions, domain: int, discovery: Mapping[str, str]
) -> Tuple[Dict[str, str], float]:
    """The nodes' environment (their domain, discovery and DDS profile) and how long a node is
    given to stop after SIGINT: on two machines longer, as it waits for its readers there."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), **discovery, **dds_environment(os.environ)}
    if options.side == 'all':
        return env, GRACE_SIGINT
    env.setdefault('FJEDR_DELIVERY_TIMEOUT', f'{TWO_MACHINE_DELIVERY:g}')
    return env, GRACE_SIGINT + TWO_MACHINE_DELIVERY


class DomainTaken(LaunchError):
    """The run's domain holds nodes this launcher did not start that would act on the run."""


DOMAIN_TRIES = 5  # domains the launcher tries, when it chooses, before it gives up


def domain_given(requested: Optional[int], environment: Mapping[str, str]) -> bool:
    """Whether the domain is the caller's (--domain-id, or ROS_DOMAIN_ID), not the launcher's
    choice: a domain the caller gave is refused when it is not free, never swapped."""
    return requested is not None or environment.get('ROS_DOMAIN_ID', '').strip().isdigit()


def run_experiments(
    options: ExperimentOptions, out_dir: Path, progress: Optional[Progress] = show_progress
) -> ExperimentOutcome:
    """Every (scenario, controller) run of `options` in turn, bags and logs under `out_dir`, in a
    domain no other node would act on (domain_check.py): the caller's, refused when it is not
    free, or one the launcher chose, another if that one is taken.

    Raises:
        ParameterError: a parameter or option is invalid (before any node starts).
        LaunchError: a node died, the graph did not connect or stalled, or the domain is taken.
    """
    plans = plan_experiment(options, Path(out_dir), default_params())
    given = domain_given(options.domain_id, os.environ)
    domain = choose_domain(options.domain_id, os.environ, options.side)
    tried: List[int] = []
    while True:
        try:
            return _run_in_domain(options, plans, domain, progress)
        except DomainTaken as exc:
            tried.append(domain)
            first = plans[0]
            if first.bag is not None and first.records_here and first.bag.exists():
                shutil.rmtree(first.bag)  # begun by the recorder; the plant never started
            if given or len(tried) >= DOMAIN_TRIES:
                also = f' (domains tried: {", ".join(map(str, tried))})' if len(tried) > 1 else ''
                raise DomainTaken(f'{exc}{also}') from None
            domain = random.choice([d for d in range(1, 102) if d not in tried])


def check_bag_closed(run: RunPlan) -> None:
    """A run recorded here left a closed bag (its metadata.yaml), or LaunchError says which
    process did not, how it ended and where the messages are (the recorder's journal): a run
    whose bag is not readable is not a result, whatever its indexes said."""
    if not run.records_here or run.bag is None or (run.bag / 'metadata.yaml').is_file():
        return
    ended = [p for p in run.processes if p.process.returncode not in (0, None)]
    said = ''.join(
        f'\nnode {p.name} exited with status {p.process.returncode}; the end of its log '
        f'({p.log_path}):\n{p.log_tail()}'
        for p in ended
    )
    raise LaunchError(
        f'{run.label}: the recorder did not close its bag {run.bag}: its messages are in '
        f'{run.bag / JOURNAL}; run fjedr-bag-recover {run.bag}{said}'
    )


def run_result(run: RunPlan, msg: Any, left_out: Sequence[str]) -> Tuple[Indexes, RunHealth]:
    """A run's Table 1 and health: the metrics node's last Indexes; when a stranger was on
    /fjedr/indexes (`left_out`), what its node sent then cannot be told from the stranger's, so
    Table 1 and the health are computed from the run's bag, over its trusted samples, as
    fjedr-report computes them, and the run is marked.

    Raises:
        LaunchError: indexes left out and no bag on this machine to compute them from.
    """
    if not left_out:
        return indexes_from_msg(msg), health_from_msg(msg)
    if not run.records_here or run.bag is None:
        raise LaunchError(
            f'{run.label}: {left_out[0]}; no bag is recorded on this machine to compute its '
            'Table 1 from: run it again without the stranger'
        )
    try:
        recorded = read_run(run.bag)
    except ReportError as exc:
        raise LaunchError(f'{run.label}: {left_out[0]}; and {exc}') from None
    others = [line for line in recorded.health.left_out if f' on {INDEXES} ' not in line]
    return recorded.indexes(), replace(recorded.health, left_out=(*left_out, *others))


def _run_in_domain(
    options: ExperimentOptions,
    plans: Sequence[RunPlan],
    domain: int,
    progress: Optional[Progress],
) -> ExperimentOutcome:
    discovery = discovery_environment(options.side, options.peers)
    env, grace = _node_environment(options, domain, discovery)
    make_bag_folders(plans)
    supervisor = Supervisor(
        domain,
        {**discovery, **dds_environment(os.environ)},
        options.side,
        realtime=options.effective_timing == 'realtime',
    )
    results: Dict[str, Dict[str, Indexes]] = {}
    degraded: Degraded = {}
    previous_other_side: Set[bytes] = set()
    try:
        for index, run in enumerate(plans):
            # two machines: the other side's nodes of the previous run are gone first
            supervisor.wait_until_gone(previous_other_side, run, options.graph_timeout)
            start_nodes(run, env)
            try:
                supervisor.wait_for_graph(run, index, options.graph_timeout)
                found = supervisor.intruders(run) if index == 0 else {}
                if found:  # before the plant starts: nothing of the run has been driven
                    raise DomainTaken(describe_intruders(domain, found))
                previous_other_side = supervisor.other_side_endpoints(run)
                msg = supervisor.follow(run, progress)
                left_out = supervisor.indexes.left_out()
            finally:
                # the recorder last, so that it has every message the others sent; on two
                # machines also after the rig's nodes left: they wait, stopping, for their readers'
                # acknowledgements, and a message lost on the link is sent again only while its
                # writer lives
                stop_processes([p for p in run.processes if p.name != RECORDER_NODE], grace)
                if run.records_here:
                    supervisor.wait_until_gone(
                        previous_other_side, run, DELIVERY_WAIT, required=False
                    )
                stop_processes([p for p in run.processes if p.name == RECORDER_NODE], grace)
            check_bag_closed(run)
            indexes, health = run_result(run, msg, left_out)
            results.setdefault(run.scenario, {})[run.controller] = indexes
            degraded[(run.scenario, run.controller)] = health
    finally:
        supervisor.close()
    runs = run_summaries(plans, degraded)
    return ExperimentOutcome(
        results,
        domain,
        options.effective_timing,
        [run.bag for run in plans if run.bag is not None and run.records_here],
        runs,
        list(plans[0].joint_names),
        degraded,
    )

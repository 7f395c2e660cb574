"""The graph on two hosts: fjedr-experiment --side rig in one network namespace, --side control in
another, joined by a veth pair (two_hosts.py), DDS over UDP only. The lock-step run equals the
batch simulator, the real-time run the one-host run; a side alone, or two sides of different
experiments, say so; nothing is left behind."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, SINGLE_LINK
from two_hosts import (
    HostsUnavailable,
    TwoHosts,
    nft_unavailable,
    outsider_trial,
    wait_all,
    wait_for_text,
)
from graph import real_time_status
from outsider import OUTSIDER_VOLTS

from fjedr_ros.recording.bags import topic_messages
from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.studies.replay import difference_from_replay
from fjedr_ros.reports.experiment import read_run
from fjedr_ros.studies.paper import DisturbanceOptions, run_experiment, scenario_overrides


# every test here runs a real-time graph: `make test` runs them one after another on one worker
pytestmark = [pytest.mark.slow, pytest.mark.realtime]


@pytest.fixture
def hosts():
    """Two hosts for one test; afterwards, passed or failed, nothing of them is left."""
    pair = TwoHosts()
    try:
        pair.create()
    except HostsUnavailable as exc:
        pytest.skip(f'two hosts cannot be made here: {exc}')
    try:
        yield pair
    finally:
        pair.remove()
        left = {what: there for what, there in pair.exists().items() if there}
        assert not left, f'left behind: {left}'
        assert all(p.poll() is not None for p in pair.processes)


def _side_command(hosts, side, out, *options, peer=True):
    return hosts.experiment_command(side, out, *options, peer=peer)


def _tails(texts, lines=4):
    """Each side's last few lines, short: a failing assertion's message shows both sides' errors
    whole even where a CI log keeps only a part of it."""
    said = []
    for side, (text, _) in texts.items():
        last = text.strip().splitlines()[-lines:]
        said.append(f'[{side}] ' + ' | '.join(last))
        # a node log the error points to is gone with the test's folder: its end goes along
        for log in re.findall(r'(/\S+\.log)', ' '.join(last)):
            if os.path.exists(log):
                tail = open(log, errors='replace').read().strip().splitlines()[-lines:]
                said.append(f'[{side} {os.path.basename(log)}] ' + ' | '.join(tail))
    return '\n'.join(said)


def _last_json(text):
    return json.loads([line for line in text.splitlines() if line.startswith('{')][-1])


def _link_packets(hosts, side):
    """Packets received on `side`'s end of the link so far."""
    text = subprocess.run(
        ['ip', '-n', hosts.namespace[side], '-s', '-j', 'link', 'show', hosts.link[side]],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(text)[0]['stats64']['rx']['packets']


def test_the_lockstep_experiment_on_two_hosts_equals_the_batch_simulator(hosts, tmp_path):
    """The 30 s disturbed FAT run, the plant on one host and the controller, metrics and recorder
    on the other: every sample of the recorded ground truth equal to the batch simulator's to
    1e-9 rad, both sides' indexes equal to its indexes, and the data went over the link."""
    codes, texts = hosts.run_both(tmp_path, ['--controller', 'fat', '--scenario', 'disturbance'])
    assert codes == {'rig': 0, 'control': 0}, _tails(texts)
    config = ExperimentConfig.from_files(
        [SINGLE_LINK], {'plant_simulator': {'disturbance.kind': 'step'}}
    )
    batch, batch_indexes, _ = run_experiment(config, 'fat', 30.0)
    recorded = read_run(texts['control'][1] / 'bags' / 'disturbance_fat')
    assert len(recorded.t) == 3001
    np.testing.assert_allclose(recorded.t, np.arange(3001) * 0.01, rtol=0, atol=1e-12)
    assert np.max(np.abs(recorded.q - batch.q)) <= 1e-9
    for side in ('rig', 'control'):
        result = _last_json(texts[side][0])
        assert result['side'] == side
        got = result['results']['disturbance']['fat']
        for key, values in batch_indexes.items():
            np.testing.assert_allclose(got[key], values, rtol=1e-9, atol=1e-12, err_msg=key)
    assert not (texts['rig'][1] / 'bags').exists()  # the bags are on the control side
    # each sample's joint state, ground truth, clock, actuator state and command crossed the link
    assert _link_packets(hosts, 'control') > 3 * 3001
    assert _link_packets(hosts, 'rig') > 3001


def test_several_runs_on_two_hosts_found_by_multicast_on_the_subnet(hosts, tmp_path):
    """No --peer: discovery by multicast over the link (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET),
    two short runs one after the other (the FAT without and with the step), each equal to the
    batch simulator. Between runs each side waits for the other's previous nodes to leave: a run's
    bag holds its own plant only."""
    codes, texts = hosts.run_both(
        tmp_path,
        [
            '--controller',
            'fat',
            '--scenario',
            'both',
            '--duration',
            '4',
            '--disturbance-time',
            '2',
        ],
        peer=False,
    )
    assert codes == {'rig': 0, 'control': 0}, _tails(texts)
    rig, control = (_last_json(texts[s][0])['results'] for s in ('rig', 'control'))
    assert rig == control
    base = ExperimentConfig.from_files([SINGLE_LINK])
    for scenario in ('nominal', 'disturbance'):
        plant = scenario_overrides(base, scenario, DisturbanceOptions(None, 2.0, None))
        config = ExperimentConfig.from_files([SINGLE_LINK], {'plant_simulator': plant})
        for kind in ('fat',):
            batch, _, _ = run_experiment(config, kind, 4.0)
            recorded = read_run(texts['control'][1] / 'bags' / f'{scenario}_{kind}')
            assert len(recorded.t) == 401, (scenario, kind)
            assert np.max(np.abs(recorded.q - batch.q)) <= 1e-9, (scenario, kind)


def _plant_summary(out, run):
    log = (out / 'logs' / run / 'plant_simulator.log').read_text()
    finished = re.search(
        r'finished at t = [\d.]+ s \((\d+) samples, (\d+) late, (\d+) without', log
    )
    missed = re.search(r'missed periods (\d+)', log)
    assert finished and missed, log[-2000:]
    return {
        'late': int(finished.group(2)),
        'without': int(finished.group(3)),
        'missed_periods': int(missed.group(1)),
        'timing': [line for line in log.splitlines() if 'timing:' in line][-1],
    }


def test_the_real_time_experiment_on_two_hosts_equals_its_replay(hosts, tmp_path):
    """The FAT under the 60 V step in real time, the plant on one host and the controller on the
    other: the recorded ground truth equals the run's replay (fjedr_ros/studies/replay.py: every
    value computed anew, only which sample's command the plant applied, and its holds, taken from
    the bag) at every sample to 1e-9 rad, however the machine kept time: the loop over the link is
    the loop, late samples and all. What the link's timing and faults do to the indexes is
    measured (bench/network_faults.py, docs/network_faults.md), not asserted."""
    options = ['--controller', 'fat', '--scenario', 'disturbance', '--timing', 'realtime']
    codes, texts = hosts.run_both(tmp_path, options)
    for side, code in codes.items():
        real_time_status(code, texts[side][0])
    summary = _plant_summary(texts['rig'][1], 'disturbance_fat')
    bag = texts['control'][1] / 'bags' / 'disturbance_fat'
    override = texts['rig'][1] / 'logs' / 'disturbance_fat' / 'launcher_overrides.yaml'
    difference = difference_from_replay(bag, [SINGLE_LINK, override], 'fat', 3001)
    assert difference <= 1e-9, (difference, summary)


def test_a_side_alone_says_the_other_is_missing_and_exits_1(hosts, tmp_path):
    """The control side started, the rig side never: exit 1 after --graph-timeout, naming what of
    the graph it did not see and asking whether the other machine runs."""
    log = tmp_path / 'control.txt'
    p = hosts.start(
        'control',
        _side_command(
            hosts,
            'control',
            tmp_path / 'control',
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--graph-timeout',
            '5',
        ),
        {'PYTHONPATH': str(REPO)},
        log,
    )
    assert wait_all([p], 120) == [1]
    text = log.read_text()
    assert "plant_simulator's publisher on /fjedr/joint_states" in text, text[-2000:]
    assert "is the other machine's fjedr-experiment running" in text
    assert 'Traceback' not in text


def test_two_sides_of_different_experiments_refuse_to_run(hosts, tmp_path):
    """The rig side told 20 s and the control side 30 s: each sees the other's run before the
    start, both exit 1 naming the parameter that differs, and no sample is computed."""
    codes, texts = hosts.run_both(
        tmp_path,
        ['--controller', 'fat', '--scenario', 'nominal'],
        rig_options=('--duration', '20'),
        timeout=200,
    )
    assert codes == {'rig': 1, 'control': 1}, _tails(texts)
    for side, (text, out) in texts.items():
        assert 'runs another experiment' in text, text[-2000:]
        assert (
            'duration is 30.0 there, 20.0 here' in text
            or 'duration is 20.0 there, 30.0 here' in text
        )
        assert 'start both sides with the same options' in text
    plant_log = (texts['rig'][1] / 'logs' / 'nominal_fat' / 'plant_simulator.log').read_text()
    assert 'starting' not in plant_log


def test_the_hosts_are_removed_even_when_the_test_body_fails(tmp_path):
    """A failure inside the block: the namespaces, the link and the processes in them are gone."""
    pair = TwoHosts(subnet=1)
    try:
        pair.create()
    except HostsUnavailable as exc:
        pytest.skip(f'two hosts cannot be made here: {exc}')
    sleeper = None
    try:
        with pytest.raises(RuntimeError):
            try:
                sleeper = pair.start('rig', ['sleep', '600'], {}, tmp_path / 'sleep.txt')
                raise RuntimeError('a failing test')
            finally:
                pair.remove()
    finally:
        pair.remove()
    assert not any(pair.exists().values()), pair.exists()
    assert sleeper is not None and sleeper.poll() is not None


@pytest.mark.parametrize(
    'argv, field',
    [
        (['--side', 'rig'], '--domain-id'),
        (['--peer', '10.0.0.1'], '--peer'),
        (['--side', 'control', '--domain-id', '3', '--peer', 'a;b'], '--peer'),
        (['--side', 'control', '--domain-id', '3', '--graph-timeout', '0'], '--graph-timeout'),
    ],
)
def test_a_side_badly_asked_for_stops_naming_the_option(tmp_path, argv, field):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.cli.experiment', '--out', str(tmp_path / 'x'), *argv],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=120,
    )
    assert p.returncode == 2, p.stderr
    assert f"parameter '{field}'" in p.stderr
    assert not (tmp_path / 'x' / 'bags').exists()


# -- network faults ------------------------------------------------------------------------------
H = 0.01
COMMAND_TIMEOUT = 0.05  # params/single_link.yaml


def _start_real_time_pair(hosts, tmp_path, duration):
    options = [
        '--controller',
        'fat',
        '--scenario',
        'nominal',
        '--timing',
        'realtime',
        '--duration',
        str(duration),
    ]
    started = {}
    for side in ('rig', 'control'):
        argv = _side_command(hosts, side, tmp_path / side, *options)
        log = tmp_path / f'{side}.txt'
        started[side] = hosts.start(side, argv, {'PYTHONPATH': str(REPO)}, log)
    plant_log = tmp_path / 'rig' / 'logs' / 'nominal_fat' / 'plant_simulator.log'
    assert wait_for_text(plant_log, 'starting', 120), (tmp_path / 'rig.txt').read_text()[-2000:]
    return started


def _which_sample_answered(commands, answers):
    """For each command the plant used, the sample the controller computed it for (None: 0 V,
    nobody's). Each computed value differs, so a value names its sample."""
    index = {}
    for stamp, value in answers:
        index.setdefault(value, stamp)
    return [index.get(u) if u != 0.0 else None for u in commands]


def _lag_parts(command, answered):
    """Per sample applying a command: the sample it answered, the way there (the first sample
    the command was in effect at, minus the one it answers) and the plant's hold of it (the
    sample minus that first one). The gate's timeout bounds the hold, counted from the command's
    arrival; the controller's arrival_limit and the plant's check of the way back bound the way
    there (WAY_THERE_LIMIT)."""
    parts = []
    for k, a in enumerate(answered):
        if a is None:
            continue
        first = k
        while first > 0 and command[first - 1] == command[k]:
            first -= 1
        answers = a // 10**7
        parts.append(
            {'sample': k, 'answers': answers, 'way_there': first - answers, 'held': k - first}
        )
    return parts


# How long, in periods, the plant holds a command after it came: the gate's timeout.
HOLD_LIMIT = round(COMMAND_TIMEOUT / H)
# The way there an applied command may have had, in periods: the controller sends no answer that is
# ready more than arrival_limit (the launcher makes it command_timeout) beyond its state's usual
# delay, whether the state came late or the step waited; the plant applies none that took more
# than command_timeout beyond the usual on its way back (nodes/actuator_sources.late_on_its_way: a
# std_msgs/Float64 names no sample, so once, on a loaded machine, answers eight periods old were
# applied); then it waits for the next tick, and each usual delay is a millisecond or two: one
# period each. The answer to a sample held back by the 0.5 s cut would be 50 periods and more.
WAY_THERE_LIMIT = 2 * round(COMMAND_TIMEOUT / H) + 2


def _answers_to_old_samples(command, answered):
    """The applied commands whose way there was negative (a value before its sample) or longer
    than WAY_THERE_LIMIT, or that were held longer than HOLD_LIMIT, the first ten."""
    parts = _lag_parts(command, answered)
    return [
        p
        for p in parts
        if not (0 <= p['way_there'] <= WAY_THERE_LIMIT and p['held'] <= HOLD_LIMIT)
    ][:10]


def test_a_link_down_for_half_a_second_holds_0_v_and_the_loop_resumes(hosts, tmp_path):
    """Real time, the FAT on one host and the plant on the other; when the plant's clock passes
    8 s the link goes down for 0.5 s (cut on the rig's host, which hears the plant's /clock
    there). Measured from the cut: the rig holds 0 V within command_timeout and a period or two
    of the last command that came (and says so on /diagnostics at once) and drives again soon
    after the link is back; the control side reports the gap, nothing from the held-back samples
    is ever applied, the run is marked as degraded and the control side exits 3 for it."""
    started = _start_real_time_pair(hosts, tmp_path, 14)
    cutter = hosts.cut_at(8.0, 0.5, tmp_path / 'cut.txt')
    codes = wait_all([*started.values(), cutter], 200)
    texts = {s: (tmp_path / f'{s}.txt').read_text() for s in started}
    cut = _last_json((tmp_path / 'cut.txt').read_text())
    assert codes[-1] == 0 and 'down' in cut, cut
    # both sides hear the run's indexes, so both say it was degraded
    assert codes[:2] == [3, 3], _tails({s: (t, None) for s, t in texts.items()})  # rig, control
    assert all(real_time_status(code, texts[s]) for code, s in zip(codes, started))
    bag = tmp_path / 'control' / 'bags' / 'nominal_fat'
    actuator = topic_messages(bag, '/fjedr/actuator')
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in actuator]
    assert stamps == [k * 10**7 for k in range(1401)]  # every sample, none lost by the gap
    stale = np.array([m.command_stale for m in actuator])
    applied = np.array([m.applied[0] for m in actuator])
    command = np.array([m.command[0] for m in actuator])
    # the episodes of 0 V for a stale command; the longest is the cut's (a loaded machine may
    # add short ones, each counted and reported the same way)
    begins = np.flatnonzero(np.diff(stale.astype(int)) == 1) + 1
    ends = [b + np.argmin(stale[b:]) for b in begins]  # the first sample driving again
    assert len(begins) >= 1 and all(e > b for b, e in zip(begins, ends)), np.flatnonzero(stale)
    # the cut's episode: the one that holds the instant the link went down
    begin, end = next(
        (b, e) for b, e in zip(begins, ends) if b * H >= cut['down'] - H and b * H <= cut['up']
    )
    assert np.all(applied[stale] == 0.0)
    # measured from the cut, which the helper brackets by the plant's time (its `ip` calls took
    # one or two periods on a loaded machine): 0 V within the command timeout and two periods of
    # the link going down (the last command may have come up to a period before it), driving
    # again soon after the link's return: the first fresh state answered (the static neighbours
    # need no ARP round), 30-60 ms on an idle machine, 120 ms once in a fresh-clone run; 0.2 s
    # still tells that from a loop that waits for the 0.5 s of held-back reliable samples, or for
    # a lock-step re-announcement (1 s)
    assert cut['down'] <= begin * H <= cut['down_by'] + COMMAND_TIMEOUT + 3 * H, (begin, cut)
    assert cut['up'] <= end * H <= cut['up_by'] + 0.2, (end, cut)
    # the last sample applying a fresh command before the cut: from it the command was held,
    # then 0 V once no command had come for command_timeout (checked at each period, the command
    # itself up to a period on its way)
    fresh = [k for k in range(1, begin) if command[k] != command[k - 1]]
    held_periods = begin - fresh[-1]
    assert held_periods <= round(COMMAND_TIMEOUT / H) + 2, held_periods
    # the control side saw the pause; the hold lasted no longer than it (the fresh states that
    # follow it are answered at once)
    controller_log = (
        tmp_path / 'control' / 'logs' / 'nominal_fat' / 'fat_controller.log'
    ).read_text()
    gaps = [float(g) for g in re.findall(r'no joint state for ([\d.]+) s', controller_log)]
    pauses = [g for g in gaps if g >= 0.4]
    assert len(pauses) == 1, controller_log[-2000:]
    assert (end - begin) * H <= pauses[0] + 2 * H, (end - begin, pauses)
    # nothing applied was the answer to an old sample: the burst of held-back samples was not
    # answered (each value the controller computed names its sample)
    states = topic_messages(bag, '/fat_controller/state')
    answers = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.command[0]) for m in states]
    answered = _which_sample_answered(command, answers)
    assert not _answers_to_old_samples(command, answered)
    assert np.count_nonzero(applied[end:]) > 0.9 * (len(applied) - end)  # driving again
    # /diagnostics, recorded: the plant's report of the hold, the controller's of the gap
    diagnostics = [s for m in topic_messages(bag, '/diagnostics') for s in m.status]
    plant = [s for s in diagnostics if s.name.startswith('plant_simulator')]
    assert any('holding 0 V' in s.message for s in plant), [s.message for s in plant]
    episodes_said = [
        int(v.value) for s in plant for v in s.values if v.key == 'stale_command_episodes'
    ]
    assert max(episodes_said) == len(begins)
    controller = [s for s in diagnostics if s.name.startswith('fat_controller')]
    assert any('no joint state for' in s.message for s in controller)
    # the run is marked: the metrics node's count and Table 1
    result = _last_json(texts['control'])
    assert result['runs'][0]['stale_command_episodes'] == len(begins)
    assert '*' in texts['control'].split('Table 1')[1]
    assert 'Traceback' not in ''.join(texts.values())


@pytest.mark.parametrize('percent', [10])  # (1 % passed alike: 10 % is the harder case)
def test_random_packet_loss_loses_nothing_recorded_and_applies_no_stale_voltage(
    hosts, tmp_path, percent
):
    """Real time across the link with each packet dropped at random (nftables numgen) with
    probability 10 % each way: the reliable topics still deliver (the bag has every sample,
    the metrics node the last one), and every voltage applied is 0 V or the answer to a sample no
    older than WAY_THERE_LIMIT (twice command_timeout and two periods), finite and within the
    limit."""
    missing = nft_unavailable()
    if missing:
        pytest.skip(f'random packet loss cannot be made here: {missing}')
    hosts.drop_randomly(percent)
    started = _start_real_time_pair(hosts, tmp_path, 10)
    codes = wait_all(list(started.values()), 200)
    texts = {s: (tmp_path / f'{s}.txt').read_text() for s in started}
    for code, side in zip(codes, started):  # under loss, commands may come late: then both say so
        real_time_status(code, texts[side])
    dropped = hosts.dropped()
    assert dropped['rig'] > 0 and dropped['control'] > 0, dropped
    bag = tmp_path / 'control' / 'bags' / 'nominal_fat'
    actuator = topic_messages(bag, '/fjedr/actuator')
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in actuator]
    assert stamps == [k * 10**7 for k in range(1001)]
    truth = topic_messages(bag, '/fjedr/ground_truth/joint_states')
    assert len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in truth}) == 1001
    result = _last_json(texts['control'])
    # the loop held: within 3x of the batch simulator's max |e| (about 7e-4 rad)
    _, batch, _ = run_experiment(ExperimentConfig.from_files([SINGLE_LINK]), 'fat', 10.0)
    assert result['results']['nominal']['fat']['max_abs_e'][0] <= 3 * batch['max_abs_e'][0]
    applied = np.array([m.applied[0] for m in actuator])
    command = np.array([m.command[0] for m in actuator])  # before the limit
    stale = np.array([m.command_stale for m in actuator])
    assert np.all(np.isfinite(applied)) and np.all(np.abs(applied) <= 12.0)
    assert np.all(applied[stale] == 0.0)
    states = topic_messages(bag, '/fat_controller/state')
    answers = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.command[0]) for m in states]
    answered = _which_sample_answered(command, answers)
    assert all(a is not None or u == 0.0 for a, u in zip(answered, command)), (
        'a command nobody sent'
    )
    assert not _answers_to_old_samples(command, answered)


def test_a_third_machine_that_knows_the_rigs_address_joins_the_graph_only_while_it_is_open(
    hosts, tmp_path
):
    """A third host wired to the rig, knowing only the rig's address (its ROS_STATIC_PEERS), runs
    a node named /fat_controller publishing 7.77 V. Open, it sees a rig-side node of the domain
    within seconds (so the test can fail). Closed (fjedr-firewall --apply on both sides, each
    naming the other, as docs/two_machines.md says): a lock-step run of both sides exits 0, the
    outsider sees none of the run's nodes and matches no reader, no 7.77 V is applied, and the
    rig's firewall counted the outsider's packets as it dropped them."""
    if nft_unavailable():
        pytest.skip(f'the firewall cannot be made here: {nft_unavailable()}')
    trial = outsider_trial(hosts, tmp_path)
    assert trial.seen_open, (tmp_path / 'outsider.txt').read_text()
    for side, done in trial.firewalls.items():
        assert done.returncode == 0, (side, done.stderr)
    assert trial.codes == {'rig': 0, 'control': 0}, _tails(trial.texts)
    assert 'seen /' not in trial.said_closed and 'matched' not in trial.said_closed
    bag = trial.texts['control'][1] / 'bags' / 'nominal_fat'
    commands = [m.command[0] for m in topic_messages(bag, '/fjedr/actuator')]
    assert len(commands) == 501 and OUTSIDER_VOLTS not in commands
    shown = trial.status
    assert shown.returncode == 0, shown.stderr
    dropped = int(re.search(r'(\d+) foreign RTPS packets dropped', shown.stdout).group(1))
    assert dropped > 0, shown.stdout

"""The real-time loop survives a hiccup: the controller's process stopped (SIGSTOP) for 0.3 s at
t = 10 s of the paper's disturbed 30 s FAT run, then let go on (SIGCONT). The plant holds 0 V for
the stale command, the FAT does not adapt over the hold, and 10 s later the model's run tracks as
one without the pause would (the real run against its replay without the pause: a loaded machine
adds hiccups of its own to both); the run says it was degraded (docs/hiccups.md measures 0.1, 0.3
and 1 s)."""

import re
from dataclasses import replace

import numpy as np
import pytest

import graph  # noqa: F401  (this test run's own ROS domain)
from conftest import SINGLE_LINK
from hiccup import max_abs_error, paused_run
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.hiccup import paused_loop
from fjedr_ros.core.simulation import run_experiment
from fjedr_ros.studies.replay import (
    CommandChoices,
    difference_from_replay,
    on_time_over,
    replay_simulation,
)

PAUSE = 0.3  # s
AT = 10.0  # s of the plant's clock
COMMAND_TIMEOUT = 0.05  # s, params/single_link.yaml's
H = 0.01


def _max_error_after(t, e, start=20.0):
    return float(np.max(np.abs(e[t >= start - 1e-9])))


@pytest.mark.parametrize('scenario', ['none', 'step'])
def test_in_the_core_model_every_hiccup_at_10_s_recovers_within_2x(scenario):
    """The controller stopped for 0.1, 0.3 and 1 s at t = 10 s (core/hiccup.py, the model of a
    SIGSTOP): with the adaptation frozen over the hold and the 0.5 s after it, max |e| over the
    last 10 s is within 2x of the run without the stop (measured: 1.0-1.5x)."""
    overrides = {PLANT_NODE: {'disturbance.kind': scenario}}
    config = ExperimentConfig.from_files([SINGLE_LINK], overrides)
    t, e = paused_loop(config, 'fat', AT, 0.0, freeze=True)
    clean = _max_error_after(t, e)
    for seconds in (0.1, 0.3, 1.0):
        t, e = paused_loop(config, 'fat', AT, seconds, freeze=True, recovery=0.5)
        assert _max_error_after(t, e) <= 2.0 * clean, (seconds, _max_error_after(t, e), clean)


def test_in_the_core_model_learning_from_the_recovery_transient_costs_the_nominal_run():
    """Why hold_recovery: after a 1 s stop, a FAT frozen only over the hold learns from the
    recovery transient and its error 10 s later is 2.6x the run without the stop; frozen 0.5 s
    longer, 1.5x."""
    config = ExperimentConfig.from_files([SINGLE_LINK])
    t, e = paused_loop(config, 'fat', AT, 0.0, freeze=True)
    clean = _max_error_after(t, e)
    t, e = paused_loop(config, 'fat', AT, 1.0, freeze=True, recovery=0.0)
    assert _max_error_after(t, e) > 2.2 * clean
    t, e = paused_loop(config, 'fat', AT, 1.0, freeze=True, recovery=0.5)
    assert _max_error_after(t, e) < 1.7 * clean


def test_the_run_without_a_pause_has_the_pauses_samples_on_time_and_the_rest_as_it_was():
    run = CommandChoices(
        received=set(range(10)),
        stepped={0, 1, 2, 6, 7, 8, 9},  # the controller stopped over 3-5
        adaptation_held={7, 8, 9},
        source={0: 0, 1: 0, 2: 2, 6: 2, 7: 7, 8: 7, 9: 9},  # late at 1, at 8; 6 the queue's
        held={3, 4, 5},
        applied_from={k: k - 1 for k in (1, 2, 6, 7, 8, 9)},
    )
    without = on_time_over(run, range(3, 8))
    assert without.stepped == set(range(10)) and without.held == set()
    assert without.source == {0: 0, 1: 0, 2: 2, 3: 3, 4: 4, 5: 5, 6: 6, 7: 7, 8: 7, 9: 9}
    assert without.adaptation_held == {8, 9}  # the machine's, beyond the window, kept
    assert without.applied_from == {k: k - 1 for k in range(1, 10)}
    assert on_time_over(replace(run, applied_from={}), range(3, 8)).applied_from == {}
    assert on_time_over(run, range(0)) == run


@pytest.mark.realtime
@pytest.mark.slow
def test_a_paused_controller_recovers_and_the_run_says_it_was_held(tmp_path):
    config = ExperimentConfig.from_files([SINGLE_LINK], {PLANT_NODE: {'disturbance.kind': 'step'}})
    assert config.nodes[PLANT_NODE]['command_timeout'] == COMMAND_TIMEOUT
    undisturbed, _, _ = run_experiment(config, 'fat', 30.0)
    inside = undisturbed.t >= 20.0 - 1e-9
    reference = float(np.max(np.abs(undisturbed.e[inside])))

    r = paused_run(tmp_path / 'run', PAUSE, 'disturbance', at=AT)
    assert r.paused_at is not None, r.stderr
    assert r.returncode == 3, r.stderr  # degraded: it says so in its exit status
    assert (
        'fjedr-experiment: degraded: FAT (proposed), disturbance: the plant held 0 V for a '
        'stale command' in r.stderr
    )
    run = r.run()
    # the hold, judged by the plant's own samples: it began after the pause began (the plant
    # waits command_timeout) and lasted the pause less that wait, within a few periods
    held = run.held_at[run.held_at >= r.paused_at - 2 * H]
    assert len(held) > 0, run.held_at
    breaks = np.flatnonzero(np.diff(held) > 1.5 * H)  # the first run of consecutive samples
    episode = held[: breaks[0] + 1] if len(breaks) else held
    seconds = episode[-1] - episode[0] + H
    assert r.paused_at <= episode[0] <= r.paused_at + 1.0
    plant_log = (tmp_path / 'run' / 'logs' / 'disturbance_fat' / 'plant_simulator.log').read_text()
    # in samples, the hold is short of the wall clock's by the periods the plant's own timer
    # skipped (run 59: the plant stalled 0.3 s during the pause): its log counts them, over the
    # whole run, so the lower bound allows at most those
    skipped = re.search(r'missed periods \d+ \((\d+) skipped\)', plant_log)
    assert skipped, plant_log[-2000:]
    lost = int(skipped.group(1)) * H
    shortest, longest = r.paused_for - COMMAND_TIMEOUT - 3 * H - lost, r.paused_for + 0.25
    assert shortest <= seconds <= longest, (seconds, r.paused_for, lost)
    assert run.health.stale_episodes >= 1 and run.health.commands_beyond_limit == 0
    assert ', 0 commands rejected)' in plant_log  # nothing refused
    logs = tmp_path / 'run' / 'logs' / 'disturbance_fat'
    controller_log = (logs / 'fat_controller.log').read_text()
    assert 'adaptation during a hold: frozen' in controller_log
    assert np.all(np.abs(run.v) <= 12.0 + 1e-9)
    # the run is its replay: the hold, the late states and the freeze are the core's
    assert _difference_from_replay(tmp_path / 'run', r, 'disturbance', 3001) <= 1e-9
    # and it recovered: 10 s after the pause, within 2x of the same run without it. That run is
    # this one's replay with the pause's samples on time (on_time_over: from the stop to 1 s after
    # the hold, hold_recovery 0.5 s and a margin), the machine's own late commands and holds
    # everywhere else kept: a loaded machine adds those to both (CI at 1e53d0a: 620 of 3001
    # commands late, 0.25 rad over 25-30 s against the lock-step run's 0.057 rad). Measured: 1.0x
    # on an idle machine, as the core model's above
    first = int(round((r.paused_at - 2 * H) / H))
    last = int(round((episode[-1] + 1.0) / H))
    k, q = replay_simulation(
        r.bag, _param_files(tmp_path / 'run', 'disturbance'), 'fat', 3001, range(first, last)
    )
    at = np.round(run.t / H).astype(int)  # the run's complete samples
    assert np.array_equal(k[at], at)
    after, without = max_abs_error(run, 20.0), _max_error_after(run.t, run.q_d - q[at])
    worst = float(run.t[np.argmax(np.where(run.t >= 20.0 - 1e-9, np.abs(run.e[:, 0]), 0.0))])
    assert after <= 2.0 * without, (
        f'max |e| from 20 s {after} (at {worst} s), without the pause {without}, lock-step '
        f'{reference}; {run.health}; held from 15 s at {run.held_at[run.held_at >= 15.0]}'
    )


def _param_files(out, scenario, controller='fat', params=()):
    override = out / 'logs' / f'{scenario}_{controller}' / 'launcher_overrides.yaml'
    return [SINGLE_LINK, *params, override]


def _difference_from_replay(out, r, scenario, samples, controller='fat', params=()):
    files = _param_files(out, scenario, controller, params)
    return difference_from_replay(r.bag, files, controller, samples)


@pytest.mark.realtime
@pytest.mark.slow
def test_a_run_whose_plant_stalled_equals_its_replay(tmp_path):
    """The plant's own process stopped for 0.3 s at t = 5 s of a 10 s run (a pause of the rig's
    machine; 10 s, not 30: the replay's equality needs no more): the
    controller's state and command for the sample it had sent wait in the queues, the plant's
    report of its hold reaches the controller after the controller's next step. The run equals its
    replay at every sample to 1e-9 rad, with the freeze the controller decided (its
    ControllerState.adaptation_held), not one modelled on a report a sample behind: that model was
    1.5e-5 rad off after a 0.33 s stall of the plant in a CI run."""
    r = paused_run(tmp_path / 'run', PAUSE, 'nominal', at=5.0, duration=10.0, stop='plant')
    assert r.paused_at is not None, r.stderr
    assert r.returncode in (0, 3), r.stderr
    assert _difference_from_replay(tmp_path / 'run', r, 'nominal', 1001) <= 1e-9, r.stderr[-3000:]


# A 14 V sine at the armature from 2 s, beyond what the 12 V actuator cancels at its peaks: the
# actuator saturates on and off, and the PID's integral stops and goes on by the reports its steps
# were given
ARMATURE_SINE = (
    'plant_simulator:\n  ros__parameters:\n    disturbance:\n      kind: sine\n'
    '      entry: armature\n      amplitude: [14.0]\n      time: [2.0]\n      frequency: 0.2\n'
)


@pytest.mark.realtime
@pytest.mark.slow
def test_a_real_time_pid_run_equals_its_replay_with_the_reports_each_step_was_given(tmp_path):
    """The PID's anti-windup reads the actuator's reports of what it applied. In real time a step
    takes the latest report it has, never waiting for one (measured here: the interval just
    passed, at every step of such a run; DDS does not order the report and the next joint state,
    so an older one may serve). 10 s with a 14 V sine at the armature from 2 s
    (ARMATURE_SINE) and the controller stopped for 0.3 s at 5 s: every step after the first names
    the report it was given (ControllerState.applied_stamp), of a sample before its own, and the
    run equals its replay, which gives each step that report: a replay that gave none would not
    clamp the integral where the actuator saturated."""
    from fjedr_ros.recording.bags import topic_messages
    from fjedr_ros.recording.messages import ns_from_time

    disturbance = tmp_path / 'armature_sine.yaml'
    disturbance.write_text(ARMATURE_SINE)
    r = paused_run(
        tmp_path / 'run', PAUSE, 'disturbance', 5.0, 10.0, controller='pid', params=[disturbance]
    )
    assert r.paused_at is not None, r.stderr
    assert r.returncode in (0, 3), r.stderr[-3000:]
    states = topic_messages(r.bag, '/pid_controller/state')
    k = np.array([round(ns_from_time(m.header.stamp) / 1e7) for m in states])
    given = np.array([m.applied_given for m in states])
    assert not given[0] and np.all(given[1:]), np.flatnonzero(~given)[:10]
    source = np.array([round(ns_from_time(m.applied_stamp) / 1e7) for m in states[1:]])
    assert np.all(source < k[1:])
    run = r.run()
    saturated = np.abs(run.v[run.t >= 2.0]) >= 12.0
    assert 0.2 < np.mean(saturated) < 0.9  # on and off
    difference = _difference_from_replay(
        tmp_path / 'run', r, 'disturbance', 1001, 'pid', [disturbance]
    )
    assert difference <= 1e-9

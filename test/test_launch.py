"""The launcher's library without ROS: planning a run, stopping processes that will not stop."""

import sys
import time

import pytest

from conftest import SINGLE_LINK
from fjedr_ros.core.errors import ParameterError
from fjedr_ros.launch import processes
from fjedr_ros.launch.plan import ExperimentOptions, plan_experiment
from fjedr_ros.study import DisturbanceOptions

STUBBORN = (
    'import signal, sys, time\n'
    'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
    'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
    'print("ready", flush=True)\n'
    'time.sleep(120)\n'
)


def test_a_child_that_ignores_sigint_and_sigterm_is_killed_and_reaped(tmp_path, monkeypatch):
    """SIGINT, then SIGTERM, then SIGKILL: a node that ignores the first two is still stopped."""
    monkeypatch.setattr(processes, 'GRACE_SIGINT', 0.5)
    monkeypatch.setattr(processes, 'GRACE_SIGTERM', 0.5)
    stubborn = processes.start_process(
        'stubborn', [sys.executable, '-c', STUBBORN], tmp_path / 'log', {}
    )
    polite = processes.start_process(
        'polite',
        [sys.executable, '-c', 'import time; print("ready", flush=True); time.sleep(120)'],
        tmp_path / 'log2',
        {},
    )
    deadline = time.monotonic() + 30
    # both are running their own code (a SIGINT while the interpreter still starts up ends it
    # with status 1, not by KeyboardInterrupt: seen once on a loaded machine)
    for log in (tmp_path / 'log', tmp_path / 'log2'):
        while 'ready' not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.02)
    processes.stop_processes([stubborn, polite])
    # both reaped (a return code is only known once the child is waited for)
    assert stubborn.process.returncode == -9  # it took SIGKILL
    assert polite.process.returncode == -2  # SIGINT was enough (KeyboardInterrupt)


def test_a_plan_validates_once_and_names_what_is_wrong(tmp_path):
    options = ExperimentOptions(
        controllers=('fat',),
        scenarios=('disturbance',),
        params=(SINGLE_LINK,),
        duration=20.0,
        disturbance=DisturbanceOptions(volts=30.0, time=5.0),
    )
    (run,) = plan_experiment(options, tmp_path, [SINGLE_LINK])
    assert (run.controller, run.scenario, run.timing, run.duration) == (
        'fat',
        'disturbance',
        'lockstep',
        20.0,
    )
    override = (tmp_path / 'logs' / 'disturbance_fat' / 'launcher_overrides.yaml').read_text()
    assert '&' not in override and '*' not in override  # no YAML aliases: rcl refuses them
    assert [c.node for c in run.node_commands()][
        0
    ] == 'recorder'  # first, to see every topic appear
    with pytest.raises(ParameterError, match='--timing'):
        ExperimentOptions(rig='emulator', timing='lockstep')
    with pytest.raises(ParameterError, match='--duration'):
        ExperimentOptions(duration=0.0)
    with pytest.raises(ParameterError, match='--disturbance-entry'):
        plan_experiment(
            ExperimentOptions(
                rig='emulator',
                scenarios=('disturbance',),
                params=(SINGLE_LINK,),
                disturbance=DisturbanceOptions(entry='armature'),
            ),
            tmp_path / 'r',
            [],
        )

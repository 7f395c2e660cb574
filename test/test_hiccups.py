"""The real-time loop survives a hiccup: the controller's process stopped (SIGSTOP) for 0.3 s at
t = 10 s of the paper's disturbed 30 s FAT run, then let go on (SIGCONT). The plant holds 0 V for
the stale command, the FAT does not adapt over the hold, and 10 s later the run tracks as one
without the pause would; the run says it was degraded (docs/hiccups.md measures 0.1, 0.3 and 1 s)."""

import numpy as np
import pytest

import graph  # noqa: F401  (this test run's own ROS domain)
from conftest import SINGLE_LINK
from hiccup import max_abs_error, paused_run
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.simulation import run_experiment

PAUSE = 0.3  # s
AT = 10.0  # s of the plant's clock
COMMAND_TIMEOUT = 0.05  # s, params/single_link.yaml's
H = 0.01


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
    assert 'fjedr-experiment: degraded: FAT (proposed), disturbance: the plant held 0 V for a ' \
        'stale command' in r.stderr
    run = r.run()
    # the hold, judged by the plant's own samples: it began after the pause began (the plant
    # waits command_timeout) and lasted the pause less that wait, within a few periods
    held = run.held_at[run.held_at >= r.paused_at - 2 * H]
    assert len(held) > 0, run.held_at
    breaks = np.flatnonzero(np.diff(held) > 1.5 * H)  # the first run of consecutive samples
    episode = held[: breaks[0] + 1] if len(breaks) else held
    seconds = episode[-1] - episode[0] + H
    assert r.paused_at <= episode[0] <= r.paused_at + 1.0
    assert r.paused_for - COMMAND_TIMEOUT - 3 * H <= seconds <= r.paused_for + 0.25, (seconds, r.paused_for)
    assert run.health.stale_episodes >= 1 and run.health.commands_beyond_limit == 0
    plant_log = (tmp_path / 'run' / 'logs' / 'disturbance_fat' / 'plant_simulator.log').read_text()
    assert ', 0 commands rejected)' in plant_log  # nothing refused
    controller_log = (tmp_path / 'run' / 'logs' / 'disturbance_fat' / 'fat_controller.log').read_text()
    assert 'adaptation during a hold: frozen' in controller_log
    # recovered: 10 s after the pause, within 2x of the run without it (measured: 1.0x)
    after = max_abs_error(run, 20.0, 30.0)
    assert after <= 2.0 * reference, (after, reference, run.health, r.paused_at, r.paused_for, max_abs_error(run, 25.0, 30.0))
    assert np.all(np.abs(run.v) <= 12.0 + 1e-9)

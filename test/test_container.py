"""The container: the graph's nodes in one process (fjedr_ros/nodes/container.py)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import graph  # noqa: F401  (this run's ROS domain)
from conftest import REPO, SINGLE_LINK
from graph import ros_args

import rclpy  # noqa: E402,F401  (pinned: a broken wheel fails the suite)
from rosbags.highlevel import AnyReader  # noqa: E402

from fjedr_ros.recording.bags import typestore  # noqa: E402
from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig  # noqa: E402
from fjedr_ros.core.simulation import run_experiment  # noqa: E402


def test_the_experiment_in_a_container_equals_the_batch_simulator_and_is_recorded_whole(tmp_path):
    """Every node in one process: the same indexes and samples as the core, and the recorder,
    stopping last, has the plant's zero volts on exit."""
    out = tmp_path / 'exp'
    launch = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--container',
            '--controller',
            'dafc',
            '--scenario',
            'disturbance',
            '--duration',
            '10',
            '--disturbance-time',
            '5',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert launch.returncode == 0, launch.stderr[-3000:]
    doc = json.loads(launch.stdout.strip().splitlines()[-1])
    assert list(doc['runs'][0]['cpu_seconds']) == ['container']  # one process
    config = ExperimentConfig.from_files(
        [SINGLE_LINK],
        {
            PLANT_NODE: {
                'disturbance.kind': 'step',
                'disturbance.amplitude': [60.0],
                'disturbance.time': [5.0],
            }
        },
    )
    batch, batch_indexes, _ = run_experiment(config, 'dafc', 10.0)
    for key, values in batch_indexes.items():
        assert doc['results']['disturbance']['dafc'][key][0] == pytest.approx(
            values[0], rel=1e-9, abs=1e-12
        ), key
    topics = {}
    with AnyReader([out / 'bags' / 'disturbance_dafc'], default_typestore=typestore()) as reader:
        for conn, _, raw in reader.messages():
            topics.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    truth = topics['/fjedr/ground_truth/joint_states']
    assert len(truth) == len(batch.t) == 1001
    assert np.max(np.abs([m.position[0] for m in truth] - batch.q[:, 0])) <= 1e-9
    applied = [m.data for m in topics['/fjedr/joint1/applied_voltage']]
    assert len(applied) == 1002 and applied[-1] == 0.0  # the plant's last word, recorded
    assert len(topics['/dafc_controller/state']) == 1001


def test_a_container_refuses_a_node_with_an_invalid_parameter_and_names_it(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('metrics:\n  ros__parameters:\n    window_start: -1.0\n')
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.nodes.container',
            'plant_simulator',
            'metrics',
            *ros_args(SINGLE_LINK, bad),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stderr
    assert 'metrics: refusing to start' in p.stderr and "'metrics.window_start'" in p.stderr


@pytest.mark.parametrize('value', ['soon', '-1', 'nan', '61'])
def test_nodes_refuse_a_delivery_timeout_that_is_not_seconds(value):
    """FJEDR_DELIVERY_TIMEOUT: how long a stopping node waits for its readers; a bad one is
    named."""
    env = {**os.environ, 'FJEDR_DELIVERY_TIMEOUT': value}
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.nodes.container',
            'plant_simulator',
            'metrics',
            *ros_args(SINGLE_LINK),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert p.returncode == 2, p.stderr
    assert 'plant_simulator, metrics: refusing to start' in p.stderr
    assert f"FJEDR_DELIVERY_TIMEOUT is '{value}'" in p.stderr and 'from 0 to 60' in p.stderr


@pytest.mark.parametrize(
    'names, says',
    [
        ([], 'name the nodes to run'),
        (['plant_simulator', 'planner'], "unknown node(s) ['planner']"),
        (['metrics', 'metrics'], 'a node named twice'),
        (['plant_simulator', 'hardware_bridge'], 'both drive the rig'),
    ],
)
def test_a_container_refuses_a_wrong_list_of_nodes(names, says):
    p = subprocess.run(
        [sys.executable, '-m', 'fjedr_ros.nodes.container', *names, *ros_args(SINGLE_LINK)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    assert says in p.stderr and 'usage: container NODE' in p.stderr

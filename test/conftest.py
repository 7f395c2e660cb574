"""Shared fixtures: the shipped rig, built from params/ exactly as the simulator builds it."""

import os
from pathlib import Path

import numpy as np
import pytest

from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.builders import build_plant

REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / 'params'
SINGLE_LINK = PARAMS / 'single_link.yaml'
TWO_LINK = PARAMS / 'two_link.yaml'
UR5E = PARAMS / 'ur5e.yaml'

# the tests' nodes and probes run with the shipped Fast DDS profile, as fjedr-experiment's do
# (unless the environment names one): the same discovery and stopping as a user's runs
from fjedr_ros.launch.experiment import dds_environment  # noqa: E402

os.environ.update(dds_environment(os.environ))


def _installed_differs():
    """The first file of fjedr_ros (code, parameter files) whose installed copy, which the
    console scripts and `ros2 run` use, is not this working tree's; None if all are the same."""
    import sysconfig

    installed = Path(sysconfig.get_paths()['purelib']) / 'fjedr_ros'
    share = Path(sysconfig.get_paths()['data']) / 'share' / 'fjedr_ros'
    pairs = [
        (f, installed / f.relative_to(REPO / 'fjedr_ros'))
        for f in sorted(
            [*(REPO / 'fjedr_ros').rglob('*.py'), *(REPO / 'fjedr_ros').rglob('*.cpp')]
        )
    ]
    pairs += [
        (f, share / 'params' / f.name)
        for f in sorted([*PARAMS.glob('*.yaml'), *PARAMS.glob('*.xml')])
    ]
    for here, there in pairs:
        if not there.is_file() or there.read_bytes() != here.read_bytes():
            return here.relative_to(REPO)
    return None


def pytest_sessionstart(session):
    """The console-script and node tests run the installed copy: a changed working tree would
    pass them until reinstalled, so the suite refuses to run on a stale install."""
    if os.environ.get('FJEDR_ALLOW_STALE_INSTALL') == '1':
        return  # for tests of the core in this process alone (a fault put in by hand, say)
    stale = _installed_differs()
    if stale is not None:
        pytest.exit(
            f'the installed fjedr_ros is not this working tree ({stale} differs): run `make venv` '
            '(make test and make check do it first) so that the commands and nodes under test '
            'run this code',
            returncode=4,
        )


@pytest.fixture
def single_link_config():
    return ExperimentConfig.from_files([SINGLE_LINK])


@pytest.fixture
def two_link_config():
    return ExperimentConfig.from_files([TWO_LINK])


@pytest.fixture(scope='module')
def probe_node():
    """A probe node in this test run's ROS domain (graph.py sets it), shared by a module's
    tests."""
    import graph  # noqa: F401
    import rclpy

    rclpy.init()
    node = rclpy.create_node('fjedr_test_probe')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture
def ros(probe_node):
    """The probe node for one topic-level test. The endpoints the test makes are destroyed when it
    ends, passed or failed: one left behind would change the next test's graph counts."""
    node = probe_node
    kinds = ('publisher', 'subscription', 'client')
    before = {kind: set(map(id, getattr(node, kind + 's'))) for kind in kinds}
    yield node
    for kind in kinds:
        for entity in [e for e in getattr(node, kind + 's') if id(e) not in before[kind]]:
            getattr(node, 'destroy_' + kind)(entity)


def single_link_from_urdf(tmp_path, urdf_text, joint='joint1'):
    """A copy of the single-link file with its robot from a URDF beside it."""
    from fjedr_ros.studies.paper import single_link_from_urdf as made

    return made(tmp_path, urdf_text, joint)


def plant_from(config, **plant_overrides):
    """A plant from a config with some plant parameters replaced (arrays per joint)."""
    p = dict(config.nodes[PLANT_NODE])
    p.update(plant_overrides)
    return build_plant(p)


def zoh_replay(plant, x0, voltages, h, method='LSODA', rtol=1e-10, atol=1e-12, rhs=None):
    """Integrate a model with scipy solve_ivp, restarting at every sample (zero-order hold)."""
    from fjedr_ros.core.integration import zero_order_hold_reference

    return zero_order_hold_reference(rhs or plant.rhs, x0, voltages, h, method, rtol, atol)


def core_replay(plant, x0, voltages, h):
    x = np.asarray(x0, dtype=float)
    out = [x]
    for k, v in enumerate(voltages):
        x = plant.advance(k * h, x, v, h)
        out.append(x)
    return np.array(out)


# Each test file's layer (docs/architecture.md): `pytest -m core` and the like run one of them.
# A new file must be listed (test_lint.py checks).
LAYER_OF_FILE = {
    'core': (
        'test_actuator',
        'test_benchmark',
        'test_bounds',
        'test_command_path',
        'test_controllers',
        'test_disturbance',
        'test_journal',
        'test_lint',
        'test_metrics',
        'test_native',
        'test_parameters',
        'test_plant',
        'test_robot',
        'test_sensing',
        'test_trajectory',
        'test_tuning',
        'test_sim_cli',
        'test_urdf',
    ),
    'graph': (
        'test_colcon',
        'test_container',
        'test_graph',
        'test_hiccups',
        'test_install_layout',
        'test_launch',
        'test_live_view',
        'test_plugins',
        'test_rclpy_private',
        'test_recording',
        'test_safety',
        'test_two_hosts',
    ),
    'rig': ('test_bridge', 'test_firmware', 'test_rig'),
    'cluster': ('test_sweep', 'test_sweep_cluster'),
}


# `make test` runs the suite on three workers with `--dist loadgroup`: the tests on the wall clock
# (marked realtime) one after another on one worker, each other file whole on one worker (its
# module fixtures made once). The realtime group and then the longest files start first, so that
# no long file is left for the end (docs/test_times.md measures them; only the order depends on
# this list).
REALTIME_GROUP = 'realtime'
LONGEST_FIRST = (
    REALTIME_GROUP,
    'test_tuning',
    'test_disturbance',
    'test_graph',
    'test_urdf',
    'test_sweep_cluster',
    'test_safety',
    'test_bridge',
)


def xdist_group_of(item):
    """The xdist group a test runs in: realtime, else its file."""
    return REALTIME_GROUP if item.get_closest_marker('realtime') else item.path.stem


def pytest_itemcollected(item):
    # here, not in pytest_collection_modifyitems: xdist reads the groups in its own of that hook
    item.add_marker(pytest.mark.xdist_group(xdist_group_of(item)))


def pytest_collection_finish(session):
    # a worker of `--dist loadgroup` sees its groups as a suffix of each node id; without it the
    # real-time tests would run beside each other, so stop rather than run the suite ungrouped
    if getattr(session.config.option, 'loadgroup', False):
        ungrouped = [item.nodeid for item in session.items if '@' not in item.nodeid]
        if ungrouped:
            pytest.exit(
                f'pytest-xdist did not group {ungrouped[0]} (and {len(ungrouped) - 1} more): '
                'this pytest drops xdist_group (pytest-xdist #1386); install requirements.txt',
                returncode=3,
            )


def pytest_collection_modifyitems(config, items):
    layer = {name: marker for marker, names in LAYER_OF_FILE.items() for name in names}
    for item in items:
        marker = layer.get(item.path.stem)
        if marker is not None:
            item.add_marker(getattr(pytest.mark, marker))
    rank = {group: i for i, group in enumerate(LONGEST_FIRST)}
    # sorted is stable: the files and tests keep their order within a rank
    items.sort(key=lambda item: rank.get(xdist_group_of(item), len(rank)))

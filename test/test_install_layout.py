"""The installed layout is what `ros2 run` and colcon users expect, checked the way ros2run
looks."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, SINGLE_LINK

NODES = (
    'plant_simulator',
    'hardware_bridge',
    'trajectory_generator',
    'dafc_controller',
    'fat_controller',
    'controller',
    'metrics',
    'recorder',
    'container',
)


@pytest.fixture
def ament_prefix(monkeypatch):
    # The Jazzy wheels make the venv an ament prefix, but nothing sets AMENT_PREFIX_PATH
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    return Path(sys.prefix)


def test_package_is_in_the_ament_index(ament_prefix):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert Path(get_package_prefix('fjedr_ros')) == ament_prefix
    share = Path(get_package_share_directory('fjedr_ros'))
    assert (share / 'package.xml').is_file()
    assert {p.name for p in (share / 'params').glob('*.yaml')} >= {
        'single_link.yaml',
        'two_link.yaml',
    }
    assert {p.name for p in (share / 'msg').glob('*.msg')} == {
        p.name for p in (REPO / 'msg_defs/msg').glob('*.msg')
    }
    assert Path(get_package_share_directory('fjedr_msgs')).is_dir()


@pytest.mark.parametrize('executable', NODES)
def test_ros2_run_finds_each_node_executable(ament_prefix, executable):
    """ros2run: <package prefix>/lib/<package>/<executable>, a file with its run bit."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix('fjedr_ros')) / 'lib' / 'fjedr_ros' / executable
    assert path.is_file() and os.access(path, os.X_OK)


def test_a_node_executable_runs_as_ros2_run_would_run_it(ament_prefix, tmp_path):
    """Started by its path with a PATH that has no venv on it: it must still find its Python."""
    exe = ament_prefix / 'lib' / 'fjedr_ros' / 'plant_simulator'
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant_simulator:\n  ros__parameters:\n    sample_period: 0.0\n')
    env = dict(os.environ, PATH='/usr/bin:/bin')
    p = subprocess.run(
        [str(exe), '--ros-args', '--params-file', str(SINGLE_LINK), '--params-file', str(bad)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert p.returncode == 2
    assert "'plant_simulator.sample_period' must be > 0" in p.stderr


# a top-level import -> (its rosdep key in package.xml, or None where rosdep has none; its pip name
# in requirements.txt, or None where the interface build provides it)
DEPENDENCIES = {
    'rclpy': ('rclpy', 'ros-rclpy'),
    'std_msgs': ('std_msgs', 'ros-std-msgs'),
    'sensor_msgs': ('sensor_msgs', 'ros-sensor-msgs'),
    'rosgraph_msgs': ('rosgraph_msgs', 'ros-rosgraph-msgs'),
    'diagnostic_msgs': ('diagnostic_msgs', 'ros-diagnostic-msgs'),
    'builtin_interfaces': ('builtin_interfaces', 'ros-builtin-interfaces'),
    'rcl_interfaces': ('rcl_interfaces', 'ros-rcl-interfaces'),
    'ament_index_python': ('ament_index_python', 'ros-ament-index-python'),
    'fjedr_msgs': ('fjedr_msgs', None),
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'serial': ('python3-serial', 'pyserial'),
    'rosbags': (None, 'rosbags'),
    'pinocchio': ('pinocchio', 'pin'),
    'threadpoolctl': ('python3-threadpoolctl', 'threadpoolctl'),
    'dask': ('python3-dask', 'dask'),
    'distributed': ('python3-distributed', 'distributed'),
    'pyarrow': ('python3-pyarrow', 'pyarrow'),
    'tqdm': ('python3-tqdm', 'tqdm'),
    'foxglove': (None, 'foxglove-sdk'),
}


def _third_party_imports():
    import ast

    names = set()
    for path in (REPO / 'fjedr_ros').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != 'fjedr_ros'}


def test_package_xml_and_requirements_declare_what_the_code_imports():
    """Every third-party module imported under fjedr_ros/ is declared: in package.xml by its rosdep
    key (what a colcon user's rosdep installs) and pinned in requirements.txt (what make
    installs)."""
    imported = _third_party_imports()
    unknown = imported - set(DEPENDENCIES)
    assert not unknown, f'imported but not mapped to a dependency here: {sorted(unknown)}'
    package_xml = (REPO / 'package.xml').read_text()
    pinned = {
        line.split('==')[0].split('[')[0].strip().lower()
        for line in (REPO / 'requirements.txt').read_text().splitlines()
        if '==' in line
    }
    for module in sorted(imported):
        key, pip_name = DEPENDENCIES[module]
        if key is not None:
            assert f'<exec_depend>{key}</exec_depend>' in package_xml, (
                f'package.xml lacks {key} ({module})'
            )
        if pip_name is not None:
            assert pip_name.lower() in pinned, (
                f'requirements.txt does not pin {pip_name} ({module})'
            )
    assert 'pip install rosbags' in package_xml  # not in rosdep: said where a user looks


def test_activating_the_venv_makes_it_an_ament_prefix():
    """`source .venv/bin/activate` sets AMENT_PREFIX_PATH, so ament_index_python finds the
    package."""
    activate = Path(sys.prefix) / 'bin' / 'activate'
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    code = (
        'from ament_index_python.packages import get_package_prefix; '
        'print(get_package_prefix("fjedr_ros"))'
    )
    p = subprocess.run(
        ['bash', '-c', f'source "{activate}" && python -c \'{code}\''],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert p.returncode == 0, p.stderr
    assert Path(p.stdout.strip()).resolve() == Path(sys.prefix).resolve()

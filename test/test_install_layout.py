"""The installed layout is what `ros2 run` and colcon users expect, checked the way ros2run looks."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, SINGLE_LINK

NODES = ('plant_simulator', 'hardware_bridge', 'trajectory_generator', 'dafc_controller', 'fat_controller', 'metrics',
         'recorder', 'container')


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
    assert {p.name for p in (share / 'params').glob('*.yaml')} >= {'single_link.yaml', 'two_link.yaml'}
    assert {p.name for p in (share / 'msg').glob('*.msg')} == {p.name for p in (REPO / 'msg_defs/msg').glob('*.msg')}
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
    p = subprocess.run([str(exe), '--ros-args', '--params-file', str(SINGLE_LINK), '--params-file', str(bad)],
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2
    assert "'plant_simulator.sample_period' must be > 0" in p.stderr


def test_package_xml_declares_what_the_code_imports():
    text = (REPO / 'package.xml').read_text()
    for dep in ('rclpy', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs', 'builtin_interfaces',
                'ament_index_python', 'fjedr_msgs', 'python3-numpy', 'python3-scipy', 'python3-yaml'):
        assert f'<exec_depend>{dep}</exec_depend>' in text, dep


def test_activating_the_venv_makes_it_an_ament_prefix():
    """`source .venv/bin/activate` sets AMENT_PREFIX_PATH, so ament_index_python finds the package."""
    activate = Path(sys.prefix) / 'bin' / 'activate'
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    code = 'from ament_index_python.packages import get_package_prefix; print(get_package_prefix("fjedr_ros"))'
    p = subprocess.run(['bash', '-c', f'source "{activate}" && python -c \'{code}\''], capture_output=True,
                       text=True, env=env, timeout=60)
    assert p.returncode == 0, p.stderr
    assert Path(p.stdout.strip()).resolve() == Path(sys.prefix).resolve()

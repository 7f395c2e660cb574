"""The colcon route of the README: a workspace with this repository in src/, built by colcon (from
PyPI, pinned) against the venv standing in for /opt/ros/jazzy, and the nodes run from install/."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

VENV_BIN = Path(sys.executable).parent


def _workspace(tmp_path):
    src = tmp_path / 'ws' / 'src' / 'fjedr_ros'
    files = subprocess.run(
        ['git', 'ls-files', '-z'], cwd=REPO, capture_output=True, check=True
    ).stdout
    for name in files.decode().split('\0'):
        if name and (REPO / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    return src.parent.parent


@pytest.mark.slow
def test_colcon_builds_the_workspace_and_its_nodes_run_from_install(tmp_path):
    ws = _workspace(tmp_path)
    env = {
        'HOME': str(tmp_path),
        'PATH': f'{VENV_BIN}:/usr/bin:/bin',
        'AMENT_PREFIX_PATH': sys.prefix,
        'CMAKE_PREFIX_PATH': sys.prefix,
        'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0'),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
    }
    build = subprocess.run(
        [
            str(VENV_BIN / 'colcon'),
            'build',
            '--base-paths',
            'src/fjedr_ros',
            'src/fjedr_ros/msg_defs',
            '--cmake-args',
            f'-DPython3_EXECUTABLE={sys.executable}',
            '-DBUILD_TESTING=OFF',
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert 'Summary: 2 packages finished' in build.stdout
    lib = ws / 'install' / 'fjedr_ros' / 'lib' / 'fjedr_ros'
    assert os.access(lib / 'plant_simulator', os.X_OK) and os.access(lib / 'fjedr-sim', os.X_OK)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant_simulator:\n  ros__parameters:\n    sample_period: 0.0\n')
    shipped = ws / 'install' / 'fjedr_ros' / 'share' / 'fjedr_ros' / 'params' / 'single_link.yaml'
    script = (
        f'. install/setup.sh && python3 -c "import fjedr_ros; print(fjedr_ros.__file__)" && '
        f'{lib / "plant_simulator"} --ros-args --params-file {shipped} --params-file {bad}; '
        f'echo "node exit $?"; {lib / "fjedr-sim"} --duration 2 --params {shipped}'
    )
    run = subprocess.run(
        ['sh', '-c', script],
        cwd=ws,
        env={k: v for k, v in env.items() if k not in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH')},
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = run.stdout.strip().splitlines()
    assert lines[0].startswith(str(ws / 'install' / 'fjedr_ros')), (
        run.stdout + run.stderr
    )  # the built package
    assert 'node exit 2' in lines
    assert "'plant_simulator.sample_period' must be > 0" in run.stderr
    assert run.returncode == 0 and lines[-1].startswith('{"controller": "fat"'), run.stderr[-2000:]

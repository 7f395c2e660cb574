"""Scaling with the number of joints: cost per control step of the core and of the graph, and the
core's accuracy against a reference solution.

    python bench/scaling.py [--write docs/scaling.md] [--seconds 30]

The robots: the paper's single link (analytic, and from its URDF), the 2-link arm, the UR5e
(params/ur5e.yaml) and a twelve-joint spatial chain whose URDF this script writes (chain_urdf),
each joint with a drive by the rule of fjedr_ros/core/drive_sizing.py (and the chain once more with
its springs at 30 Hz, where the rule fails). Per robot, side by side in
one run: the FAT closed loop on the core over the 30 s experiment (cost per step, and simulated
seconds per wall second), the largest difference of q from the same closed loop on scipy's LSODA
at rtol 1e-10 (each period's voltage held), and the lock-step graph's cost per step.
The core's cost is taken on both of an arm's paths, its compiled period (core/native) and the
Python one, in turn. Issue 34's targets: the UR5e's core at >= 60x real time and the twelve-joint
chain at >= 30x, each within 1e-6 rad of the reference (a closed loop on LSODA), the single link
not slower.
"""

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from fjedr_ros.core.builders import build_plant
from fjedr_ros.core.config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from fjedr_ros.core.drive_sizing import DriveFamily, drives_for
from fjedr_ros.core.integration import zero_order_hold_reference
from fjedr_ros.core.plant import MOTOR_FIELDS, FJEDRPlant
from fjedr_ros.core.simulation import run_experiment

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / 'params'
H = 0.01


def chain_urdf(n):
    """A spatial n-joint chain hanging from its base: joints about y and x in turn, links along -z
    getting shorter and lighter towards the tip (cylinders of 4 cm radius)."""
    parts = ['<?xml version="1.0"?>', f'<robot name="chain_{n}">', '  <link name="base_link"/>']
    parent = 'base_link'
    offset = 0.0
    for i in range(n):
        length, mass, radius = 0.1, 0.5 * 0.9**i, 0.02
        side = mass * (3 * radius**2 + length**2) / 12
        axis = '0 1 0' if i % 2 == 0 else '1 0 0'
        parts += [
            f'  <joint name="j{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="l{i + 1}"/>',
            f'    <origin xyz="0 0 {-offset}" rpy="0 0 0"/>',
            f'    <axis xyz="{axis}"/>',
            '    <limit lower="-3.14" upper="3.14" effort="100" velocity="3"/>',
            '  </joint>',
            f'  <link name="l{i + 1}">',
            '    <inertial>',
            f'      <origin xyz="0 0 {-length / 2}" rpy="0 0 0"/>',
            f'      <mass value="{mass}"/>',
            f'      <inertia ixx="{side}" iyy="{side}" izz="{mass * radius**2 / 2}" '
            'ixy="0" ixz="0" iyz="0"/>',
            '    </inertial>',
            '  </link>',
        ]
        parent, offset = f'l{i + 1}', length
    return '\n'.join(parts + ['</robot>', ''])


def chain_params(n, folder, family=DriveFamily()):
    """params for the chain: the UR5e file's controllers resized to n joints, the reference of
    eq. (60) on every joint about a bent pose, and the drives by the rule."""
    tag = f'{n}_{family.coupling_frequency:g}'
    urdf = Path(folder) / f'chain_{tag}.urdf'
    urdf.write_text(chain_urdf(n))
    doc = yaml.safe_load((PARAMS / 'ur5e.yaml').read_text())
    names = [f'j{i + 1}' for i in range(n)]
    doc['/**']['ros__parameters']['joint_names'] = names

    def resize(section):
        for key, value in list(section.items()):
            if isinstance(value, dict):
                resize(value)
            elif isinstance(value, list) and len(value) == 6 and key != 'positions':
                section[key] = [value[0]] * n
            elif isinstance(value, list) and len(value) == 18:
                section[key] = value[:3] * n

    for node in ('plant_simulator', 'fat_controller', 'dafc_controller'):
        resize(doc[node]['ros__parameters'])
    offsets = [0.3 if i % 2 == 0 else -0.3 for i in range(n)]
    plant = doc['plant_simulator']['ros__parameters']
    plant['robot']['urdf'] = str(urdf)
    plant['initial']['positions'] = offsets
    plant['integration_substeps'] = 8  # its chattering tip joints excite the stiff modes
    traj = {'publish_period': H}
    for name, offset in zip(names, offsets):
        traj[name] = {
            'offset': offset,
            'sine_amplitudes': [-0.2],
            'sine_periods': [5.0],
            'sine_phases': [0.0],
            'step_size': 0.0,
            'step_time': 0.0,
        }
    doc['trajectory_generator']['ros__parameters'] = traj
    path = Path(folder) / f'chain_{tag}.yaml'
    path.write_text(yaml.safe_dump(doc, default_flow_style=None))
    config = ExperimentConfig.from_files([path])
    drives = drives_for(config.nodes[PLANT_NODE], config.nodes[TRAJECTORY_NODE], family)
    plant['motor'] = {k: [float(x) for x in drives[k]] for k in MOTOR_FIELDS}
    path.write_text(yaml.safe_dump(doc, default_flow_style=None))
    return path


def with_urdf_robot(params, urdf, folder):
    """A shipped parameter file with its robot read from its URDF in urdf/ (the same robot)."""
    doc = yaml.safe_load((PARAMS / params).read_text())
    doc['plant_simulator']['ros__parameters']['robot'] = {
        'model': 'urdf',
        'urdf': str(REPO / 'urdf' / urdf),
        'gravity': [0.0, 0.0, -9.81],
    }
    path = Path(folder) / f'{Path(params).stem}_urdf.yaml'
    path.write_text(yaml.safe_dump(doc, default_flow_style=None))
    return path


class ReferencePlant(FJEDRPlant):
    """The same plant, each period integrated by LSODA at rtol 1e-10 from the sample's state, with
    the voltage held: the reference a closed loop is judged by."""

    def actuate_and_advance(self, t, x, u, h):
        v = self.actuate(t, u)
        return v, zero_order_hold_reference(lambda tau, y, _: self.rhs(t + tau, y, v), x, [v], h)[
            -1
        ]


def reference_run(config, seconds):
    """The FAT closed loop on the reference plant (its controller sees the reference's states)."""
    p = config.nodes[PLANT_NODE]
    plant = build_plant(p)
    plant.__class__ = ReferencePlant  # the same parameters, integrated the other way
    return run_experiment(config, 'fat', seconds, plant=plant)[0]


def core_costs(config, seconds, repeat=3):
    """The best of `repeat` FAT closed-loop runs on each path, taken in turn (so that a slow
    spell of the machine falls on both): seconds per step with an arm's compiled period and on
    the Python path (FJEDR_NATIVE=0), and the compiled path's run."""
    best = {'1': np.inf, '0': np.inf}
    result = None
    for _ in range(repeat):
        for path in ('0', '1'):
            os.environ['FJEDR_NATIVE'] = path
            started = time.perf_counter()
            run, _, _ = run_experiment(config, 'fat', seconds)
            best[path] = min(best[path], time.perf_counter() - started)
            result = run if path == '1' else result
    os.environ.pop('FJEDR_NATIVE')
    steps = seconds / H + 1
    return best['1'] / steps, best['0'] / steps, result


def graph_cost(path, seconds, folder, label):
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--json',
            '--params',
            str(path),
            '--controller',
            'fat',
            '--scenario',
            'nominal',
            '--duration',
            str(seconds),
            '--no-record',
            '--out',
            str(Path(folder) / f'out_{label}'),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=True,
    )
    rate = float(re.findall(r'\(\s*([0-9.]+)x real time\)', p.stderr)[-1])
    return H / rate


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    parser.add_argument('--seconds', type=float, default=30.0)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix='fjedr-scaling-'))
    robots = [
        ('single link (analytic)', 1, PARAMS / 'single_link.yaml'),
        ('single link (URDF)', 1, with_urdf_robot('single_link.yaml', 'single_link.urdf', folder)),
        ('2-link arm (URDF)', 2, with_urdf_robot('two_link.yaml', 'two_link.urdf', folder)),
        ('UR5e (URDF)', 6, PARAMS / 'ur5e.yaml'),
        ('12-joint chain (URDF, generated)', 12, chain_params(12, folder)),
        (
            '12-joint chain, its springs at 30 Hz',
            12,
            chain_params(12, folder, DriveFamily(coupling_frequency=30.0)),
        ),
    ]
    machine = (
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}'
    )
    columns = [
        'robot',
        'joints',
        'core per step (us)',
        'core, x real time',
        'the same on the Python path (us, x real time)',
        'integrator',
        'max difference of q from the reference, closed loop (rad)',
        'the same, open loop over 1 s (rad)',
        'integrator remade (share of steps)',
        'graph per step, lock-step (us)',
        'graph, x real time',
        'FAT max \\|e\\| over 15-30 s, worst joint (rad)',
        'largest command (V)',
    ]
    lines = [
        f'{machine}, 2 cores, {args.seconds:g} s FAT runs (the core: best of 3 on each path, '
        'taken in turn), one lock-step graph run each',
        '',
        '| ' + ' | '.join(columns) + ' |',
        '|---|' + '---:|' * (len(columns) - 1),
    ]
    for row, (label, n, path) in enumerate(robots):
        config = ExperimentConfig.from_files([path])
        per_step, python_per_step, result = core_costs(config, args.seconds)
        closed = reference_run(config, args.seconds)
        gap = float(np.max(np.abs(closed.q - result.q)))
        # the core's voltages replayed open loop: an arm's unstable poses (a raised upper arm) grow
        # any difference from there, so this is shown for the first second
        plant = build_plant(config.nodes[PLANT_NODE])
        second = int(round(1.0 / H))
        open_loop = zero_order_hold_reference(plant.rhs, result.states[0], result.v[:second], H)
        open_gap = float(np.max(np.abs(open_loop[:, :n] - result.states[: second + 1, :n])))
        replay = build_plant(config.nodes[PLANT_NODE])
        x = result.states[0]
        for k, u in enumerate(result.u[:-1]):
            x = replay.advance(k * H, x, u, H)
        remade = replay.refreshes / (len(result.u) - 1)
        # the 30 Hz chain's graph carries the same messages as the 60 Hz chain's: not timed again
        graph = None if '30 Hz' in label else graph_cost(path, args.seconds, folder, f'run{row}')
        worst = max(
            result.indexes(config.nodes[PLANT_NODE]['u_max'], H, (15.0, 30.0))['max_abs_e']
        )
        cells = [
            label,
            n,
            f'{per_step * 1e6:.0f}',
            f'{H / per_step:.0f}',
            f'{python_per_step * 1e6:.0f}, {H / python_per_step:.0f}',
            plant.integrator.split(' (')[0],
            f'{gap:.1e}',
            f'{open_gap:.1e}',
            f'{remade:.2f}',
            '—' if graph is None else f'{graph * 1e6:.0f}',
            '—' if graph is None else f'{H / graph:.1f}',
            f'{worst:.3g}',
            f'{np.abs(result.u).max():.0f}',
        ]
        lines.append('| ' + ' | '.join(map(str, cells)) + ' |')
        print(lines[-1], flush=True)
    lines += [
        '',
        'The last row is the same chain with its springs at 30 Hz instead of the rule\'s 60 Hz: '
        'inside the 100 Hz loop\'s band, where the FAT does not track its distal joints (a large '
        'max |e|, commands far beyond u_max, chattering against the limits) and its closed loop '
        "amplifies any difference; the open-loop column is then the integrator's own accuracy. "
        'Its commands pass the plant node\'s command_limit (1000 V): the node applies them '
        'saturated, as the amplifier and the batch simulator do, and counts them (the run is '
        'marked); its graph carries the same messages as the 60 Hz chain\'s, so it is not timed '
        'again.',
        '',
        'The reference integrates the plant with LSODA (rtol 1e-10, atol 1e-12) from sample to '
        "sample, each period with its voltage held, in the same closed loop: the FAT sees the "
        "reference's state and its voltage is held over the period, as in the core. Replayed open "
        "loop with the core's voltages, an arm in an unstable pose (a raised upper arm) grows any "
        'difference exponentially, so that comparison is shown over the first second only. An '
        "arm's integrator is made anew, from one eigendecomposition of A, when D(q) has moved so "
        'far from the D it was made for that the stiffness left to its explicit stages passes '
        "the parameter integration_refresh (docs/design.md). The 12-joint chain's URDF is written "
        "by this "
        'script (chain_urdf): links of 0.1 m, 0.5 kg to 0.16 kg, 8 integrator steps per period, '
        "and the UR5e file's integration_refresh and integration_refresh_limit. The Python path "
        "column is the same closed loop with FJEDR_NATIVE=0: the same steps, each stage's ABA "
        'and products called from Python (docs/design.md, "An arm\'s period, compiled").',
    ]
    publish(lines, args.write, 'Scaling with the number of joints', 'scaling.py')


if __name__ == '__main__':
    main()

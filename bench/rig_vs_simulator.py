"""The paper's experiment through hardware_bridge and the device emulator, against the simulator.

    python bench/rig_vs_simulator.py [--write docs/rig_vs_simulator.md]

Side by side in one run: the disturbed experiment for both controllers through
`fjedr-experiment --rig emulator` (real time, the error measured through the emulated ADC) and on
the core (the lock-step graph equals it), with each index's difference; the core again with the
emulator's ADC (its resolution and noise as the simulator's sensor), which isolates what the
quantization alone does; the run replayed (fjedr_ros/rig/replay.py: the emulated board driven at
the run's own instants, the controller computed anew), which the run must equal, so that the
difference from the simulator is the machine's timing; and the bridge's own latency line (from
the joint state to the duty sent) and missed samples.
"""
import argparse
import json
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
    from fjedr_ros.core.simulation import run_experiment
    from fjedr_ros.rig.replay import replay
    out = Path(tempfile.mkdtemp(prefix='fjedr-rig-'))
    p = subprocess.run([sys.executable, '-m', 'fjedr_ros.cli.experiment', '--json', '--rig', 'emulator', '--scenario', 'disturbance',
                        '--out', str(out)], capture_output=True, text=True, cwd=REPO)
    if p.returncode not in (0, 3):  # 3: a degraded run, said below with its reasons
        sys.exit(f'fjedr-experiment exited {p.returncode}: {p.stderr[-2000:]}')
    result = json.loads(p.stdout.strip().splitlines()[-1])
    rig = result['results']['disturbance']
    degraded = {r['controller']: r['degraded'] for r in result['runs']}
    config = ExperimentConfig.from_files([REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {'disturbance.kind': 'step'}})
    lines = [f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, 2 cores; '
             'disturbed experiment, 30 s, one run each', '',
             '| controller | index | simulator | bridge + emulator | difference | simulator with the ADC | '
             'difference | the run replayed | rig - replay |', '|---|---|---:|---:|---:|---:|---:|---:|---:|']
    emulator = ExperimentConfig.from_files([REPO / 'params' / f for f in ('single_link.yaml', 'rig.yaml',
                                                                           'rig_emulator.yaml')]).nodes['rig_emulator']
    count = emulator['joint_pot.rad_per_count'][0]
    adc = ExperimentConfig.from_files([REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {
        'disturbance.kind': 'step', 'sensor.position_resolution': count,
        'sensor.position_noise': emulator['adc_noise'] * count}})
    notes = []
    for controller in ('fat', 'dafc'):
        _, sim, _ = run_experiment(config, controller, 30.0)
        _, sim_adc, _ = run_experiment(adc, controller, 30.0)
        run_dir = out / 'logs' / f'disturbance_{controller}'
        files = [REPO / 'params' / f for f in ('single_link.yaml', 'rig.yaml',
                                               'rig_emulator.yaml')]
        _, replayed = replay(run_dir, out / 'bags' / f'disturbance_{controller}',
                             [*files, run_dir / 'launcher_overrides.yaml'], controller)
        for index in ('max_abs_e', 'rms_e'):
            a, b = sim[index][0], rig[controller][index][0]
            c, d = sim_adc[index][0], replayed[index][0]
            lines.append(f'| {controller} | {index} (rad) | {a:.5f} | {b:.5f} | {100 * (b - a) / a:+.2f} % | '
                         f'{c:.5f} | {100 * (c - a) / a:+.2f} % | {d:.5f} | {b - d:.1e} rad |')
        log = (out / 'logs' / f'disturbance_{controller}' / 'hardware_bridge.log').read_text()
        finished = re.search(r'finished at t = .*?\((.*?)\)', log).group(1)
        timing = re.search(r'timing: (latency [^;]*)', log).group(1)
        reasons = degraded.get(controller)
        said = f'; degraded: {"; ".join(reasons)}' if reasons else ''
        notes.append(f'- {controller}: {finished}; {timing}{said}')
    publish(lines + [''] + notes, args.write, 'Through the bridge and the emulator, against the simulator',
            'rig_vs_simulator.py')


if __name__ == '__main__':
    main()

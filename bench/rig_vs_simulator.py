"""The paper's experiment through hardware_bridge and the device emulator, against the simulator.

    python bench/rig_vs_simulator.py [--write docs/rig_vs_simulator.md]
    python bench/rig_vs_simulator.py --rig firmware [--write docs/rig_vs_firmware.md]

Side by side in one run: the disturbed experiment for both controllers through
`fjedr-experiment --rig emulator` (real time, the error measured through the emulated ADC) and on
the core (the lock-step graph equals it), with each index's difference; the core again with the
emulator's ADC (its resolution and noise as the simulator's sensor), which isolates what the
quantization alone does; the run replayed (fjedr_ros/rig/replay.py: the emulated board driven at
the run's own instants, the controller computed anew), which the run must equal, so that the
difference from the simulator is the machine's timing; and the bridge's own latency line (from
the joint state to the duty sent) and missed samples. With --rig firmware the board is the
reference firmware on simavr, and the simulator's ADC is the firmware's oversampled 12-bit
reading; that run has no replay (the chip took its bytes at the wall clock's instants).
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


RIG_FILES = {
    'emulator': ('single_link.yaml', 'rig.yaml', 'rig_emulator.yaml'),
    'firmware': ('single_link.yaml', 'rig.yaml', 'rig_firmware.yaml'),
}
TITLES = {
    'emulator': 'Through the bridge and the emulator, against the simulator',
    'firmware': 'Through the bridge and the reference firmware on simavr, against the simulator',
}


def adc_of(rig):
    """The simulator's sensor with the rig's ADC: (rad per count, noise in rad), and how it was
    had."""
    from fjedr_ros.core.config import BRIDGE_NODE, ExperimentConfig

    nodes = ExperimentConfig.from_files([REPO / 'params' / f for f in RIG_FILES[rig]]).nodes
    if rig == 'emulator':
        e = nodes['rig_emulator']
        count = e['joint_pot.rad_per_count'][0]
        return count, e['adc_noise'] * count
    # the firmware's 12-bit reading is 4 x the mean of 16 10-bit conversions, each with the wiper's
    # noise: its standard deviation is that of one conversion in 10-bit codes
    f = nodes['rig_firmware']
    codes = f['analog_noise'] * 1023 / f['reference_volts']
    count = nodes[BRIDGE_NODE]['calibration.joint_gain'][0]
    return count, codes * count


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rig', choices=sorted(RIG_FILES), default='emulator')
    parser.add_argument('--write', metavar='FILE')
    args = parser.parse_args()
    from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
    from fjedr_ros.core.simulation import run_experiment
    from fjedr_ros.rig.replay import replay

    out = Path(tempfile.mkdtemp(prefix='fjedr-rig-'))
    command = [
        sys.executable,
        '-m',
        'fjedr_ros.cli.experiment',
        '--json',
        '--rig',
        args.rig,
        '--scenario',
        'disturbance',
        '--out',
        str(out),
    ]
    if args.rig == 'firmware':
        subprocess.run(['make', '-C', str(REPO / 'firmware')], check=True, capture_output=True)
        command += ['--firmware', str(REPO / 'firmware' / 'build')]
    p = subprocess.run(command, capture_output=True, text=True, cwd=REPO)
    if p.returncode not in (0, 3):  # 3: a degraded run, said below with its reasons
        sys.exit(f'fjedr-experiment exited {p.returncode}: {p.stderr[-2000:]}')
    result = json.loads(p.stdout.strip().splitlines()[-1])
    rig = result['results']['disturbance']
    degraded = {r['controller']: r['degraded'] for r in result['runs']}
    config = ExperimentConfig.from_files(
        [REPO / 'params' / 'single_link.yaml'], {PLANT_NODE: {'disturbance.kind': 'step'}}
    )
    count, noise = adc_of(args.rig)
    replayed_columns = (
        args.rig == 'emulator'
    )  # the firmware's run is not replayable: simavr's bytes came at wall-clock instants
    header = (
        f'| controller | index | simulator | bridge + {args.rig} | difference | simulator with '
        'the ADC | '
        'difference |' + (' the run replayed | rig - replay |' if replayed_columns else '')
    )
    lines = [
        f'{platform.machine()}, Python {platform.python_version()}, {time.strftime("%Y-%m-%d")}, '
        '2 cores; '
        'disturbed experiment, 30 s, one run each; the ADC in the simulator: '
        f'{count:.6g} rad per count, noise {noise:.3g} rad',
        '',
        header,
        '|---|---|---:|---:|---:|---:|---:|' + ('---:|---:|' if replayed_columns else ''),
    ]
    adc = ExperimentConfig.from_files(
        [REPO / 'params' / 'single_link.yaml'],
        {
            PLANT_NODE: {
                'disturbance.kind': 'step',
                'sensor.position_resolution': count,
                'sensor.position_noise': noise,
            }
        },
    )
    notes = []
    for controller in ('fat', 'dafc'):
        _, sim, _ = run_experiment(config, controller, 30.0)
        _, sim_adc, _ = run_experiment(adc, controller, 30.0)
        run_dir = out / 'logs' / f'disturbance_{controller}'
        if replayed_columns:
            files = [REPO / 'params' / f for f in RIG_FILES[args.rig]]
            _, replayed = replay(
                run_dir,
                out / 'bags' / f'disturbance_{controller}',
                [*files, run_dir / 'launcher_overrides.yaml'],
                controller,
            )
        for index in ('max_abs_e', 'rms_e'):
            a, b = sim[index][0], rig[controller][index][0]
            c = sim_adc[index][0]
            row = (
                f'| {controller} | {index} (rad) | {a:.5f} | {b:.5f} | {100 * (b - a) / a:+.2f} % '
                '| '
                f'{c:.5f} | {100 * (c - a) / a:+.2f} % |'
            )
            if replayed_columns:
                d = replayed[index][0]
                row += f' {d:.5f} | {b - d:.1e} rad |'
            lines.append(row)
        log = (out / 'logs' / f'disturbance_{controller}' / 'hardware_bridge.log').read_text()
        finished = re.search(r'finished at t = .*?\((.*?)\)', log).group(1)
        timing = re.search(r'timing: (latency [^;]*)', log).group(1)
        reasons = degraded.get(controller)
        said = f'; degraded: {"; ".join(reasons)}' if reasons else ''
        notes.append(f'- {controller}: {finished}; {timing}{said}')
    publish(lines + [''] + notes, args.write, TITLES[args.rig], 'rig_vs_simulator.py')


if __name__ == '__main__':
    main()

"""Each joint's drive by the rule of fjedr_ros/core/drive_sizing.py, for a parameter file's arm.

    python tools/size_drives.py params/ur5e.yaml [--write]

Prints the plant's motor section (and what it gives: the voltage -> acceleration gain's range over
the reference, the holding voltage); --write puts the section into the file in place of its own.
"""

import argparse
import re
import sys
from pathlib import Path

from fjedr_ros.core.config import PLANT_NODE, TRAJECTORY_NODE, ExperimentConfig
from fjedr_ros.core.drive_sizing import drives_for
from fjedr_ros.core.plant import MOTOR_FIELDS


def yaml_float(x, digits):
    """x as YAML reads a float: with a point in its mantissa (PyYAML reads 2e-05 as a string)."""
    text = format(float(x), f'.{digits}g')
    mantissa, e, exponent = text.partition('e')
    return (mantissa if '.' in mantissa else mantissa + '.0') + e + exponent


def motor_section(drives):
    def values(name):
        digits = 16 if name == 'gear_ratio' else 6  # r exactly 1/30, as the other files have it
        return ', '.join(yaml_float(x, digits) for x in drives[name])

    return [f'      {name}: [{values(name)}]' for name in MOTOR_FIELDS]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('params')
    parser.add_argument(
        '--write', action='store_true', help='replace the motor section of the file'
    )
    args = parser.parse_args()
    config = ExperimentConfig.from_files([args.params])
    drives = drives_for(config.nodes[PLANT_NODE], config.nodes[TRAJECTORY_NODE])
    section = motor_section(drives)
    for name in ('gain_min', 'gain_max', 'holding_voltage', 'inertia_min', 'inertia_max'):
        print(f'# {name}: ' + ', '.join(f'{x:.4g}' for x in drives[name]), file=sys.stderr)
    if not args.write:
        print('\n'.join(section))
        return
    path = Path(args.params)
    text = path.read_text()
    block = re.compile(r'(^    motor:[^\n]*\n)((?:      \w+: [^\n]*\n)+)', re.M)
    if not block.search(text):
        sys.exit(f'{path}: no motor section to replace')
    path.write_text(block.sub(lambda m: m.group(1) + '\n'.join(section) + '\n', text, count=1))
    print(f'wrote the motor section of {path}')


if __name__ == '__main__':
    main()

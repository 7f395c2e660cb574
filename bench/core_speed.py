"""Core simulation speed: simulated seconds per wall second for the 30 s experiment.

    python bench/core_speed.py [--repeat 3]

Side by side in one run: the closed loop on the core (plant + controller + sensor, each
controller), and the plant alone integrated two ways over the same voltages: the core's
exponential integrator and scipy's LSODA at the tolerance that gives the same accuracy
(1e-6 rad against a tight reference), and the core's general integrator path beside the low-rank
one the single link takes. Issue 6's target is 200x real time for one single-link run.
"""

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig
from fjedr_ros.core.builders import build_plant
from fjedr_ros.core.simulation import run_experiment

from benchlib import publish  # noqa: E402

PARAMS = Path(__file__).resolve().parent.parent / 'params' / 'single_link.yaml'
H, DURATION = 0.01, 30.0


def lsoda(plant, x0, voltages, rtol, atol):
    x, out = x0, [x0]
    for k, v in enumerate(voltages):
        x = solve_ivp(
            lambda t, y: plant.rhs(t, y, v),
            (k * H, (k + 1) * H),
            x,
            method='LSODA',
            rtol=rtol,
            atol=atol,
        ).y[:, -1]
        out.append(x)
    return np.array(out)


def best_of(repeat, fn):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return min(times), value


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--write', metavar='FILE', help='also write the lines as Markdown')
    args = parser.parse_args()
    lines = [
        f'{platform.machine()}, {platform.python_version()}, {time.strftime("%Y-%m-%d")}, 2 cores',
        '',
    ]

    def say(text):
        lines.append(f'- {text}')

    config = ExperimentConfig.from_files([PARAMS], {PLANT_NODE: {'disturbance.kind': 'step'}})
    say(f'{DURATION:g} s experiment, h = {H * 1e3:g} ms, best of {args.repeat}')
    for kind in ('dafc', 'fat'):
        wall, (result, _, _) = best_of(args.repeat, lambda: run_experiment(config, kind, DURATION))
        say(f'closed loop, {kind}: {wall:.3f} s wall = {DURATION / wall:.0f}x real time')
    plant = build_plant(config.nodes[PLANT_NODE])
    # the core holds the commands (its amplifier applies sat(u - phi)); LSODA gets the applied
    # voltages
    commands, voltages, x0 = result.u[:-1], result.v[:-1], result.states[0]

    def core():
        x, out = x0, [x0]
        for k, u in enumerate(commands):
            x = plant.advance(k * H, x, u, H)
            out.append(x)
        return np.array(out)

    core_wall, core_x = best_of(args.repeat, core)
    plant.low_rank = False  # the general path: ETDRK4 with N = rhs - A x, as for an arm
    general_wall, general_x = best_of(args.repeat, core)
    plant.low_rank = True
    reference = lsoda(plant, x0, voltages, 1e-11, 1e-13)
    core_err = np.max(np.abs(core_x[:, 0] - reference[:, 0]))
    say(
        'plant alone (the amplifier\'s limiter included), exponential integrator: '
        f'{core_wall:.3f} s = {DURATION / core_wall:.0f}x real time, '
        f'max error {core_err:.1e} rad'
    )
    say(
        'plant alone, the same integrator on the general path (N = rhs - A x every stage): '
        f'{general_wall:.3f} s = '
        f'{DURATION / general_wall:.0f}x real time; the low-rank path is '
        f'{general_wall / core_wall:.1f}x faster '
        f'and differs from it by {np.max(np.abs(general_x - core_x)):.1e}'
    )
    for rtol in (1e-6, 1e-8):
        wall, x = best_of(1, lambda: lsoda(plant, x0, voltages, rtol, rtol * 1e-2))
        err = np.max(np.abs(x[:, 0] - reference[:, 0]))
        say(
            f'plant alone, LSODA rtol {rtol:g}: {wall:.3f} s = {DURATION / wall:.0f}x real time, '
            f'max error {err:.1e} rad; the exponential integrator is {wall / core_wall:.0f}x '
            'faster'
        )
    publish(lines, args.write, 'Core simulation speed', 'core_speed.py')


if __name__ == '__main__':
    main()

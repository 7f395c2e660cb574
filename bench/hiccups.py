"""A hiccup of the controller's process in real time, and what the loop does after it.

    python bench/hiccups.py [--write docs/hiccups.md]

The single link's 30 s FAT run in real time (fjedr-experiment), its controller's process stopped
(SIGSTOP, then SIGCONT; test/hiccup.py) for 0.1, 0.3 and 1 s once the plant's clock passes 10 s,
nominal and with the paper's 60 V step at 15 s; and for 1 s at 17 s, while the FAT holds the
step. Side by side in one run, each case twice, and the core's model of the same stop
(core/hiccup.py) adapting on, frozen over the hold, and frozen 0.5 s longer:
- before: the nearest the shipped options come to the old behaviour: a command beyond
  command_limit gives 0 V (command_limit_action: cut) and the FAT adapts on through the hold
  (adaptation_during_hold: continue);
- after: the defaults: every finite command saturated, no adaptation over a held interval nor
  over the 0.5 s after it (hold_recovery).
For each: max |e| over the last 10 s (and 25-30 s) against the same run without a pause, the
largest |u|, commands beyond the limit, the stale-command hold and the exit status.
"""

import argparse
import os
import platform
import sys
import tempfile
from pathlib import Path

from benchlib import publish  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'test'))
sys.path.insert(0, str(REPO))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
import graph  # noqa: E402,F401  (a ROS domain of this process's own, as a test run's)
from hiccup import SINGLE_LINK, max_abs_error, paused_run  # noqa: E402

import numpy as np  # noqa: E402

from fjedr_ros.core.config import PLANT_NODE, ExperimentConfig  # noqa: E402
from fjedr_ros.core.hiccup import paused_loop  # noqa: E402

CASES = (
    ('nominal', 10.0, 0.1),
    ('nominal', 10.0, 0.3),
    ('nominal', 10.0, 1.0),
    ('disturbance', 10.0, 0.1),
    ('disturbance', 10.0, 0.3),
    ('disturbance', 10.0, 1.0),
    ('disturbance', 17.0, 1.0),
)
BEFORE = (
    'fat_controller:\n  ros__parameters:\n    adaptation_during_hold: continue\n'
    'plant_simulator:\n  ros__parameters:\n    command_limit_action: cut\n'
)


def figures(folder, scenario, at, pause, params):
    r = paused_run(folder, pause, scenario, at=at, params=params)
    run = r.run()
    return {
        'last10': max_abs_error(run, 20.0, 30.0),
        'last5': max_abs_error(run, 25.0, 30.0),
        'u': float(abs(run.u).max()),
        'beyond': run.health.commands_beyond_limit,
        'held': run.health.stale_seconds,
        'episodes': run.health.stale_episodes,
        'status': r.returncode,
    }


def model_ratios(scenario, at, pause):
    """The core model's max |e| over 20-30 s against its run without the stop: adapting on,
    frozen over the hold, and frozen 0.5 s longer."""
    config = ExperimentConfig.from_files(
        [SINGLE_LINK],
        {PLANT_NODE: {'disturbance.kind': 'step' if scenario != 'nominal' else 'none'}},
    )

    def after(t, e):
        return float(np.max(np.abs(e[t >= 20.0 - 1e-9])))

    clean = after(*paused_loop(config, 'fat', at, 0.0, freeze=False))
    return [
        after(*paused_loop(config, 'fat', at, pause, freeze, recovery)) / clean
        for freeze, recovery in ((False, 0.0), (True, 0.0), (True, 0.5))
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', metavar='FILE', help='also write the page (docs/hiccups.md)')
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix='fjedr_hiccups_'))
    before_file = work / 'before.yaml'
    before_file.write_text(BEFORE, encoding='utf-8')
    clean = {s: figures(work / f'clean_{s}', s, 10.0, 0.0, ()) for s in ('nominal', 'disturbance')}
    lines = [
        f'Machine: {platform.machine()}, {os.cpu_count()} cores; ROS domain {graph.DOMAIN_ID}. '
        'Each real-time cell: one 30 s FAT run of the single link through fjedr-experiment, its '
        'controller stopped by SIGSTOP/SIGCONT once the plant\'s clock passed the instant given. '
        'The model: the same stop in the core\'s closed loop (core/hiccup.py), deterministic. '
        'max |e| over 20-30 s, in rad, and as a ratio to the same run without the stop.',
        '',
        'Without a stop (real time): '
        + '; '.join(
            f'{s}: max |e| 20-30 s {c["last10"]:.4f} rad, largest |u| {c["u"]:.0f} V'
            for s, c in clean.items()
        ),
        '',
        '| scenario | stop at | stop | real time, before | after | ratio, before | after | '
        'model: adapting on | frozen over the hold | and 0.5 s after | largest \\|u\\|, before | '
        'after | beyond the limit, before | after | 0 V held, s (episodes), after | exit, after |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for scenario, at, pause in CASES:
        tag = f'{scenario}_{at:g}_{pause:g}'
        b = figures(work / f'before_{tag}', scenario, at, pause, (before_file,))
        a = figures(work / f'after_{tag}', scenario, at, pause, ())
        c = clean[scenario]
        model = model_ratios(scenario, at, pause)
        cells = [
            scenario,
            f'{at:g} s',
            f'{pause:g} s',
            f'{b["last10"]:.4f}',
            f'{a["last10"]:.4f}',
            f'{b["last10"] / c["last10"]:.2f}x',
            f'{a["last10"] / c["last10"]:.2f}x',
            *(f'{r:.2f}x' for r in model),
            f'{b["u"]:.0f} V',
            f'{a["u"]:.0f} V',
            b['beyond'],
            a['beyond'],
            f'{a["held"]:.2f} ({a["episodes"]})',
            a['status'],
        ]
        lines.append('| ' + ' | '.join(map(str, cells)) + ' |')
        print(lines[-1], flush=True)
    lines += [
        '',
        '"Before" is not the old code but the shipped opt-ins nearest to it: a command beyond '
        'command_limit cut to 0 V (command_limit_action: cut) and the adaptation going on through '
        'the hold (adaptation_during_hold: continue). "After" is the defaults: every finite '
        'command saturated, no adaptation over a held interval nor over the hold_recovery '
        '(0.5 s) after it. The old code also fed 0 V through the limiter during a hold, -12 V '
        'under the '
        'command-entry step; a hold now applies 0 V. The runaway seen on main (commands of '
        '1,782-8,046 V refused, 0 V held again, the link 46.7 rad off, exit status 0) fed on '
        'the refusal, each refused command another 0 V; with every finite command saturated that '
        'loop is gone, and the largest command above stays far below the limit.',
        '',
        'Why the 0.5 s after a hold: the error then is the hold\'s own transient, which the '
        'FAT\'s PD part settles in about 0.4 s. Learned from, it kicks the Fourier estimate '
        'away, and the error 10 s later decays at the slow pace of adaptation (the model\'s '
        'nominal 1 s row: '
        'frozen only over the hold against frozen 0.5 s longer). A stop at 17 s, while the FAT '
        'holds the 60 V step, is still being recovered from at 20 s, inside the window.',
        '',
        'Each run ends with exit status 3: it was degraded (the hold), and says so '
        '(README, "Exit statuses"). `test_hiccups.py` asserts the real-time 0.3 s row and every '
        'model row at 10 s.',
    ]
    publish(lines, args.write, 'A hiccup of the controller in real time', 'hiccups.py')


if __name__ == '__main__':
    main()

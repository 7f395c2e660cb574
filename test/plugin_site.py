"""A plug-in package installed outside the venv, for the tests and the fault report:
PYTHONPATH=<its site folder> then registers it, and nothing is left to uninstall."""

import shutil
import subprocess
import sys
from pathlib import Path
from typing import List, Sequence

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / 'examples' / 'fjedr_smc'
FAULTY = REPO / 'test' / 'plugins' / 'fjedr_faulty'


def install_plugin(source: Path, target: Path) -> Path:
    """pip-install `source` into `target`/site (from a copy of it, so that the build leaves
    nothing in the checkout); returns the site folder."""
    copy = target / 'src'
    shutil.copytree(source, copy)
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'pip',
            'install',
            '--quiet',
            '--disable-pip-version-check',
            '--no-deps',
            '--no-build-isolation',
            '--target',
            str(target / 'site'),
            str(copy),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if p.returncode != 0:
        raise RuntimeError(f'{source} did not install: {p.stderr[-2000:]}')
    return target / 'site'


def faulty_params(path: Path, fault: str, fault_from: float) -> Path:
    """The faulty plug-in's parameter file at `path`: the PD's gains of the single link, and
    `fault` (test/plugins/fjedr_faulty) from `fault_from` s on."""
    path.write_text(
        'faulty_controller:\n  ros__parameters:\n    gamma_p: [150.0]\n    gamma_d: [24.45]\n'
        f'    fault: {fault}\n    fault_from: {fault_from}\n',
        encoding='utf-8',
    )
    return path


def faulty_experiment(out: Path, params: Sequence[Path], *options: str) -> List[str]:
    """fjedr-experiment's arguments for a 5 s nominal run of the faulty plug-in into `out`,
    with `options` (e.g. --timing realtime) and the parameter files."""
    files = [arg for p in params for arg in ('--params', str(p))]
    return [
        '--controller',
        'faulty',
        '--scenario',
        'nominal',
        *options,
        '--duration',
        '5',
        '--out',
        str(out),
        *files,
    ]

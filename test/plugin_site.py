"""A plug-in package installed outside the venv, for the tests and the fault report:
PYTHONPATH=<its site folder> then registers it, and nothing is left to uninstall."""

import shutil
import subprocess
import sys
from pathlib import Path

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

"""Build msg_defs/ (the fjedr_msgs interface package) with ament_cmake + rosidl into a venv.

    python tools/build_interfaces.py            # into the venv of this Python

The Jazzy wheels' exported CMake files name the include folders of the machine that built them;
they are rewritten to this venv's Python and numpy include folders first, or CMake stops with
"includes non-existent path". Files that `cmake --install` lays down are not tracked by pip: the
Makefile rebuilds when the venv is recreated.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy

REPO = Path(__file__).resolve().parent.parent
SOURCE = REPO / 'msg_defs'
FOREIGN_PYTHON_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
FOREIGN_NUMPY_INCLUDE = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'


def fix_exported_include_paths(prefix):
    ours = {
        FOREIGN_PYTHON_INCLUDE: sysconfig.get_paths()['include'],
        FOREIGN_NUMPY_INCLUDE: numpy.get_include(),
    }
    fixed = 0
    for path in (prefix / 'share').rglob('*.cmake'):
        text = path.read_text(encoding='utf-8', errors='surrogateescape')
        if any(k in text for k in ours):
            for foreign, local in ours.items():
                text = text.replace(foreign, local)
            path.write_text(text, encoding='utf-8', errors='surrogateescape')
            fixed += 1
    return fixed


def main():
    prefix = Path(sys.prefix)
    if prefix == Path(sys.base_prefix):
        sys.exit('build_interfaces: run this with the virtual environment\'s Python')
    cmake = shutil.which('cmake')
    if cmake is None:
        sys.exit('build_interfaces: cmake (>= 3.22) is needed: apt-get install cmake')
    fixed = fix_exported_include_paths(prefix)
    build = REPO / 'build' / 'msg_defs'
    if build.exists():
        shutil.rmtree(build)
    env = dict(
        os.environ,
        AMENT_PREFIX_PATH=str(prefix),
        CMAKE_PREFIX_PATH=str(prefix),
        PATH=f'{prefix / "bin"}{os.pathsep}{os.environ.get("PATH", "")}',
    )
    run = lambda *args: subprocess.run(args, check=True, env=env, stdout=subprocess.DEVNULL)  # noqa: E731
    print(
        f'build_interfaces: {fixed} CMake file(s) pointed at this venv; building fjedr_msgs',
        flush=True,
    )
    run(
        cmake,
        '-S',
        str(SOURCE),
        '-B',
        str(build),
        f'-DCMAKE_INSTALL_PREFIX={prefix}',
        f'-DCMAKE_PREFIX_PATH={prefix}',
        f'-DPython3_EXECUTABLE={sys.executable}',
        '-DBUILD_TESTING=OFF',
        '-DCMAKE_BUILD_TYPE=Release',
    )
    run(cmake, '--build', str(build), '--parallel', str(os.cpu_count() or 2))
    run(cmake, '--install', str(build))
    shutil.rmtree(REPO / 'build', ignore_errors=True)
    print(f'build_interfaces: fjedr_msgs installed into {prefix}')


if __name__ == '__main__':
    main()

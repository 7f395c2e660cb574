"""Building arm_period.cpp into a shared library, once per source, flags and Pinocchio.

The headers are those Pinocchio was installed with: its cmeel prefix for the PyPI wheels (with
cmeel-eigen's Eigen, requirements.txt), or the ROS prefix of a Debian install (Eigen from
/usr/include/eigen3). The defines are those Pinocchio's CMake config exports to its users
(pinocchioTargets.cmake): its joint variant needs Boost.MPL's longer lists.
"""

import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import List, Optional, Tuple

from ..errors import NativeBuildError

__all__ = ['SOURCE', 'cache_dir', 'compile_flags', 'library_path', 'build']

SOURCE = Path(__file__).with_name('arm_period.cpp')

# what pinocchio::pinocchio_default's INTERFACE_COMPILE_DEFINITIONS are, and the build's own
DEFINES = [
    'BOOST_MPL_LIMIT_LIST_SIZE=30',
    'BOOST_MPL_LIMIT_VECTOR_SIZE=30',
    'BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS',
    'BOOST_FUSION_INVOKE_MAX_ARITY=12',
    # the algorithms' instances for double come from libpinocchio_default, as for its users
    'PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION',
    'NDEBUG',
]
OPTIMISATION = ['-O2', '-std=c++17', '-fPIC', '-shared']
BUILD_TIMEOUT = 1800.0  # s: Pinocchio's templates take a minute of one core, more on a busy one


def cache_dir() -> Path:
    """Where built libraries are kept: FJEDR_NATIVE_CACHE, else the user's cache."""
    explicit = os.environ.get('FJEDR_NATIVE_CACHE')
    if explicit:
        return Path(explicit)
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'fjedr_ros'


def _pinocchio_prefix() -> Tuple[Path, str]:
    """The install prefix of the Pinocchio Python imports, and its version."""
    try:
        import pinocchio  # type: ignore[import-untyped]
    except ImportError as exc:
        raise NativeBuildError(f'Pinocchio cannot be imported: {exc}') from None
    # <prefix>/lib/pythonX.Y/site-packages/pinocchio/__init__.py
    return Path(pinocchio.__file__).resolve().parents[4], str(pinocchio.__version__)


def compile_flags() -> Tuple[str, List[str], List[str]]:
    """The compiler, its arguments before the source and those after it (the libraries), or
    NativeBuildError naming what is missing."""
    compiler = shutil.which(os.environ.get('CXX', 'c++'))
    if compiler is None:
        raise NativeBuildError(
            f"no C++ compiler ('{os.environ.get('CXX', 'c++')}' is not on PATH; Debian: g++)"
        )
    prefix, _ = _pinocchio_prefix()
    if not (prefix / 'include' / 'pinocchio' / 'multibody.hpp').is_file():
        raise NativeBuildError(f"Pinocchio's headers are not under {prefix / 'include'}")
    eigen = next(
        (
            d
            for d in (prefix / 'include' / 'eigen3', Path('/usr/include/eigen3'))
            if (d / 'Eigen' / 'Core').is_file()
        ),
        None,
    )
    if eigen is None:
        raise NativeBuildError(
            f"Eigen's headers are in neither {prefix / 'include' / 'eigen3'} nor "
            '/usr/include/eigen3 (pip: cmeel-eigen, as requirements.txt pins; Debian: '
            'libeigen3-dev)'
        )
    lib = prefix / 'lib'
    flags = OPTIMISATION + [f'-D{d}' for d in DEFINES]
    flags += ['-I', str(eigen), '-I', str(prefix / 'include')]
    libraries = [
        '-L',
        str(lib),
        f'-Wl,-rpath,{lib}',
        '-lpinocchio_default',
        '-lboost_serialization',
    ]
    return compiler, flags, libraries


def _compiler_version(compiler: str) -> str:
    out = subprocess.run([compiler, '--version'], capture_output=True, text=True, timeout=60)
    return out.stdout.splitlines()[0] if out.stdout else compiler


def library_path(compiler: str, args: List[str]) -> Path:
    """The cached library for this source, compiler, flags and Pinocchio."""
    _, version = _pinocchio_prefix()
    key = hashlib.sha256()
    for part in (SOURCE.read_bytes(), _compiler_version(compiler).encode(), version.encode()):
        key.update(part)
        key.update(b'\0')
    key.update(' '.join(args).encode())
    return cache_dir() / f'arm_period-{key.hexdigest()[:16]}.so'


def build(log: Optional[List[str]] = None) -> Path:
    """The library, built now if no process has built it before (one build at a time: the
    others wait for it on a lock, then load it)."""
    compiler, flags, libraries = compile_flags()
    target = library_path(compiler, flags + libraries)
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix('.lock'), 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if target.is_file():  # another process built it while this one waited
            return target
        fd, partial = tempfile.mkstemp(dir=target.parent, suffix='.so.partial')
        os.close(fd)
        command = [compiler, *flags, str(SOURCE), '-o', partial, *libraries]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.unlink(partial)
            raise NativeBuildError(f'{SOURCE.name} did not compile in {BUILD_TIMEOUT:.0f} s')
        if done.returncode != 0:
            os.unlink(partial)
            first = next((ln for ln in done.stderr.splitlines() if 'error' in ln), done.stderr)
            raise NativeBuildError(f'{SOURCE.name} does not compile: {first[-500:]}')
        os.replace(partial, target)  # whole, or not there: a reader never loads half a file
        if log is not None:
            log.append(' '.join(command))
    return target

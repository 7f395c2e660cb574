"""Where a command writes, checked before it computes: a folder it can make and write in, a file
whose folder is there. A path it cannot use is a ParameterError naming the option (`--out`,
`--csv`, ...), so that no run is computed for results that could not be kept."""

import os
from pathlib import Path
from typing import Union

from .errors import ParameterError

__all__ = ['output_folder', 'output_file']

PathLike = Union[str, 'os.PathLike[str]']


def output_folder(path: PathLike, option: str) -> Path:
    """The folder `path`, made with its parents if need be."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ParameterError(option, f'is {folder}, which is not a folder: name a folder')
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # /proc, a read-only file system, a file on the way
        raise ParameterError(
            option,
            f'is {folder}: no folder can be made there ({exc.strerror or exc}); choose another',
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ParameterError(option, f'is {folder}: the folder is not writable; choose another')
    return folder


def output_file(path: PathLike, option: str) -> Path:
    """The file `path`: not a folder, in a folder that is there and writable (not made: a typo in
    a file's folder is said, not made into a tree)."""
    file = Path(path)
    if file.is_dir():
        raise ParameterError(option, f'is {file}, a folder: name a file')
    parent = file.parent
    if not parent.is_dir():
        raise ParameterError(option, f'is {file}: its folder {parent} does not exist')
    if not os.access(parent, os.W_OK | os.X_OK) or (
        file.exists() and not os.access(file, os.W_OK)
    ):
        raise ParameterError(option, f'is {file}: it cannot be written there; choose another')
    return file

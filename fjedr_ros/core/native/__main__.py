"""python -m fjedr_ros.core.native: build the compiled arm period now (make venv does), and say
where it is, or why an arm's plant will take the Python path."""

import sys
from typing import List, Optional

from ..errors import NativeBuildError
from .build import build

__all__ = ['main']


def main(argv: Optional[List[str]] = None) -> int:
    del argv  # no options: the cache is FJEDR_NATIVE_CACHE, else the user's cache
    try:
        path = build()
    except NativeBuildError as exc:
        print(f'fjedr_ros.core.native: {exc}; arms take the Python path', file=sys.stderr)
        return 1
    print(f'fjedr_ros.core.native: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

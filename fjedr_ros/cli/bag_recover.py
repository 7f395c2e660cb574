"""fjedr-bag-recover: rebuild a bag whose recorder was killed (SIGKILL) from its journal.

fjedr-bag-recover BAG [--storage mcap|sqlite3]
"""

import argparse
import sys
from typing import List, Optional

from ..recording.journal import recover


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog='fjedr-bag-recover',
        description='Rebuild a bag whose recorder was killed (SIGKILL) from its journal.',
    )
    parser.add_argument('bag')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    args = parser.parse_args(argv)
    try:
        done = recover(args.bag, args.storage)
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        print(f'fjedr-bag-recover: error: {exc}', file=sys.stderr)
        return 2
    print(
        f'fjedr-bag-recover: {args.bag} rebuilt with {done.written} messages; '
        f'the broken files are in {args.bag}.partial'
    )
    if done.complete:
        return 0
    print(
        f'fjedr-bag-recover: the journal was damaged: {done.skipped_bytes} bytes skipped in '
        f'{done.damaged_stretches} stretch(es); {done.orphans} message(s) of a topic whose '
        'record was in the damage left out; every valid record after the damage was recovered',
        file=sys.stderr,
    )
    return 1


if __name__ == '__main__':
    sys.exit(main())

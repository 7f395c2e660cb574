"""fjedr-bag-recover: rebuild a bag whose recorder was killed (SIGKILL) from its journal.

fjedr-bag-recover BAG [--storage mcap|sqlite3]
"""

import argparse
import sys
from typing import List, Optional

from ..journal import recover


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog='fjedr-bag-recover',
        description='Rebuild a bag whose recorder was killed (SIGKILL) from its journal.',
    )
    parser.add_argument('bag')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    args = parser.parse_args(argv)
    try:
        count = recover(args.bag, args.storage)
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        print(f'fjedr-bag-recover: error: {exc}', file=sys.stderr)
        return 2
    print(
        f'fjedr-bag-recover: {args.bag} rebuilt with {count} messages; the broken files are in '
        f'{args.bag}.partial'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())

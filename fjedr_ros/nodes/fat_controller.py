"""fat_controller: the FAT controller node (see controller.py)."""

import sys

from .controller import main_for

main = main_for('fat')

if __name__ == '__main__':
    sys.exit(main())

"""dafc_controller: the DAFC controller node (see controller.py)."""

import sys

from .controller import main_for

main = main_for('dafc')

if __name__ == '__main__':
    sys.exit(main())

"""``python -m gym_transfer ...``: the same command line as ``gym-transfer`` (see :mod:`gym_transfer.cli`)."""

import sys

from gym_transfer.cli import main

if __name__ == "__main__":
    sys.exit(main())

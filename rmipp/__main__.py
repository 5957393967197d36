"""``python -m rmipp``: the same command line as the ``rmipp`` script."""

import sys

from rmipp.sim.commands.cli import main

if __name__ == "__main__":
    sys.exit(main())

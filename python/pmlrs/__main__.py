"""``python -m pmlrs``: the ``pmlrs`` command line (see :mod:`pmlrs.cli`)."""

import sys

from pmlrs.cli import main

if __name__ == "__main__":
    sys.exit(main())

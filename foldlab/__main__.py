"""``python -m foldlab``: the same as the ``foldlab`` command."""

import sys

from foldlab.cli import main

if __name__ == "__main__":
    sys.exit(main())

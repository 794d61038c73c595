"""``python -m pamid``: the command line (:mod:`pamid.cli`)."""

import sys

from pamid.cli import main

if __name__ == "__main__":
    sys.exit(main())

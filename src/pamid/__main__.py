"""``python -m pamid``: the command line (:mod:`pamid.cli`)."""

import os
import signal
import sys

if __name__ == "__main__":
    # quiet from the first instant: Ctrl-C while the program starts is one line, exit code 130
    signal.signal(signal.SIGINT, lambda signum, frame: (os.write(2, b"interrupted\n"), os._exit(130)))
    from pamid.cli import main

    sys.exit(main())

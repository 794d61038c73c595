"""``python -m pamid``: the command line (:mod:`pamid.cli`)."""

from pamid.cli import main

if __name__ == "__main__":
    main()

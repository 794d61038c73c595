"""``python -m pamid.cli``: the command line."""

from pamid.cli.app import main

if __name__ == "__main__":  # pragma: no cover
    main()

"""The ``pamid`` command line: a thin typer layer over :mod:`pamid.api`.

Each command (:mod:`pamid.cli.app`) parses its options, calls one library function and
prints (:mod:`pamid.cli.console`). Any :class:`~pamid.errors.PamidError` becomes one line on
stderr and exit code 1 (:mod:`pamid.cli.errors`). With ``--json`` a command prints one JSON
object on stdout instead of its tables and lines; ``-v`` (``-vv``) shows the library's
logging on stderr.
"""

from pamid.cli.app import app, main
from pamid.cli.console import _done_fraction, _generation_label

__all__ = ["app", "main", "_done_fraction", "_generation_label"]

"""pamid: identification and control of pneumatic-artificial-muscle robot arms.

The library API (usable from a notebook)::

    import pamid
    result = pamid.identify("configs/quickstart.yaml")
    result.params, result.fitness, result.metrics, result.history

Units: parameters in the paper's units (kg mm^2, mm, ...), errors in the config's fitness
units (deg, kPa by default), SI inside.
"""

import _signal  # the C module: `signal` imports enum, long enough for a Ctrl-C to land in it
import os as _os
import sys as _sys


def _launched_as_program() -> bool:
    """True when this process is the ``pamid`` command (the console script or
    ``python -m pamid``), not a library user's program."""
    argv = list(getattr(_sys, "orig_argv", None) or _sys.argv)
    for i, a in enumerate(argv[:4]):
        if a == "-m" and i + 1 < len(argv) and argv[i + 1] in ("pamid", "pamid.cli"):
            return True
        if i and _os.path.basename(a) == "pamid":
            return True
    return False


def _early_interrupt(signum, frame):  # noqa: ARG001 - a signal handler's signature
    """Ctrl-C while the command starts (imports, before a command runs): one line, exit 130."""
    try:
        _os.write(2, b"interrupted\n")
    finally:
        _os._exit(130)


if _launched_as_program() and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
    # the first line of pamid that runs: from here a Ctrl-C prints no traceback
    _signal.signal(_signal.SIGINT, _early_interrupt)

if _launched_as_program():  # before numpy, numba and matplotlib load: their settings and caches
    from pamid.environment import prepare as _prepare

    _prepare()

from pamid._version import __version__  # noqa: E402
from pamid.errors import PamidError  # noqa: E402

__all__ = ["identify", "simulate", "synth", "load_config", "PamidError", "__version__"]


def __getattr__(name):  # lazy: importing pamid stays cheap (no numba compile, no pandas)
    if name in (
        "identify",
        "simulate",
        "synth",
        "control",
        "tune_controller",
        "build_problem",
        "load_params",
        "IdentificationResult",
        "SimulationResult",
    ):
        from pamid import api

        return getattr(api, name)
    if name == "load_config":
        from pamid.config import load_config

        return load_config
    raise AttributeError(f"module 'pamid' has no attribute {name!r}")

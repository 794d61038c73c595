"""The process's environment, checked and made safe before numba and matplotlib load.

The ``pamid`` command calls :func:`prepare` as its first step (from :mod:`pamid`'s
``__init__``, before numpy, numba or matplotlib is imported) and :func:`check` when a
command starts. Between them:

- Settings pamid cannot run with are refused, each in one line that names the variable and
  the values that work: ``NUMBA_NUM_THREADS`` that is not a whole number >= 1,
  ``NUMBA_THREADING_LAYER`` that numba does not know or that is not installed (``tbb``),
  ``NUMBA_DISABLE_JIT`` (pamid's kernels need the compiler), ``NUMBA_OPT`` outside 0-3 and
  ``max``, an address-space limit (``ulimit -v``) too small to load the compiler and the
  numerical libraries (they crash or spin rather than fail cleanly below it).
- Settings that only change how things are shown are tolerated, with one ``warning:`` line:
  a ``MPLBACKEND`` that matplotlib does not know (pamid writes its plots to files with Agg
  whatever the backend), an ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` /
  ``MKL_NUM_THREADS`` that is not a list of positive whole numbers (dropped: the OpenMP
  runtime would print its own complaint on stderr).
- The caches get a writable place: numba's compiled-kernel cache (``NUMBA_CACHE_DIR``) and
  matplotlib's font cache (``MPLCONFIGDIR``). Where the default places (the installation's
  ``__pycache__``, ``~/.cache``, ``~/.config``) cannot be written (no ``HOME``, ``HOME`` a
  file, a read-only ``HOME`` or installation), a temporary folder is used instead and
  removed at exit; for the kernel cache this is said once (every run then compiles again).
- Standard streams: a closed stdin, stdout or stderr is reopened on ``os.devnull`` (so no
  file that pamid opens takes its number), and text that the terminal's encoding cannot
  show is written with backslash escapes rather than failing (``PYTHONIOENCODING=ascii``).

A library user's process is left as it is: only the command prepares its environment.
"""

from __future__ import annotations

import os
import sys

__all__ = ["prepare", "check", "refusals", "THREADING_LAYERS", "MIN_ADDRESS_SPACE_MB", "notes"]

#: the values of NUMBA_THREADING_LAYER that numba knows
THREADING_LAYERS = ("default", "safe", "forksafe", "threadsafe", "tbb", "omp", "workqueue")
#: the address space (``ulimit -v``) pamid needs at least, in MiB, before its per-core part
MIN_ADDRESS_SPACE_MB = 1024
#: and per CPU core (the numerical libraries' per-thread buffers)
ADDRESS_SPACE_PER_CPU_MB = 64
#: matplotlib's built-in backends (lower case); ``module://...`` names a backend module
_MPL_BACKENDS = frozenset(
    "gtk3agg gtk3cairo gtk4agg gtk4cairo macosx nbagg notebook qtagg qtcairo qt5agg qt5cairo tkagg "
    "tkcairo webagg wx wxagg wxcairo agg cairo pdf pgf ps svg template".split()
)
#: thread-count variables of the OpenMP and BLAS runtimes (comma-separated positive whole numbers)
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

_prepared = False
_notes: list[str] = []
_temporary: list[str] = []


def notes() -> list[str]:
    """The notes :func:`prepare` made (each is shown once, by :func:`check`)."""
    return list(_notes)


def _shown(value: str) -> str:
    from pamid.errors import shown

    return shown(value, 40)


def _std_streams() -> None:
    """Reopen a closed fd 0, 1 or 2 on the null device, and let stdout and stderr write what
    their encoding cannot hold as backslash escapes."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                new = os.open(os.devnull, os.O_RDWR)
            except OSError:  # pragma: no cover - no null device
                continue
            if new != fd:  # pragma: no cover - fds are reopened in order, so this one is taken
                continue
    if sys.stdout is None:  # Python started without fd 1: write to the null device opened on it
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115 - lives as long as the process
    if sys.stderr is None:
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115 - lives as long as the process
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # pragma: no cover - a stream that cannot be changed
                pass


def _thread_vars() -> None:
    for name in _THREAD_VARS:
        value = os.environ.get(name)
        if value is None:
            continue
        parts = value.strip().split(",")
        if value.strip() and all(p.strip().isascii() and p.strip().isdigit() and int(p) >= 1 for p in parts):
            continue
        del os.environ[name]
        if value.strip():
            _notes.append(
                f"{name}={_shown(value)} is not a positive whole number (or a comma-separated list of them): "
                f"ignored (pamid's threads are simulator.threads and NUMBA_NUM_THREADS)"
            )


def _matplotlib() -> None:
    value = os.environ.get("MPLBACKEND")
    if value is None:
        return
    name = value.strip()
    if name.lower() in _MPL_BACKENDS or name.startswith("module://"):
        return
    os.environ["MPLBACKEND"] = "agg"
    if name:
        _notes.append(
            f"MPLBACKEND={_shown(value)} is not a matplotlib backend: pamid writes its plots to files "
            "with Agg (unset MPLBACKEND, or give one such as agg)"
        )


def _writable(folder: str) -> bool:
    """Whether files can be made in ``folder``, or in the nearest existing folder above it
    where ``folder`` does not exist yet (tried, not judged from permission bits: root and
    read-only mounts)."""
    import tempfile

    path = os.path.abspath(folder)
    while not os.path.exists(path):
        parent = os.path.dirname(path)
        if parent == path:
            return False
        path = parent
    if not os.path.isdir(path):
        return False
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _home() -> str | None:
    """The home folder, where it is an existing folder given by an absolute path."""
    try:
        home = os.path.expanduser("~")
    except (KeyError, RuntimeError):  # pragma: no cover - no user entry
        return None
    if not home or home == "~" or not os.path.isabs(home) or not os.path.isdir(home):
        return None
    return home


def _xdg(name: str, fallback: str) -> str | None:
    value = os.environ.get(name, "")
    if value and os.path.isabs(value):
        return value
    home = _home()
    return None if home is None else os.path.join(home, fallback)


def _temporary_dir(prefix: str) -> str | None:
    """A new folder that is removed when the process exits, or None where none can be made."""
    import atexit
    import shutil
    import tempfile

    for base in (None, "/dev/shm", "/tmp", "/var/tmp"):
        try:
            path = tempfile.mkdtemp(prefix=prefix, dir=base)
        except OSError:
            continue
        _temporary.append(path)
        atexit.register(shutil.rmtree, path, True)
        return path
    return None


def _matplotlib_dirs() -> None:
    """matplotlib's config and cache folders writable, or a temporary MPLCONFIGDIR (quietly:
    the cache only saves the font list, rebuilt in a second)."""
    given = os.environ.get("MPLCONFIGDIR")
    if given:
        if os.path.isabs(given) and _writable(given):
            return
    else:
        config, cache = _xdg("XDG_CONFIG_HOME", ".config"), _xdg("XDG_CACHE_HOME", ".cache")
        if (
            config
            and cache
            and _writable(os.path.join(config, "matplotlib"))
            and _writable(os.path.join(cache, "matplotlib"))
        ):
            return
    path = _temporary_dir("pamid-matplotlib-")
    if path is not None:
        os.environ["MPLCONFIGDIR"] = path


def _numba_cache() -> None:
    """numba's kernel cache in a writable place: NUMBA_CACHE_DIR as given, else pamid's own
    ``__pycache__`` folders, else the user's cache folder (numba's own order); where none of
    them can be written, a temporary folder, said once."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        if os.path.isabs(given) and _writable(given):
            return
        why = f"NUMBA_CACHE_DIR={_shown(given)} is not a writable folder"
    else:
        package = os.path.dirname(os.path.abspath(__file__))
        if all(_writable(os.path.join(package, sub, "__pycache__")) for sub in ("sim", "control", "models")):
            return
        cache = _xdg("XDG_CACHE_HOME", ".cache")
        if cache is not None and _writable(os.path.join(cache, "numba")):
            return
        why = "neither pamid's installation nor the user's cache folder (~/.cache) can be written"
    path = _temporary_dir("pamid-numba-")
    if path is None:
        return  # check() refuses the run: no writable folder at all
    os.environ["NUMBA_CACHE_DIR"] = path
    _notes.append(
        f"the compiled-kernel cache has no writable place ({why}): kernels are compiled into a temporary "
        "folder, removed at exit, so each run compiles them again (set NUMBA_CACHE_DIR to a writable folder "
        "to keep them)"
    )


def prepare() -> None:
    """Make the process's environment safe for pamid (see the module's description): once,
    before numpy, numba or matplotlib is imported. Never raises; what it cannot fix
    :func:`check` refuses."""
    global _prepared
    if _prepared:
        return
    _prepared = True
    for name in ("NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", "NUMBA_OPT", "NUMBA_DISABLE_JIT", "NUMBA_CACHE_DIR"):
        if os.environ.get(name, None) is not None and not os.environ[name].strip():
            del os.environ[name]  # an empty variable is an unset one (numba would warn about it)
    for step in (_std_streams, _thread_vars, _matplotlib, _matplotlib_dirs, _numba_cache):
        try:
            step()
        except Exception:  # pragma: no cover - a step must never stop the command
            pass


def _threading_layer_missing(layer: str) -> str | None:
    """What is missing for ``layer``, or None where numba can load it (imports numba's
    thread pools, which load their libraries; nothing is compiled)."""

    def loads(module: str) -> bool:
        import importlib

        try:
            importlib.import_module(module)
        except Exception:  # ImportError, OSError: the library is not installed
            return False
        return True

    needs = {
        "tbb": ("numba.np.ufunc.tbbpool",),
        "omp": ("numba.np.ufunc.omppool",),
        "safe": ("numba.np.ufunc.tbbpool",),
        "forksafe": ("numba.np.ufunc.tbbpool", "numba.np.ufunc.omppool"),
        "threadsafe": ("numba.np.ufunc.tbbpool", "numba.np.ufunc.omppool"),
    }.get(layer)
    if needs is None or any(loads(m) for m in needs):
        return None
    return "Intel TBB (pip install tbb)" if needs[0].endswith("tbbpool") and len(needs) == 1 else "TBB or OpenMP"


def _layers_here() -> list[str]:
    """The threading layers this installation can load (workqueue always)."""
    return ["default", "workqueue"] + [n for n in ("omp", "tbb") if _threading_layer_missing(n) is None]


def _address_space_mb() -> float | None:
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY or soft < 0 else soft / 2**20


def refusals() -> list:
    """The settings pamid cannot run with, each a :class:`~pamid.errors.ConfigError` (empty
    when the environment is fine)."""
    from pamid.errors import ConfigError

    out = []
    env = os.environ
    limit = _address_space_mb()
    need = MIN_ADDRESS_SPACE_MB + ADDRESS_SPACE_PER_CPU_MB * (os.cpu_count() or 1)
    if limit is not None and limit < need:
        out.append(
            ConfigError(
                f"out of memory: the address-space limit (ulimit -v) is {limit:,.0f} MiB, below the "
                f"{need:,} MiB that numba's compiler and the numerical libraries need to load on "
                f"{os.cpu_count() or 1} cores",
                where="ulimit -v",
                hint=f"raise it (ulimit -v {need * 1024}) or remove it (ulimit -v unlimited)",
            )
        )
    value = env.get("NUMBA_NUM_THREADS")
    if value is not None:
        text = value.strip()
        if not (text.isascii() and text.isdigit() and 1 <= int(text) <= 65536):
            out.append(
                ConfigError(
                    f"NUMBA_NUM_THREADS={_shown(value)} is not a whole number of threads from 1 to 65536",
                    where="environment variable NUMBA_NUM_THREADS",
                    hint=f"unset it (numba then uses every core, {os.cpu_count() or 1} here) or give e.g. "
                    "NUMBA_NUM_THREADS=2; simulator.threads sets pamid's threads per run",
                )
            )
    value = env.get("NUMBA_DISABLE_JIT")
    if value is not None and value.strip() not in ("", "0"):
        out.append(
            ConfigError(
                f"NUMBA_DISABLE_JIT={_shown(value)}: pamid's simulation kernels need numba's compiler",
                where="environment variable NUMBA_DISABLE_JIT",
                hint="unset it or set NUMBA_DISABLE_JIT=0",
            )
        )
    value = env.get("NUMBA_OPT")
    if value is not None and value.strip().lower() not in ("0", "1", "2", "3", "max"):
        out.append(
            ConfigError(
                f"NUMBA_OPT={_shown(value)} is not an optimisation level",
                where="environment variable NUMBA_OPT",
                hint="give 0, 1, 2, 3 or max, or unset it (numba's default, 3)",
            )
        )
    value = env.get("NUMBA_THREADING_LAYER")
    if value is not None:
        layer = value.strip().lower()
        if layer not in THREADING_LAYERS:
            out.append(
                ConfigError(
                    f"NUMBA_THREADING_LAYER={_shown(value)} is not a numba threading layer",
                    where="environment variable NUMBA_THREADING_LAYER",
                    hint=f"give one of {', '.join(THREADING_LAYERS)}, or unset it (default)",
                )
            )
        elif not out and (missing := _threading_layer_missing(layer)) is not None:
            out.append(
                ConfigError(
                    f"NUMBA_THREADING_LAYER={layer} needs {missing}, which is not installed",
                    where="environment variable NUMBA_THREADING_LAYER",
                    hint=f"install it, or give one that this installation has ({', '.join(_layers_here())}), "
                    "or unset it",
                )
            )
    if env.get("NUMBA_CACHE_DIR") is None or not _writable(env["NUMBA_CACHE_DIR"]):
        package = os.path.dirname(os.path.abspath(__file__))
        cache = _xdg("XDG_CACHE_HOME", ".cache")
        if not _writable(os.path.join(package, "sim", "__pycache__")) and not (
            cache is not None and _writable(os.path.join(cache, "numba"))
        ):
            out.append(
                ConfigError(
                    "no writable folder for the compiled-kernel cache: the installation, the user's cache "
                    "folder and the temporary folders are all read-only",
                    where="environment variable NUMBA_CACHE_DIR",
                    hint="set NUMBA_CACHE_DIR to a writable folder",
                )
            )
    return out


def check() -> None:
    """Refuse the environment's settings that pamid cannot run with, and show :func:`prepare`'s
    notes once, each as a :class:`~pamid.errors.PamidWarning` (the CLI prints it as one
    ``warning:`` line).

    Raises
    ------
    ConfigError
        The first refused setting (see :func:`refusals`).
    """
    import warnings

    from pamid.errors import PamidWarning

    prepare()
    problems = refusals()
    if problems:
        raise problems[0]
    while _notes:
        warnings.warn(PamidWarning(_notes.pop(0)), stacklevel=2)

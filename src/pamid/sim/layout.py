"""The SIMD layout of the compiled simulators, chosen for the CPU they run on.

Three numbers decide how the replay kernel (:mod:`pamid.sim.replay`) and the closed loop
(:mod:`pamid.control.loop`) use a CPU's vector units, and none of them changes a result: a
lane's arithmetic is the same whatever its position, its block's width or the vector
width (no reassociation, no reduction across lanes; ``tests/sim/test_layout.py`` and
``tests/sim/test_replay.py`` check it bit for bit).

``lanes``
    The most candidates in one block of the lane kernels (64: their states and constants
    fit a 32-48 KB L1 data cache).
``vector_bits``
    The register width LLVM is asked to prefer in the kernels (the function attribute
    ``"prefer-vector-width"``, :func:`wide_vectors`): LLVM tunes AVX-512 CPUs to prefer
    256-bit vectors unless told otherwise. ``0`` leaves LLVM's choice.
``vector_lanes``
    The vectorisation factor the loop vectoriser is made to use for the kernels' lane
    loops, in float64 lanes (``0``: LLVM's cost model picks). With AVX2 the cost model picks
    4 (one 256-bit register); 8, two registers per operation, gives the out-of-order core
    two independent chains to overlap with the long latencies of the derivative's
    divisions and square roots. It is LLVM's ``-force-vector-width``, set only while
    pamid's kernels compile (under numba's compiler lock) and reset afterwards, so the
    user's other numba functions keep LLVM's defaults.

Two more settings, left at LLVM's defaults by :func:`host_layout` and set by the closed
loop on the CPUs where they were measured (:func:`pamid.control.loop.loop_layout`):

``vector_interleave``
    How many vector iterations of a lane loop LLVM interleaves into one
    (``-force-vector-interleave``; ``0``: LLVM's choice): several independent copies of the
    same vector operations, which give the out-of-order core independent chains without
    changing the vector width.
``machine_scheduler``
    Whether LLVM's machine instruction scheduler runs (``-enable-misched``; ``True``: its
    default). With interleaved lane loops it made the closed loop slower on an AVX2 CPU
    (the numbers in :data:`pamid.control.loop.LOOP_MEASURED`).

Neither changes an operation or its operands, only how many of them one loop iteration
holds and their order, so a lane's numbers are the same.

The table :data:`MEASURED` holds what was measured per instruction set
(docs/performance.md, "On an AVX2 CPU"); a CPU of another kind gets LLVM's defaults. The
environment variables ``PAMID_LANES``, ``PAMID_VECTOR_BITS`` and ``PAMID_VECTOR_LANES``
override each number (``benchmarks/layout.py`` measures the candidates on a machine and
prints the line to set). The layout is part of the kernels' cache key, so a change
compiles them again instead of loading code built for another layout.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import os
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass

from numba import types
from numba.extending import intrinsic, overload

from pamid.errors import ConfigError

_log = logging.getLogger(__name__)

__all__ = [
    "Layout",
    "MEASURED",
    "host_layout",
    "layout_for",
    "isa_of",
    "compile_for",
    "LaidOut",
    "wide_vectors",
    "cpu_model",
]


@dataclass(frozen=True)
class Layout:
    """How the compiled simulators lay candidates out on one CPU (see the module docstring).

    Attributes
    ----------
    isa : str
        ``"avx512"``, ``"avx2"`` or ``"other"`` (the widest x86 vector extension found).
    cpu : str
        LLVM's name of the host CPU (``"znver3"``, ``"skylake-avx512"``, ...).
    lanes : int
        Most candidates per block (a multiple of 8, 8 to 256).
    vector_bits : int
        ``"prefer-vector-width"`` of the kernels in bits (0: not set).
    vector_lanes : int
        Forced vectorisation factor in float64 lanes (0: LLVM's cost model).
    source : str
        Where the numbers come from: ``"measured"``, ``"default"`` (an instruction set not
        measured) or the overriding environment variables.
    vector_interleave : int
        Vector iterations of a lane loop interleaved into one (0: LLVM's choice).
    machine_scheduler : bool
        Whether LLVM's machine instruction scheduler runs (True: LLVM's default).
    """

    isa: str
    cpu: str
    lanes: int
    vector_bits: int
    vector_lanes: int
    source: str
    vector_interleave: int = 0
    machine_scheduler: bool = True

    @property
    def key(self) -> str:
        """What of the layout changes compiled code (part of the kernels' cache keys)."""
        key = f"lanes{self.lanes}-bits{self.vector_bits}-vf{self.vector_lanes}"
        if self.vector_interleave:
            key += f"-ic{self.vector_interleave}"
        if not self.machine_scheduler:
            key += "-nomisched"
        return key

    def describe(self) -> str:
        """One line: ``avx2 (znver3): 64 lanes a block, 8 float64 lanes a vector operation, ...``."""
        vf = f"{self.vector_lanes} float64 lanes a vector operation" if self.vector_lanes else "LLVM's vector width"
        bits = f"prefer {self.vector_bits}-bit registers" if self.vector_bits else "LLVM's preferred registers"
        more = f", {self.vector_interleave} vector iterations interleaved" if self.vector_interleave else ""
        more += "" if self.machine_scheduler else ", no machine scheduler"
        return f"{self.isa} ({self.cpu}): {self.lanes} lanes a block, {vf}, {bits}{more} [{self.source}]"


#: the layout measured best per instruction set: ``isa -> (lanes, vector_bits, vector_lanes)``.
#: avx512: 2-core Intel Xeon VM, 512-bit preference 8-12 % faster than 256 at 64 lanes, 16
#: lanes 20 % slower than 64. avx2: 2-core AMD EPYC (znver3) VM, a forced factor of 8 about
#: 30 % faster than the cost model's 4, 16 slower than 8, 32 and 128 lanes within the noise
#: of 64 (docs/performance.md, "On an AVX2 CPU").
MEASURED: dict[str, tuple[int, int, int]] = {
    "avx512": (64, 512, 0),
    "avx2": (64, 256, 8),
}

#: what an instruction set not in :data:`MEASURED` gets: LLVM's own choices, 64 lanes
DEFAULT: tuple[int, int, int] = (64, 0, 0)

_ENV = {"lanes": "PAMID_LANES", "vector_bits": "PAMID_VECTOR_BITS", "vector_lanes": "PAMID_VECTOR_LANES"}
_WHAT = {
    "lanes": "number of lanes a block",
    "vector_bits": "register width in bits",
    "vector_lanes": "vectorisation factor",
}
_ALLOWED = {
    "lanes": tuple(range(8, 257, 8)),
    "vector_bits": (0, 128, 256, 512),
    "vector_lanes": (0, 1, 2, 4, 8, 16, 32),
}


def isa_of(features: Mapping[str, bool]) -> str:
    """The widest vector extension among LLVM's host CPU ``features``:
    ``"avx512"`` (AVX-512 F), ``"avx2"`` or ``"other"``."""
    if features.get("avx512f"):
        return "avx512"
    if features.get("avx2"):
        return "avx2"
    return "other"


def _parse(name: str, text: str) -> int:
    env = _ENV[name]
    allowed = _ALLOWED[name]
    try:
        value = int(text.strip())
    except ValueError:
        value = None
    if value not in allowed:
        shown = "a multiple of 8 from 8 to 256" if name == "lanes" else ", ".join(map(str, allowed))
        raise ConfigError(
            f"{env}={text!r} is not a valid {_WHAT[name]}",
            where=f"environment variable {env}",
            hint=f"use {shown}, or unset it for the measured layout",
        )
    return value


def layout_for(features: Mapping[str, bool], cpu: str = "", environ: Mapping[str, str] | None = None) -> Layout:
    """The layout for a CPU with LLVM feature map ``features`` and name ``cpu``, with the
    overrides of ``environ`` (``os.environ`` when None)."""
    environ = os.environ if environ is None else environ
    isa = isa_of(features)
    lanes, bits, vf = MEASURED.get(isa, DEFAULT)
    source = "measured" if isa in MEASURED else "default"
    chosen = {"lanes": lanes, "vector_bits": bits, "vector_lanes": vf}
    overridden = []
    for name, env in _ENV.items():
        text = environ.get(env)
        if text is not None and text.strip() != "":
            chosen[name] = _parse(name, text)
            overridden.append(env)
    if overridden:
        source = "set by " + ", ".join(overridden)
    return Layout(
        isa=isa,
        cpu=cpu or "unknown",
        source=source,
        lanes=chosen["lanes"],
        vector_bits=chosen["vector_bits"],
        vector_lanes=chosen["vector_lanes"],
    )


def cpu_model() -> str:
    """The CPU's model name as the operating system reports it (``/proc/cpuinfo``'s
    ``model name``; elsewhere the platform's processor string), for benchmark reports."""
    import platform
    from pathlib import Path

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.lru_cache(maxsize=1)
def host_layout() -> Layout:
    """The layout for this process's CPU (LLVM's host features, the environment read once)."""
    import llvmlite.binding as llvm

    try:
        features = dict(llvm.get_host_cpu_features())
    except RuntimeError:  # LLVM cannot read them on this host
        features = {}
    return layout_for(features, llvm.get_host_cpu_name())


def compile_for(dispatcher, args, layout: Layout | None = None) -> None:
    """Compile ``dispatcher`` for the types of ``args`` (or load it from numba's cache) with
    the layout's forced vectorisation factor, interleave count and machine scheduler, unless
    that signature is compiled already.

    LLVM's ``-force-vector-width``, ``-force-vector-interleave`` and ``-enable-misched`` are
    process-wide options: they are set under numba's compiler lock, so no other compilation
    sees them, and reset to LLVM's defaults (0, 0 and true) afterwards; the last two only
    where the layout sets them. Across processes, one signature is compiled by one process at
    a time (:func:`_compile_lock`): the others then load it from numba's cache.
    """
    layout = host_layout() if layout is None else layout
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig in dispatcher.overloads:
        return
    import llvmlite.binding as llvm
    from numba.core.compiler_lock import global_compiler_lock

    with _compile_lock(dispatcher, sig), global_compiler_lock, _without_llvm_remarks():
        if sig in dispatcher.overloads:  # another thread compiled it meanwhile
            return
        if COMPILE_NOTICES and is_cached(dispatcher, sig) is False:
            for notice in list(COMPILE_NOTICES):
                notice(getattr(dispatcher, "__name__", "kernel"))
        llvm.set_option("pamid", f"-force-vector-width={layout.vector_lanes}")
        if layout.vector_interleave:
            llvm.set_option("pamid", f"-force-vector-interleave={layout.vector_interleave}")
        if not layout.machine_scheduler:
            llvm.set_option("pamid", "-enable-misched=false")
        try:
            dispatcher.compile(sig)
        finally:
            llvm.set_option("pamid", "-force-vector-width=0")
            if layout.vector_interleave:
                llvm.set_option("pamid", "-force-vector-interleave=0")
            if not layout.machine_scheduler:
                llvm.set_option("pamid", "-enable-misched=true")


#: called as ``notice(kernel_name)`` before a kernel that numba's cache does not hold is
#: compiled (the command line says it once: the first compile takes tens of seconds)
COMPILE_NOTICES: list = []


def is_cached(dispatcher, sig) -> bool | None:
    """Whether numba's disk cache holds ``dispatcher``'s compiled ``sig`` (its index lists it);
    None where that cannot be told (no cache, another numba)."""
    cache = getattr(dispatcher, "_cache", None)
    try:
        key = cache._index_key(sig, dispatcher.targetctx.codegen())  # type: ignore[union-attr]
        return key in cache._cache_file._load_index()  # type: ignore[union-attr]
    except Exception:  # numba's private cache API: no notice rather than an error
        return None


#: lock files this process holds open (closed in a forked child, which must not keep them)
_HELD_LOCKS: set[int] = set()


def _close_held_locks() -> None:  # pragma: no cover - runs in a forked child
    for fd in list(_HELD_LOCKS):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD_LOCKS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_locks)


#: the longest wait for another process's compile lock (s); then this process compiles too
LOCK_WAIT_S = 900.0


@contextlib.contextmanager
def _file_lock(path: str, wait_s: float | None = None):
    """An exclusive ``flock`` on ``path`` (created if missing) while the block runs; no lock
    where the file cannot be opened or the file system refuses locks (some NFS, Lustre and
    FUSE mounts), so that a lock never stops a kernel from compiling. A lock still held by
    another process after ``wait_s`` seconds (default :data:`LOCK_WAIT_S`; a process stopped
    in a debugger, a hung compile) is given up with a warning, and the block runs without it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    deadline = time.monotonic() + (LOCK_WAIT_S if wait_s is None else wait_s)
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # held by another process: wait for it, up to the deadline
                if time.monotonic() >= deadline:
                    _log.warning(
                        "another process has held the compile lock %s for over %.0f s; compiling without it",
                        path,
                        LOCK_WAIT_S if wait_s is None else wait_s,
                    )
                    break
                time.sleep(0.05)
            except OSError:  # the file system has no locks: go on without one
                break
            else:
                _HELD_LOCKS.add(fd)
                break
        yield
    finally:
        _HELD_LOCKS.discard(fd)
        os.close(fd)  # closing releases the lock


@contextlib.contextmanager
def _compile_lock(dispatcher, sig):
    """Hold an exclusive lock on a file next to ``dispatcher``'s numba cache while one
    signature is compiled, so that processes started together on a fresh install (Dask
    workers, parallel test processes, several ``pamid`` runs) compile each kernel once: the
    others wait, then load it from the cache that the first one wrote.

    The lock file is named by numba's own cache key of the signature (the code, the hash of
    its closure and the CPU), so kernels that differ (another model, law or layout) compile
    side by side. They share one numba index file (one per function), which numba updates by
    reading it, adding an entry and writing it back: so the cache's ``save_overload`` is
    wrapped to hold a second lock, on the index, while it saves, lest two processes lose an
    entry or write two kernels to one data file. Nothing is locked without ``fcntl``
    (Windows), without a disk cache (``cache=False``), or where numba's internals differ
    from those this was written for (numba 0.6x): every process then compiles on its own,
    as numba does. The kernel is compiled only once only where numba can cache it and where
    the processes hash its closure alike.
    """
    try:
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        folder = cache.cache_path
        index = cache._cache_file._index_path
        os.makedirs(folder, exist_ok=True)
    except Exception:  # no disk cache (a NullCache), numba internals changed, a folder that cannot be made
        yield
        return
    if not getattr(cache, "_pamid_locked_save", False):
        save = cache.save_overload

        def locked_save(sig, data, _save=save, _lock=index + ".pamid-lock"):
            with _file_lock(_lock):
                _save(sig, data)

        cache.save_overload = locked_save
        cache._pamid_locked_save = True
    name = hashlib.sha256(repr(key).encode()).hexdigest()[:24]
    with _file_lock(os.path.join(folder, f"pamid-compile-{name}.lock")):
        yield


@contextlib.contextmanager
def _without_llvm_remarks():
    """Hold back LLVM's ``remark:`` lines from the standard error (file descriptor 2).

    With a forced width LLVM reports every loop it leaves scalar (copies, the lanes' refill)
    as a ``remark: ... loop not vectorized`` line printed by its C++ diagnostic handler, which
    llvmlite does not let us replace. Whatever else is written to file descriptor 2
    meanwhile is written there afterwards, in order.
    """
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no file descriptor 2 to filter
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            try:
                sys.stderr.flush()
            except (OSError, ValueError, AttributeError):
                pass
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            kept = [line for line in tmp.read().splitlines(keepends=True) if not line.startswith(b"remark: ")]
            if kept:
                os.write(2, b"".join(kept))


class LaidOut:
    """A compiled kernel that is always compiled with its layout: calling it compiles
    (or loads) the arguments' signature through :func:`compile_for` first, then runs it.
    Every other attribute is the numba dispatcher's (``stats``, ``signatures``, ...).

    Parameters
    ----------
    dispatcher : numba dispatcher
        The kernel, built with its layout's ``key`` in its cache key.
    layout : Layout, optional
        The layout to compile with (default: :func:`host_layout`).
    """

    def __init__(self, dispatcher, layout: Layout | None = None):
        self.dispatcher = dispatcher
        self.layout = layout

    def __call__(self, *args):
        compile_for(self.dispatcher, args, self.layout)
        return self.dispatcher(*args)

    def __getattr__(self, name):
        return getattr(self.dispatcher, name)


def wide_vectors():
    """In a compiled function: ask LLVM to vectorise it with the host layout's
    ``vector_bits``-bit registers (a no-op in Python, and where the layout sets no width).

    LLVM's x86 backend tunes AVX-512 CPUs to prefer 256-bit vectors ("prefer-256-bit") unless a
    function carries the attribute ``"prefer-vector-width"``; this call adds it to the function
    it is compiled into. On AVX-512 hosts the lane
    kernels then run 8 candidates per instruction instead of 4 (8-12 % faster at 64 lanes,
    docs/performance.md). Per lane the arithmetic is the same whatever the width.
    """
    return None


@intrinsic
def _wide_vectors(typingctx):
    def codegen(context, builder, signature, args):  # pragma: no cover - compiled
        bits = host_layout().vector_bits
        if bits:
            # llvmlite's FunctionAttributes accepts only enum attributes through add(); a
            # string attribute is emitted verbatim in the function's definition
            set.add(builder.function.attributes, f'"prefer-vector-width"="{bits}"')
        return context.get_dummy_value()

    return types.none(), codegen


@overload(wide_vectors, inline="always")
def _wide_vectors_numba():
    return lambda: _wide_vectors()  # type: ignore[call-arg]  # pragma: no cover - compiled

"""Processes started together compile a kernel once: the others load it from numba's cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time

KERNEL = """
import numpy as np
from numba import njit


@njit(cache=True)
def kernel(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += np.sin(x[i]) * np.cos(x[i]) + np.sqrt(abs(x[i])) + np.exp(-x[i] * x[i])
    return s
"""

WORKER = """
import json, os, sys, time
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[1])
import toy_kernel
from pamid.sim.layout import compile_for

go = Path(sys.argv[2])
(go.parent / f"ready-{os.getpid()}").write_text("ready")
while not go.exists():  # start together
    time.sleep(0.001)
x = np.linspace(0.0, 1.0, 5)
compile_for(toy_kernel.kernel, (x,))
st = toy_kernel.kernel.stats
print(json.dumps({"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()),
                  "value": toy_kernel.kernel(x)}))
"""


def _together(tmp_path, worker, extra_args, tag="go"):
    """Start ``worker`` once per entry of ``extra_args``, let them all go at once when every
    one has imported numba, and return each one's last stdout line as JSON."""
    go = tmp_path / tag
    for f in tmp_path.glob("ready-*"):
        f.unlink()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    procs = [
        subprocess.Popen(
            [sys.executable, str(worker), str(tmp_path), str(go), *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for args in extra_args
    ]
    deadline = time.monotonic() + 120
    while len(list(tmp_path.glob("ready-*"))) < len(procs):  # every process waits at the start line
        assert time.monotonic() < deadline and all(p.poll() is None for p in procs), "a worker did not start"
        time.sleep(0.01)
    go.write_text("go")
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def _run_together(tmp_path, n):
    (tmp_path / "toy_kernel.py").write_text(textwrap.dedent(KERNEL))
    worker = tmp_path / "worker.py"
    worker.write_text(textwrap.dedent(WORKER))
    return _together(tmp_path, worker, [()] * n)


def test_processes_started_together_compile_a_signature_once(tmp_path):
    runs = _run_together(tmp_path, 3)
    assert sorted(r["misses"] for r in runs) == [0, 0, 1], runs  # one compiled ...
    assert sorted(r["hits"] for r in runs) == [0, 1, 1], runs  # ... the others loaded its cache
    assert len({r["value"] for r in runs}) == 1
    assert list((tmp_path / "cache").rglob("pamid-compile-*.lock"))


FACTORY = """
import numpy as np
from numba import njit


def make(k):
    @njit(cache=True)
    def kernel(x):
        s = 0.0
        for i in range(x.shape[0]):
            s += np.sin(k * x[i]) + np.sqrt(abs(x[i])) * k
        return s

    return kernel
"""

FACTORY_WORKER = """
import json, os, sys, time
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[1])
import toy_factory
from pamid.sim.layout import compile_for

k = float(sys.argv[3])
kern = toy_factory.make(k)
go = Path(sys.argv[2])
(go.parent / f"ready-{os.getpid()}").write_text("ready")
while not go.exists():
    time.sleep(0.001)
x = np.linspace(0.0, 1.0, 5)
compile_for(kern, (x,))
print(json.dumps({"k": k, "value": kern(x), "expected": kern.py_func(x)}))
"""


def test_kernels_of_one_function_compiled_at_once_are_cached_apart(tmp_path):
    """Closures of one function share numba's index file: processes that compile different
    ones at once each save an entry, and a later process loads each kernel for its own
    closure (a lost entry or a shared data file would give it the other's code)."""
    (tmp_path / "toy_factory.py").write_text(textwrap.dedent(FACTORY))
    worker = tmp_path / "worker.py"
    worker.write_text(textwrap.dedent(FACTORY_WORKER))
    ks = (1.0, 2.0, 3.0, 4.0)
    first = _together(tmp_path, worker, [(str(k),) for k in ks], "go-compile")
    again = _together(tmp_path, worker, [(str(k),) for k in ks], "go-load")  # every kernel from the cache now
    for r in first + again:
        assert abs(r["value"] - r["expected"]) <= 1e-12 * abs(r["expected"]), r
    assert len({r["value"] for r in first}) == len(ks)
    assert len(list((tmp_path / "cache").rglob("*.nbc"))) == len(ks)


def test_a_lock_held_too_long_is_given_up_with_a_warning(tmp_path, caplog):
    import fcntl

    from pamid.sim.layout import _file_lock

    path = str(tmp_path / "k.lock")
    holder = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)
    fcntl.flock(holder, fcntl.LOCK_EX)  # another open file: conflicts as another process would
    try:
        t = time.perf_counter()
        with caplog.at_level("WARNING", logger="pamid.sim.layout"), _file_lock(path, wait_s=0.3):
            waited = time.perf_counter() - t
        assert 0.25 <= waited < 5.0
        assert "held the compile lock" in caplog.text and "compiling without it" in caplog.text
    finally:
        os.close(holder)
    caplog.clear()
    with caplog.at_level("WARNING", logger="pamid.sim.layout"), _file_lock(path, wait_s=0.3):
        # free again: taken at once, so a second open file cannot take it
        other = os.open(path, os.O_RDONLY)
        try:
            try:
                fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
                taken = False
            except BlockingIOError:
                taken = True
        finally:
            os.close(other)
    assert taken and not caplog.text

"""Same seed, same result across processes: a kernel compiled in this process and the same
kernel loaded from numba's on-disk cache must give bit-identical fitness values.

(With LLVM's reassociation flag the SIMD replay kernel did not: a resumed run on a fresh
checkout differed in the last bits from the uninterrupted one.) Compiles the arm's lane
kernel once into an empty cache (about 40 s), then loads it in a second process.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

CODE = """
import sys, numpy as np
from pamid.api import build_problem
from pamid.models.arm import ARM_PARAMS
p = build_problem(sys.argv[1])
rng = np.random.default_rng(7)
v = np.clip(ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((40, len(ARM_PARAMS)))),
            ARM_PARAMS.lower, ARM_PARAMS.upper)
np.save(sys.argv[2], p.evaluate_params(v, cutoff=0.9).fitness)
"""


@pytest.mark.slow
def test_fresh_compile_equals_cache_load(tmp_path, root):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    out = []
    for k in range(2):  # 1: compiles into the empty cache, 2: loads from it
        f = tmp_path / f"fit{k}.npy"
        subprocess.run(
            [sys.executable, "-c", CODE, str(root / "configs" / "quickstart.yaml"), str(f)],
            env=env,
            check=True,
            capture_output=True,
            text=True,
            timeout=600,
        )
        out.append(np.load(f))
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # the second process had a cache to load
    assert np.all(out[0] > 0)
    assert np.array_equal(out[0], out[1])

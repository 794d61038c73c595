"""The complete model at the top of docs/models.md works as the page says.

Its code block is written to a file and loaded as a user's model: the generated kernels give
the page's equations (an independent numpy transcription), and the numpy and compiled
replays of a population agree.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from pamid.models.registry import check_model, load_python_model
from pamid.sim.replay import replay

DOCS = Path(__file__).resolve().parents[2] / "docs" / "models.md"


@pytest.fixture(scope="module")
def docs_model(tmp_path_factory):
    if not DOCS.is_file():
        pytest.skip("docs/models.md is not in this checkout")
    code = re.search(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S).group(1)
    assert len(code.splitlines()) <= 35  # "a 30-line complete model"
    path = tmp_path_factory.mktemp("docs") / "model.py"
    path.write_text(code)
    desc = load_python_model(f"{path}:SpringJoint")
    check_model(desc)
    return desc.default_model()


def test_the_docs_model_gives_its_equations(docs_model):
    model = docs_model
    spec = model.params
    J, B, k, F0, eps_max, tau = th = spec.to_si(spec.defaults)
    c, valid = model.pack(np.repeat(th[None, :], 3, axis=0))
    assert valid.all()
    x = np.array([[0.1, 0.5, 2.0], [0.3, -1.0, 0.0], [3.0e5, 1.0e5, 5.0e5]])
    u = np.array([[4.0e5, 2.0e5, 1.0e5]])
    dx = np.empty_like(x)
    type(model).derivative(x, u, c, dx, slice(None))
    r, L0 = 0.02, 0.25
    pull = r * F0 * np.maximum(x[2] - 101_300.0, 0) * np.maximum(1 - r * x[0] / (L0 * eps_max), 0)
    assert np.allclose(dx[1], (pull - k * x[0] - B * x[1]) / J, rtol=1e-13)
    assert np.array_equal(dx[0], x[1]) and np.allclose(dx[2], (u[0] - x[2]) / tau, rtol=1e-15)
    # a parameter outside its declared validity is invalid
    bad = th.copy()
    bad[0] = -1.0
    assert not model.pack(bad[None, :])[1][0]


def test_the_numpy_and_compiled_replays_agree(docs_model):
    model = docs_model
    spec = model.params
    rng = np.random.default_rng(1)
    th = spec.to_si(spec.defaults[None, :] * rng.uniform(0.8, 1.2, (16, len(spec))))
    c, valid = model.pack(th)
    u = np.repeat(np.array([2.0e5, 4.5e5, 3.0e5]), 40)[:, None]
    x0 = model.initial_state({"theta": 0.0, "p": 2.0e5, "p_cmd": 2.0e5}, {}, c)
    y = np.zeros((u.shape[0], 2))
    fast = replay(model, c, valid, x0, u, 0.01, 2, y_meas=y)
    slow = replay(model, c, valid, x0, u, 0.01, 2, y_meas=y, backend="numpy")
    assert np.all(np.isfinite(fast.sse)) and np.allclose(fast.sse, slow.sse, rtol=1e-9)

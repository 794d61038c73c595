"""The float32 screening simulator: its vector math, its copies of a model's kernels, and
how far its replays are from float64 and from a DOP853 reference."""

from __future__ import annotations

import logging

import numba
import numpy as np
import pytest

from pamid.models.arm import ARM_PARAMS
from pamid.sim import replay as R
from pamid.sim.reference import dop853_replay
from pamid.sim.single import single_precision, vcos32, vexp32, vlog2_32, vlog32

EPS32 = float(np.finfo(np.float32).eps)


@numba.njit
def _apply(x, y):
    out = np.empty((5, x.size), dtype=np.float32)
    for i in range(x.size):
        out[0, i] = vlog32(x[i])
        out[1, i] = vexp32(y[i])
        out[2, i] = vcos32(y[i])
        out[3, i], out[4, i] = vlog2_32(x[i], x[-1 - i])
    return out


def test_float32_vector_math_is_within_a_few_ulps_of_numpy():
    rng = np.random.default_rng(3)
    x = np.exp(rng.uniform(-30, 30, 4000)).astype(np.float32)
    y = rng.uniform(-20, 20, 4000).astype(np.float32)
    got = _apply(x, y)
    assert got.dtype == np.float32
    x64, y64 = x.astype(float), y.astype(float)
    ln = np.log(x64)
    # ln: relative where |ln x| is not small, absolute near x = 1
    assert np.max(np.abs(got[0] - ln) / np.maximum(np.abs(ln), 1.0)) < 4 * EPS32
    assert np.max(np.abs(got[1] / np.exp(y64) - 1)) < 8 * EPS32
    assert np.max(np.abs(got[2] - np.cos(y64))) < 16 * EPS32
    for got_ln, want in ((got[3], ln), (got[4], ln[::-1])):
        assert np.max(np.abs(got_ln - want) / np.maximum(np.abs(want), 1.0)) < 4 * EPS32


def test_the_copies_compute_in_float32():
    """The arm's float32 copy of its derivative returns float32 numbers from float32 blocks
    (no literal left to promote them to float64), close to the float64 derivative."""
    from pamid.models.arm import ArmModel

    model = ArmModel()
    d32 = single_precision(type(model).derivative)
    c, _ = model.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    x = np.array([[0.1], [0.2], [3.0e5], [2.5e5]])
    u = np.array([[0.3], [1.0 / 0.02], [0.0]])

    @numba.njit
    def lane(fn_x, fn_u, fn_c, dx):
        d32(fn_x, fn_u, fn_c, dx, 0)

    dx32 = np.zeros((4, 1), dtype=np.float32)
    lane(x.astype(np.float32), u.astype(np.float32), c.astype(np.float32), dx32)
    ir = next(iter(lane.inspect_llvm().values()))
    arithmetic = [ln for ln in ir.splitlines() if any(f" {op} " in ln for op in ("fadd", "fsub", "fmul", "fdiv"))]
    assert arithmetic and not [ln for ln in arithmetic if "double" in ln]
    dx64 = np.zeros((4, 1))
    type(model).derivative(x, u, c, dx64, slice(None))
    assert np.allclose(dx32.astype(float), dx64, rtol=2e-5, atol=1e-6)


def _near_optimum(n, seed=2021):
    rng = np.random.default_rng(seed)
    vals = ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((n, len(ARM_PARAMS))))
    return np.clip(vals, ARM_PARAMS.lower, ARM_PARAMS.upper)


def test_a_float32_replay_is_near_float64_and_the_dop853_reference(sample_problem):
    p = sample_problem
    e = p.experiments[0]
    sub = p.substeps[0]
    t = 600  # the first 6 s of the log: DOP853 at these tolerances takes seconds a second of log
    vals = _near_optimum(40)
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    u, y_meas = e.inputs[:t], e.measured[:t]
    r64 = R.replay(p.model, c, valid, x0, u, e.dt, sub, y_meas, record=True)
    r32 = R.replay(p.model, c, valid, x0, u, e.dt, sub, y_meas, record=True, precision="float32")
    assert np.array_equal(r32.status, r64.status)
    rel = np.abs(np.sqrt(r32.sse / r64.sse) - 1)
    assert 0 < np.max(rel) < 2e-3  # float32 rounding: not float64's numbers, but close
    # candidate 0 against DOP853 at tight tolerances: float32 RK4 within 0.02 deg and 1 kPa
    ref = dop853_replay(p.model, c[:, :1], x0[:, :1], u, e.dt, atol=[1e-12, 1e-10, 1e-4, 1e-4])
    y = r32.traces[:, :, 0]
    assert np.degrees(np.max(np.abs(y[:, 0] - ref[:, 0]))) < 0.02
    assert np.max(np.abs(y[:, 1:] - ref[:, 1:])) < 1000.0


def test_a_float32_candidate_does_not_depend_on_its_neighbours(sample_problem):
    """Lane position, block width and queue split change no bit of a float32 replay, as
    for float64: candidates replayed alone, in a few or among many give the same numbers."""
    p = sample_problem
    e = p.experiments[0]
    vals = _near_optimum(70, seed=4)
    vals[[5, 33], ARM_PARAMS.index("J_S")] = 1e-6  # unstable
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    t = 300
    args = (e.inputs[:t], e.dt, p.substeps[0], e.measured[:t])
    whole = R.replay(p.model, c, valid, x0, *args, precision="float32")
    assert np.sum(whole.status == R.STATUS_UNSTABLE) == 2
    for sl in (slice(0, 1), slice(3, 12), slice(30, 70)):
        part = R.replay(p.model, c[:, sl], valid[sl], x0[:, sl], *args, precision="float32")
        assert np.array_equal(part.sse, whole.sse[:, sl])
        assert np.array_equal(part.status, whole.status[sl])


def test_a_model_without_float32_copies_screens_in_float64(sample_problem, monkeypatch, caplog):
    """Where the copies cannot be made the float32 replay is the float64 one (logged)."""
    p = sample_problem
    e = p.experiments[0]
    c, valid = p.model.pack(ARM_PARAMS.to_si(_near_optimum(8)))
    x0 = p._initial_states(e, c)
    args = (p.model, c, valid, x0, e.inputs[:100], e.dt, 1, e.measured[:100])

    def refuse(fn, _memo=None):
        from pamid.errors import ModelError

        raise ModelError("no source")

    monkeypatch.setattr("pamid.sim.single.single_precision", refuse)
    monkeypatch.setitem(R._KERNELS, (type(p.model), "float32"), R._KERNELS.get((type(p.model), "float32")))
    R._KERNELS.pop((type(p.model), "float32"))
    with caplog.at_level(logging.WARNING, logger="pamid.sim.replay"):
        got = R.replay(*args, precision="float32")
    assert "no float32 screening kernel" in caplog.text
    assert np.array_equal(got.sse, R.replay(*args).sse)


def test_the_copy_of_a_closure_is_refused():
    from pamid.errors import ModelError

    k = 2.0

    def closure(x, u, c, dx, w):
        dx[0, w] = k * x[0, w]

    with pytest.raises(ModelError, match="closure"):
        single_precision(closure)

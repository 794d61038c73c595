"""The population simulator: against DOP853, numba against numpy, failure isolation."""

from __future__ import annotations

import numpy as np
import pytest

from pamid.models.arm import ARM_PARAMS, ArmModel
from pamid.sim.reference import dop853_replay
from pamid.sim.replay import STATUS_INVALID, STATUS_OK, STATUS_STOPPED, STATUS_UNSTABLE, replay, substeps_for


@pytest.mark.slow
def test_default_step_agrees_with_dop853_on_the_sample(sample_problem):
    p = sample_problem
    c, valid = p.model.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    for e, sub in zip(p.experiments, p.substeps, strict=True):
        x0 = p._initial_states(e, c)
        ref = dop853_replay(p.model, c, x0, e.inputs, e.dt, atol=[1e-12, 1e-10, 1e-4, 1e-4])
        r = replay(p.model, c, valid, x0, e.inputs, e.dt, sub, record=True)
        y = r.traces[:, :, 0]
        assert r.status[0] == STATUS_OK
        assert np.degrees(np.max(np.abs(y[:, 0] - ref[:, 0]))) < 0.01, e.name  # deg
        assert np.max(np.abs(y[:, 1:] - ref[:, 1:])) < 500.0, e.name  # Pa


def _population(n, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = ARM_PARAMS.lower, ARM_PARAMS.upper
    th = lo + rng.random((n, len(ARM_PARAMS))) * (hi - lo)
    th[0] = ARM_PARAMS.defaults
    return th


def test_numba_and_numpy_backends_agree(sample_problem):
    p = sample_problem
    e = p.experiments[1]
    th = _population(24)
    c, valid = p.model.pack(ARM_PARAMS.to_si(th))
    x0 = p._initial_states(e, c)
    u = e.inputs[:300]
    a = replay(p.model, c, valid, x0, u, e.dt, 5, e.measured[:300], record=True, backend="numba")
    b = replay(p.model, c, valid, x0, u, e.dt, 5, e.measured[:300], record=True, backend="numpy")
    assert np.array_equal(a.status, b.status)
    assert {STATUS_OK, STATUS_INVALID} <= set(a.status.tolist())  # the random population has both
    assert np.array_equal(np.isnan(a.traces), np.isnan(b.traces))
    for j in range(3):
        ok = a.status == STATUS_OK
        scale = np.max(np.abs(b.traces[:, j, ok]))
        assert np.max(np.abs(a.traces[:, j, ok] - b.traces[:, j, ok])) <= 1e-9 * scale
    fin = np.isfinite(b.sse)
    assert np.array_equal(fin, np.isfinite(a.sse))
    assert np.allclose(a.sse[fin], b.sse[fin], rtol=1e-9, atol=0)


def test_sse_equals_squared_error_of_the_traces(sample_problem):
    p = sample_problem
    e = p.experiments[0]
    c, valid = p.model.pack(ARM_PARAMS.to_si(_population(4, seed=3)))
    r = replay(p.model, c, valid, p._initial_states(e, c), e.inputs, e.dt, 5, e.measured, record=True)
    for i in np.flatnonzero(r.status == STATUS_OK):
        sse = np.sum((r.traces[:, :, i] - e.measured) ** 2, axis=0)
        assert np.allclose(r.sse[:, i], sse, rtol=1e-12)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_unstable_candidates_are_flagged_and_isolated(sample_problem, backend):
    p = sample_problem
    e = p.experiments[0]
    good = np.stack([ARM_PARAMS.defaults, ARM_PARAMS.defaults * [1.1, 1, 0.5, 1, 1, 1, 1.2, 1, 1]])
    blow = ARM_PARAMS.defaults.copy()
    blow[ARM_PARAMS.index("J_S")] = 1e-6  # kg mm^2: stiff beyond what the RK4 step can follow
    invalid = ARM_PARAMS.defaults.copy()
    invalid[ARM_PARAMS.index("D")] = -1.0
    mixed = np.stack([good[0], blow, invalid, good[1]])
    t = slice(0, 400)
    with np.errstate(all="raise"):  # no warnings leak from flagged candidates
        c, valid = p.model.pack(ARM_PARAMS.to_si(mixed))
        r = replay(
            p.model,
            c,
            valid,
            p._initial_states(e, c),
            e.inputs[t],
            e.dt,
            5,
            e.measured[t],
            record=True,
            backend=backend,
        )
    assert r.status.tolist() == [STATUS_OK, STATUS_UNSTABLE, STATUS_INVALID, STATUS_OK]
    assert np.all(np.isinf(r.sse[:, 1])) and np.all(np.isinf(r.sse[:, 2]))
    assert r.fail_sample[1] > 0 and np.all(np.isnan(r.traces[r.fail_sample[1] :, :, 1]))
    c2, v2 = p.model.pack(ARM_PARAMS.to_si(good))
    alone = replay(
        p.model, c2, v2, p._initial_states(e, c2), e.inputs[t], e.dt, 5, e.measured[t], record=True, backend=backend
    )
    assert np.array_equal(alone.traces[:, :, 0], r.traces[:, :, 0])
    assert np.array_equal(alone.traces[:, :, 1], r.traces[:, :, 3])


def test_substeps_for():
    assert substeps_for(0.01, 0.002) == 5
    assert substeps_for(0.01, 0.003) == 4
    assert substeps_for(0.01, 0.02) == 1
    with pytest.raises(Exception, match="positive"):
        substeps_for(0.01, 0.0)


def test_shapes_are_checked():
    m = ArmModel()
    c, v = m.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    with pytest.raises(Exception, match="inputs must have shape"):
        replay(m, c, v, np.zeros((4, 1)), np.zeros((10, 2)), 0.01, 1)


def _lane_population(n, rng):
    vals = np.clip(
        ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((n, len(ARM_PARAMS)))), ARM_PARAMS.lower, ARM_PARAMS.upper
    )
    return vals


@pytest.mark.parametrize("queues, width", [(1, 64), (3, 8), (2, 24)])
def test_lane_kernel_equals_the_numpy_backend(sample_problem, queues, width):
    """The compiled lane (SIMD) kernel, whose lanes take a queue's next candidate when theirs
    is done, must give the numpy backend's numbers (the same lane-form kernels on population
    rows) to rounding (vector code contracts operations differently): more candidates than
    lanes per queue (refills), invalid and unstable candidates spread over the queues, a
    queue whose candidates all fail, traces recorded."""
    from pamid.sim import replay as R

    p = sample_problem
    e = p.experiments[0]  # short: J_S matters
    n = 2 * R.LANES + 5
    vals = _lane_population(n, np.random.default_rng(4))
    js, d = ARM_PARAMS.index("J_S"), ARM_PARAMS.index("D")
    vals[[3, 17, 30], js] = 1e-6  # unstable at this step
    vals[[5, 20, 33], d] = -1.0  # invalid
    vals[-5:, js] = 1e-6  # the last candidates all fail
    vals[[-4, -2], d] = -1.0
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    t = 600
    lane = R.kernel_for(p.model)
    assert R.LANES == 64
    out = []
    for backend in ("numba", "numpy"):
        sse, status, fail = np.zeros((3, n)), np.zeros(n, np.int8), np.full(n, -1, np.int64)
        traces = np.full((t, 3, n), np.nan)
        if backend == "numba":
            lane(
                x0,
                e.inputs[:t],
                c,
                valid,
                e.dt / 5,
                5,
                e.measured[:t],
                True,
                traces,
                sse,
                status,
                fail,
                queues,
                width,
                False,
                np.zeros(3),
                np.zeros((3, n)),
                np.full(n, np.inf),
                np.zeros(1, np.int64),
                0,
                queues,
            )
        else:
            R._replay_numpy(
                p.model, x0, e.inputs[:t], c, valid, e.dt / 5, 5, e.measured[:t], True, traces, sse, status, fail
            )
        out.append((sse, status, fail, traces))
    st = out[0][1].tolist()
    assert st[-5:] == [STATUS_UNSTABLE, STATUS_INVALID, STATUS_UNSTABLE, STATUS_INVALID, STATUS_UNSTABLE]
    assert st.count(STATUS_UNSTABLE) == 6 and st.count(STATUS_INVALID) == 5
    (sse_l, st_l, fail_l, tr_l), (sse_g, st_g, fail_g, tr_g) = out
    assert np.array_equal(st_l, st_g) and np.array_equal(fail_l, fail_g)
    ok = st_l == STATUS_OK
    assert np.all(np.isinf(sse_l[:, ~ok])) and np.all(np.isinf(sse_g[:, ~ok]))
    np.testing.assert_allclose(sse_l[:, ok], sse_g[:, ok], rtol=1e-9)
    assert np.array_equal(np.isnan(tr_l), np.isnan(tr_g))
    np.testing.assert_allclose(tr_l[:, :, ok], tr_g[:, :, ok], rtol=1e-10, atol=1e-12)


def test_lane_layout_changes_no_bit(sample_problem):
    """Same seed, same result whatever the thread count: a candidate's numbers must not
    depend on the queue it falls in, the lane it runs in, the block width, or the lanes
    being packed to the front once a queue is empty (widths 8 to 64 also put lanes in the
    vector body and in the loop's remainder). With early stop on, stop samples included."""
    from pamid.sim import replay as R

    p = sample_problem
    e = p.experiments[0]  # short: J_S matters
    n = 150
    vals = _lane_population(n, np.random.default_rng(12))
    vals[::4, ARM_PARAMS.index("Cf")] *= 3.0  # some stop early, at different samples
    vals[[7, 90], ARM_PARAMS.index("J_S")] = 1e-6  # unstable
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    kern = R._kernel_for(p.model)
    coef = np.array([1.0, 1e-4, 2e-4])
    prev = np.zeros((3, n))
    t = 1200

    def run(queues, width, limit):
        sse, status, fail = np.zeros((3, n)), np.zeros(n, np.int8), np.full(n, -1, np.int64)
        traces = np.full((1, 3, 1), np.nan)
        lim = np.broadcast_to(np.asarray(limit, dtype=float), (n,)).copy()
        kern(
            x0,
            e.inputs[:t],
            c,
            valid,
            e.dt / 2,
            2,
            e.measured[:t],
            False,
            traces,
            sse,
            status,
            fail,
            queues,
            width,
            bool(np.any(lim < np.inf)),
            coef,
            prev,
            lim,
            np.zeros(1, np.int64),
            0,
            queues,
        )
        return sse, status, fail

    exact = run(1, 64, np.inf)
    assert np.sum(exact[1] == R.STATUS_UNSTABLE) == 2
    ok = exact[1] == R.STATUS_OK
    limit = float(np.median(np.sum(coef[:, None] * np.sqrt(exact[0][:, ok]), axis=0)))
    # one limit for all, and one per candidate (half of them never stop)
    per = np.where(np.arange(n) % 2 == 0, limit, np.inf)
    for lim in (np.inf, limit, per):
        runs = [run(q, w, lim) for q, w in [(1, 64), (2, 64), (4, 40), (3, 8), (5, 16), (7, 24)]]
        st = runs[0][1]
        if np.any(np.asarray(lim) < np.inf):
            assert 20 < np.sum(st == R.STATUS_STOPPED) < n - 40
        if np.ndim(lim):  # candidates without a limit run to the end
            assert not np.any(st[1::2] == R.STATUS_STOPPED)
        for sse, status, fail in runs[1:]:
            assert np.array_equal(status, st) and np.array_equal(fail, runs[0][2])
            assert np.array_equal(sse, runs[0][0])  # bit for bit


@pytest.mark.parametrize("n, threads", [(1, 1), (7, 2), (40, 2), (80, 2), (500, 1), (500, 2), (5000, 2), (3, 8)])
def test_lane_blocks_cover_the_population(n, threads):
    """Every thread gets a queue when there are candidates for it (one each); the width is a
    multiple of 8, at most LANES, and every queue's candidates fit its lanes in as few
    rounds as the width allows."""
    from pamid.sim.replay import LANES, lane_blocks

    queues, width = lane_blocks(n, threads)
    assert queues == min(n, threads)
    assert width % 8 == 0 and 8 <= width <= LANES
    per_queue = -(-n // queues)
    assert width >= min(per_queue, LANES) and width < per_queue + 8


def test_early_stop_stops_exactly_where_the_bound_is_crossed(sample_problem):
    """replay(stop=): a candidate stops at the first sample where
    sum_j coef_j sqrt(prev_j + sse_j(t)) exceeds the limit, with its partial sums; the others
    are untouched. The reference is the cumulative error of a full run's traces."""
    p = sample_problem
    e = p.experiments[1]
    n = 40
    vals = _lane_population(n, np.random.default_rng(9))
    vals[::3, ARM_PARAMS.index("Cf")] *= 3.0  # a spread of errors
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    full = replay(p.model, c, valid, x0, e.inputs, e.dt, 5, e.measured, record=True)
    assert np.all(full.status == STATUS_OK)
    coef = np.array([1.0, 1e-4, 2e-4])
    prev = np.random.default_rng(1).uniform(0.0, 1e-3, (3, n))
    cum = np.cumsum((full.traces - e.measured[:, :, None]) ** 2, axis=0)  # (T, Y, N)
    total = np.sum(coef[None, :, None] * np.sqrt(prev[None] + cum), axis=1)  # (T, N)
    limit = float(np.median(total[-1]))
    r = replay(p.model, c, valid, x0, e.inputs, e.dt, 5, e.measured, stop=(coef, prev, limit))
    t_len = e.inputs.shape[0]
    over = total[1 : t_len - 1] > limit  # checked after each step, not at the last sample
    stops = over.any(axis=0)
    assert 5 < stops.sum() < n - 5
    assert np.array_equal(r.status == STATUS_STOPPED, stops)
    first = over.argmax(axis=0) + 1
    assert np.array_equal(r.fail_sample[stops], first[stops])
    np.testing.assert_allclose(r.sse[:, stops], cum[first[stops], :, np.flatnonzero(stops)].T, rtol=1e-9)
    np.testing.assert_allclose(r.sse[:, ~stops], full.sse[:, ~stops], rtol=1e-12)
    assert np.all(r.status[~stops] == STATUS_OK)


def test_the_numpy_backend_stops_early_at_the_same_sample(sample_problem):
    """Both backends stop the same candidates at the same sample with the same partial sums
    (to rounding), with one limit for all and with one per candidate."""
    from pamid.sim import replay as R

    p = sample_problem
    e = p.experiments[0]
    n = 60
    vals = _lane_population(n, np.random.default_rng(5))
    vals[::3, ARM_PARAMS.index("Cf")] *= 3.0
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    coef = np.array([1.0, 1e-4, 2e-4])
    t = 800
    full = R.replay(p.model, c, valid, x0, e.inputs[:t], e.dt, 2, e.measured[:t])
    ok = full.status == R.STATUS_OK
    limit = float(np.median(np.sum(coef[:, None] * np.sqrt(full.sse[:, ok]), axis=0)))
    for lim in (limit, np.where(np.arange(n) % 2 == 0, limit, np.inf)):
        a = R.replay(p.model, c, valid, x0, e.inputs[:t], e.dt, 2, e.measured[:t], stop=(coef, 0.0, lim))
        b = R.replay(
            p.model,
            c,
            valid,
            x0,
            e.inputs[:t],
            e.dt,
            2,
            e.measured[:t],
            stop=(coef, 0.0, lim),
            backend="numpy",
            record=True,
        )
        assert np.sum(a.status == R.STATUS_STOPPED) > 5
        assert np.array_equal(a.status, b.status) and np.array_equal(a.fail_sample, b.fail_sample)
        fin = np.isfinite(a.sse)
        assert np.array_equal(fin, np.isfinite(b.sse))
        np.testing.assert_allclose(b.sse[fin], a.sse[fin], rtol=1e-9)
        stopped = np.flatnonzero(b.status == R.STATUS_STOPPED)
        i = stopped[0]
        # the stopped candidate's trace ends at the sample it stopped at
        assert np.isfinite(b.traces[b.fail_sample[i], 0, i]) and np.isnan(b.traces[b.fail_sample[i] + 1, 0, i])


def test_the_reference_derivative_compiled_equals_its_numpy_form(sample_problem, monkeypatch):
    """dop853_replay's compiled one-column derivative (IEEE arithmetic) and the numpy column
    form it falls back to give the same reference (DOP853 at rtol 1e-10) to 1e-9."""
    from pamid.sim import reference

    p = sample_problem
    e = p.experiments[0]
    c, _ = p.model.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    x0 = p._initial_states(e, c)
    assert reference._compiled_rhs(type(p.model)) is not None
    fast = dop853_replay(p.model, c, x0, e.inputs[:150], e.dt)
    monkeypatch.setitem(reference._RHS, type(p.model), None)  # as where numba cannot compile it
    slow = dop853_replay(p.model, c, x0, e.inputs[:150], e.dt)
    scale = np.max(np.abs(slow), axis=0)
    assert np.all(np.abs(fast - slow) <= 1e-9 * scale)

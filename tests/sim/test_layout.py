"""The SIMD layout: chosen per instruction set, overridable, and without effect on any bit."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from pamid.errors import ConfigError
from pamid.models.arm import ARM_PARAMS
from pamid.sim import layout as L, replay as R

AVX512 = {"avx": True, "avx2": True, "avx512f": True, "fma": True}
AVX2 = {"avx": True, "avx2": True, "avx512f": False, "fma": True}
NEON = {"neon": True, "fp-armv8": True}


def test_each_instruction_set_gets_its_measured_layout():
    """AVX-512 and AVX2 hosts get the table's numbers; a CPU of another kind (ARM here) gets
    LLVM's own choices and is labelled as not measured."""
    a = L.layout_for(AVX512, "skylake-avx512", environ={})
    assert (a.isa, a.lanes, a.vector_bits, a.vector_lanes, a.source) == ("avx512", 64, 512, 0, "measured")
    b = L.layout_for(AVX2, "znver3", environ={})
    assert (b.isa, b.lanes, b.vector_bits, b.vector_lanes, b.source) == ("avx2", 64, 256, 8, "measured")
    c = L.layout_for(NEON, "neoverse-n1", environ={})
    assert (c.isa, c.lanes, c.vector_bits, c.vector_lanes, c.source) == ("other", 64, 0, 0, "default")
    assert len({a.key, b.key, c.key}) == 3  # the compiled code of each is cached apart
    assert "znver3" in b.describe() and "8 float64 lanes" in b.describe()


def test_the_environment_overrides_each_number():
    lay = L.layout_for(AVX2, "znver3", environ={"PAMID_LANES": "32", "PAMID_VECTOR_LANES": "0"})
    assert (lay.lanes, lay.vector_bits, lay.vector_lanes) == (32, 256, 0)
    assert lay.source == "set by PAMID_LANES, PAMID_VECTOR_LANES"
    assert L.layout_for(AVX2, "x", environ={"PAMID_VECTOR_BITS": " "}).source == "measured"  # blank: unset


@pytest.mark.parametrize(
    "name, value",
    [("PAMID_LANES", "60"), ("PAMID_LANES", "0"), ("PAMID_VECTOR_LANES", "3"), ("PAMID_VECTOR_BITS", "wide")],
)
def test_an_invalid_override_is_one_clear_error(name, value):
    with pytest.raises(ConfigError) as err:
        L.layout_for(AVX2, "znver3", environ={name: value})
    text = str(err.value)
    assert name in text and repr(value) in text and "\n" not in text


def test_the_host_layout_is_what_the_kernels_use():
    host = L.host_layout()
    assert host.isa in ("avx512", "avx2", "other")
    assert R.LANES == host.lanes
    lanes, bits, vf = L.MEASURED.get(host.isa, L.DEFAULT)
    if host.source == "measured":
        assert (host.lanes, host.vector_bits, host.vector_lanes) == (lanes, bits, vf)


def _variant_kernel(model, tag):
    return R.make_kernel(model, "test-variant-" + tag).dispatcher


def _run(dispatcher, layout, x0, u, c, valid, h, substeps, y, queues, width):
    n = x0.shape[1]
    t_len, n_y = y.shape
    sse, status, fail = np.zeros((n_y, n)), np.zeros(n, np.int8), np.full(n, -1, np.int64)
    traces = np.full((t_len, n_y, n), np.nan)
    args = (x0, u, c, valid, h, substeps, y, True, traces, sse, status, fail, queues, width, False)
    args += (np.zeros(n_y), np.zeros((n_y, n)), np.full(n, np.inf), np.zeros(1, np.int64), 0, queues)
    L.compile_for(dispatcher, args, layout)
    dispatcher(*args)
    return sse, status, fail, traces


def _other_layouts():
    host = L.host_layout()
    # 4: LLVM's choice with AVX2, not the factor the AVX2 and AVX-512 layouts compile with
    return [L.Layout(host.isa, host.cpu, host.lanes, host.vector_bits, vf, "test") for vf in (4,)]


@pytest.mark.slow
def test_the_vector_width_changes_no_bit(sample_problem):
    """The arm's replay kernel compiled with a forced factor of 4 float64 lanes a vector
    operation gives the host layout's numbers bit for bit: sums of squares, status, failure samples and
    every recorded sample, with unstable and invalid candidates among them."""
    p = sample_problem
    e = p.experiments[0]
    n = 90
    rng = np.random.default_rng(7)
    vals = ARM_PARAMS.defaults * (1 + 0.1 * rng.standard_normal((n, len(ARM_PARAMS))))
    vals = np.clip(vals, ARM_PARAMS.lower, ARM_PARAMS.upper)
    vals[[4, 50], ARM_PARAMS.index("J_S")] = 1e-6  # unstable
    vals[[9], ARM_PARAMS.index("D")] = -1.0  # invalid
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    t = 400
    inputs = (x0, e.inputs[:t], c, valid, e.dt / 2, 2, e.measured[:t])
    host = R.kernel_for(p.model).dispatcher
    ref = _run(host, L.host_layout(), *inputs, 2, 40)
    assert np.sum(ref[1] == R.STATUS_UNSTABLE) == 2 and np.sum(ref[1] == R.STATUS_INVALID) == 1
    for lay in _other_layouts():
        got = _run(_variant_kernel(p.model, lay.key), lay, *inputs, 3, 24)
        for a, b in zip(got, ref, strict=True):
            assert np.array_equal(a, b, equal_nan=True), lay.key


def test_a_seven_state_model_replays_as_the_numpy_backend():
    """The two-axis plant (seven states, 34 constants) replayed open loop gives the numpy
    backend's numbers to rounding. (Its lane loops had stayed scalar, 6x slower, while the
    work arrays' row length was known only at run time; benchmarks/run.py measures the
    speed.)"""
    from pamid.control.plants.two_axis import TwoAxisPlant

    model = TwoAxisPlant()
    n, t_len = 256, 300
    rng = np.random.default_rng(3)
    vals = ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((n, len(ARM_PARAMS))))
    c, valid = model.pack(ARM_PARAMS.to_si(np.clip(vals, ARM_PARAMS.lower, ARM_PARAMS.upper)))
    x0 = np.zeros((7, n))
    x0[2], x0[3], x0[6] = 3.0e5, 3.2e5, 1.013e5
    u = np.zeros((t_len, 3))
    u[:, 0] = 0.3 * np.sin(np.arange(t_len) * 0.05)
    a = R.replay(model, c, valid, x0, u, 0.01, 5, record=True)
    b = R.replay(model, c, valid, x0, u, 0.01, 5, record=True, backend="numpy")
    assert np.all(a.status == R.STATUS_OK) and np.array_equal(a.status, b.status)
    np.testing.assert_allclose(a.traces, b.traces, rtol=1e-9, atol=1e-9)


def test_llvm_remarks_are_held_back_and_other_output_kept():
    """Compiling with a forced width must not print LLVM's 'remark:' lines; anything else the
    process writes to its standard error meanwhile still appears."""
    code = (
        "import os, sys\n"
        "from pamid.sim.layout import _without_llvm_remarks\n"
        "with _without_llvm_remarks():\n"
        "    os.write(2, b'remark: <unknown>:0:0: loop not vectorized\\n')\n"
        "    print('kept line', file=sys.stderr)\n"
        "print('after', file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ), check=True)
    assert r.stderr.splitlines() == ["kept line", "after"]


def test_the_cli_reports_an_invalid_override_in_one_line(tiny_config):
    env = dict(os.environ, PAMID_VECTOR_LANES="3")
    r = subprocess.run(
        [sys.executable, "-m", "pamid", "identify", str(tiny_config), "--quiet"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "PAMID_VECTOR_LANES" in lines[0] and "Traceback" not in r.stderr

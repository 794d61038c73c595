"""A signal stops a compiled replay within one sample, however long the call.

The replay kernel runs in a helper thread while the main thread waits for it, so Ctrl-C,
SIGTERM and SIGHUP reach Python's handlers during the call; the kernel then stops at its
next sample. A sample interval that would need more than ``MAX_SUBSTEPS`` RK4 steps is
refused before anything is simulated.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from pamid.errors import SimulationError
from pamid.sim.replay import MAX_SUBSTEPS, substeps_for

from ..reliability.hostile import invoke, one_error_line, small_config, write

ROOT = Path(__file__).resolve().parents[2]

_LONG = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from pamid.api import build_problem
from pamid.interrupts import stop_signals
from pamid.models.arm import ARM_PARAMS
from pamid.sim import replay as R

p = build_problem(sys.argv[2])
e = p.experiments[0]
n = 1024
c, valid = p.model.pack(ARM_PARAMS.to_si(np.tile(ARM_PARAMS.defaults, (n, 1))))
x0 = p._initial_states(e, c)
R.replay(p.model, c, valid, x0, e.inputs[:2], 0.002, 2, e.measured[:2])  # compiled before the clock
t0 = time.perf_counter()
R.replay(p.model, c, valid, x0, e.inputs[:2], 0.1, 100, e.measured[:2])
print(json.dumps({"per_sample_s": (time.perf_counter() - t0) * 1000}), flush=True)
with stop_signals():
    t0 = time.perf_counter()
    try:  # 4 samples of 100 s at 1 ms: 100,000 RK4 steps per sample and candidate
        R.replay(p.model, c, valid, x0, e.inputs[:4], 100.0, 100_000, e.measured[:4])
        print(json.dumps({"finished_s": time.perf_counter() - t0}), flush=True)
    except KeyboardInterrupt as exc:
        print(json.dumps({"stopped_s": time.perf_counter() - t0, "signum": getattr(exc, "signum", 2)}), flush=True)
"""


@pytest.mark.slow
def test_sigterm_stops_a_replay_within_a_second_inside_one_long_sample(tmp_path):
    """SIGTERM half a second into a replay whose every sample takes seconds: the replay stops
    with :class:`~pamid.interrupts.Stopped` less than a second after the signal."""
    script = tmp_path / "long.py"
    script.write_text(_LONG)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(ROOT / "src"), str(ROOT / "configs" / "quickstart.yaml")],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        per_sample = json.loads(proc.stdout.readline())["per_sample_s"]
        assert per_sample > 1.0, per_sample  # one sample of the call takes longer than the bound
        time.sleep(0.5)
        sent = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        doc = json.loads(proc.stdout.readline())
        waited = time.perf_counter() - sent
    finally:
        proc.kill()
        proc.wait()
    assert doc.get("signum") == signal.SIGTERM, doc
    assert waited < 1.0, f"{waited:.2f} s from SIGTERM to the stop (one sample: {per_sample:.1f} s)"
    print(f"SIGTERM honoured after {waited * 1e3:.0f} ms; one sample of the call takes {per_sample:.1f} s")


def test_a_sample_interval_needing_too_many_rk4_steps_is_refused():
    assert substeps_for(0.01, 0.001) == 10
    assert substeps_for(MAX_SUBSTEPS * 1e-3, 1e-3) == MAX_SUBSTEPS
    with pytest.raises(SimulationError) as err:
        substeps_for(1e6, 1e-3, where="log short")
    text = str(err.value)
    assert "log short" in text and "1e+06 s" in text and "1 ms" in text and "\n" not in text


def test_a_log_sampled_every_1e6_s_is_one_line_before_the_search(tmp_path, root):
    """A time column of 1e6 s steps (a unit mistake): refused in one line naming the log, the
    step and the sample interval, before anything is simulated (no result file)."""
    cfg = small_config(root, tmp_path, rows=50)
    frame = pd.read_csv(cfg["experiments"][0]["log"])
    frame[frame.columns[0]] = [1e6 * i for i in range(len(frame))]
    frame.to_csv(cfg["experiments"][0]["log"], index=False)
    t0 = time.perf_counter()
    res = invoke("identify", write(tmp_path, cfg), "--out", tmp_path / "o", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "log short" in line and "steps per sample" in line and "1e+06 s" in line, line
    assert not (tmp_path / "o" / "params.yaml").exists() and time.perf_counter() - t0 < 30

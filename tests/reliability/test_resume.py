"""Checkpoint and resume: a run killed with SIGKILL and resumed equals an uninterrupted one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import yaml

from pamid import api
from pamid.errors import CheckpointError
from pamid.ga import load_checkpoint

HISTORY = ["generation", "best", "mean", "std", "evaluations"]  # elapsed_s is wall-clock
#: enough generations that a kill or Ctrl-C a moment after the first checkpoints lands in the
#: GA: about 2 s of search after generation 5 on 2 busy cores (400 took 14 CPU-s a run)
GENERATIONS = 150


@pytest.fixture()
def small_config(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 4.0]
    cfg["ga"] = {"population": 16, "generations": GENERATIONS, "checkpoint_every": 1}
    cfg["seed"] = 9
    p = tmp_path / "run.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def _pamid(*args):
    return [sys.executable, "-m", "pamid.cli", *map(str, args)]


@pytest.mark.slow
def test_sigkill_then_resume_is_bit_identical(small_config, tmp_path):
    ref = api.identify(small_config)  # uninterrupted, same seed
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _pamid("identify", small_config, "--out", out, "--quiet"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    ckpt = out / "checkpoint" / "checkpoint.json"
    deadline = time.time() + 240
    gen = -1
    while time.time() < deadline and proc.poll() is None:
        if ckpt.exists():
            try:
                gen = json.loads(ckpt.read_text())["generation"]
            except ValueError:  # being replaced this instant
                gen = -1
            if gen >= 5:
                break
        time.sleep(0.05)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.communicate()[1]}"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 5 <= gen < GENERATIONS
    assert not (out / "params.yaml").exists()
    res = subprocess.run(_pamid("identify", small_config, "--resume", out, "--quiet"), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    hist = pd.read_parquet(out / "history.parquet")
    pd.testing.assert_frame_equal(hist[HISTORY], ref.history[HISTORY], check_exact=True)
    params = yaml.safe_load((out / "params.yaml").read_text())["parameters"]
    assert params == ref.params  # bit-identical floats
    state, _, meta = load_checkpoint(out / "checkpoint")
    assert meta["generation"] == GENERATIONS


def test_checkpoint_of_another_config_is_refused(small_config, tmp_path):
    out = tmp_path / "run"
    api.identify(small_config, overrides={"ga": {"generations": 2}}, checkpoint_dir=out / "checkpoint")
    other = yaml.safe_load(small_config.read_text())
    other["ga"]["pm"] = 0.3
    p = tmp_path / "other.yaml"
    p.write_text(yaml.safe_dump(other))
    with pytest.raises(CheckpointError, match="the checkpoint belongs to a different run"):
        api.identify(p, resume=out / "checkpoint")
    # termination settings may change on resume: extending the run is allowed
    longer = api.identify(small_config, overrides={"ga": {"generations": 4}}, resume=out / "checkpoint")
    assert longer.generations == 4


def test_missing_or_damaged_checkpoint(tmp_path, small_config):
    with pytest.raises(CheckpointError, match="no checkpoint found"):
        load_checkpoint(tmp_path)
    out = tmp_path / "c"
    api.identify(small_config, overrides={"ga": {"generations": 1}}, checkpoint_dir=out)
    npz = out / json.loads((out / "checkpoint.json").read_text())["npz"]
    assert [p.name for p in out.glob("*.npz")] == [npz.name]  # older ones are removed
    blob = bytearray(npz.read_bytes())
    blob[-10] ^= 0xFF
    npz.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="does not match"):
        load_checkpoint(out)


def test_ctrl_c_during_a_checkpoint_write_waits_for_it(small_config, tmp_path, monkeypatch):
    """Ctrl-C that arrives while a checkpoint is being written (here: inside numpy's zip
    writer, where it once left a half-built ZipFile that printed a traceback) is held until
    the checkpoint is complete and loadable, then raised; the handler is put back."""
    from pamid.ga import checkpoint as C

    out = tmp_path / "c"
    api.identify(small_config, overrides={"ga": {"generations": 1}}, checkpoint_dir=out)
    state, rng_state, _ = load_checkpoint(out)
    real = np.savez

    def savez_interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler runs here, in the middle of the write
        return real(*args, **kwargs)

    monkeypatch.setattr(C.np, "savez", savez_interrupted)
    # Python's own handler in place, whatever an earlier test in this process left there
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            C.save_checkpoint(tmp_path / "d", state, rng_state, "fp")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, outer)
    again, _, meta = load_checkpoint(tmp_path / "d", "fp")
    assert meta["generation"] == state.generation
    assert np.array_equal(again.population, state.population)


@pytest.mark.slow
def test_ctrl_c_writes_a_checkpoint_and_exits_130(small_config, tmp_path):
    out = tmp_path / "int"
    proc = subprocess.Popen(
        _pamid("identify", small_config, "--out", out, "--quiet"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    ckpt = out / "checkpoint" / "checkpoint.json"
    deadline = time.time() + 240
    while time.time() < deadline and not ckpt.exists() and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    assert np.isfinite(json.loads(ckpt.read_text())["best_fitness"])
    # the interrupted run's folder is not reused by accident
    again = subprocess.run(_pamid("identify", small_config, "--out", out, "--quiet"), capture_output=True, text=True)
    assert again.returncode == 1 and "holds an interrupted run" in again.stderr and "--resume" in again.stderr
    # Ctrl-C lands in the middle of a generation: the checkpoint must hold the generator's
    # state of the last completed one, so that the resumed run is still bit-identical
    res = subprocess.run(_pamid("identify", small_config, "--resume", out, "--quiet"), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    ref = api.identify(small_config)
    hist = pd.read_parquet(out / "history.parquet")
    pd.testing.assert_frame_equal(hist[HISTORY], ref.history[HISTORY], check_exact=True)
    assert yaml.safe_load((out / "params.yaml").read_text())["parameters"] == ref.params

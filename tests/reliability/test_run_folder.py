"""A run folder is one set, locked while a command writes it; signals stop a run cleanly.

* A ``--force`` rerun killed (SIGKILL) at any instant leaves the old set or the new one
  (a set killed while moved into place is finished by the next command), never a mix;
  Ctrl-C while the results are written leaves no result file of the new run.
* A second process that writes the same folder is refused in one line while the first
  holds its lock; a killed holder releases it.
* SIGTERM and SIGHUP stop a run like Ctrl-C: a checkpoint, one line, exit 143 / 129.
* Ctrl-C in the first instants of the program prints no traceback.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pamid.io import report
from pamid.io.writers import LOCK_NAME, SET_NAME, STAGE_PREFIX, lock_folder, publish_set, read_set, write_text

from .hostile import invoke, one_error_line, small_config, write

SRC = str(Path(__file__).resolve().parents[2] / "src")
#: a run's result files (identify); a set holds all of them, from one run
RESULTS = (
    "params.yaml",
    "metrics.json",
    "summary.md",
    "history.parquet",
    "traces.parquet",
    "convergence.png",
    "fit_short.png",
)


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _pamid(*args) -> list[str]:
    return [sys.executable, "-m", "pamid", *map(str, args)]


def _config(tmp_path: Path, root: Path, **ga) -> Path:
    cfg = small_config(root, tmp_path)
    cfg["ga"] = {"population": 6, "generations": 2, "checkpoint_every": 1, **ga}
    cfg["plots"] = True  # a whole set: figures too
    return write(tmp_path, cfg)


def _whole_set(out: Path) -> str:
    """The seed of the one run whose set ``out`` holds; fails on a mix or a partial set.

    A run killed while its set was moved into place leaves the set's record in its staging
    folder: the next command in the folder finishes the moves first (here: taking the
    folder's lock, as every command does)."""
    if any((p / SET_NAME).is_file() for p in out.glob(f"{STAGE_PREFIX}*")):
        with lock_folder(out):
            pass
    names = {p.name for p in out.iterdir() if not p.name.startswith(STAGE_PREFIX)}
    assert not [n for n in names if n.endswith(".tmp")], names
    missing = [n for n in RESULTS if n not in names]
    assert not missing, f"a partial set: {sorted(names)}"
    record = read_set(out)
    assert record is not None and set(RESULTS) <= set(record["files"]), record
    fitnesses = {
        yaml.safe_load((out / "params.yaml").read_text())["fitness"],
        json.loads((out / "metrics.json").read_text())["fitness"],
    }
    assert len(fitnesses) == 1, f"params.yaml and metrics.json of different runs: {fitnesses}"
    summary = (out / "summary.md").read_text()
    seed = summary.split(", seed ")[1].split()[0]
    return seed


@pytest.mark.slow
def test_sigkill_during_a_force_rerun_leaves_one_whole_set(tmp_path, root):
    """10 ``--force`` reruns (seeds alternating), each SIGKILLed at a random instant (half of
    them once the new set is being written); after each the folder holds all the files of
    one run (the old or the new), nothing is ever written beside the folder, and no staging
    folder survives the next run."""
    cfg = _config(tmp_path, root)
    out = tmp_path / "out"
    first = subprocess.run(
        _pamid("identify", cfg, "--out", out, "--quiet", "--seed", 1),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert first.returncode == 0, first.stderr
    assert _whole_set(out) == "1"
    t0 = time.perf_counter()
    full = subprocess.run(
        _pamid("identify", cfg, "--out", out, "--quiet", "--force", "--seed", 2),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    duration = time.perf_counter() - t0
    assert full.returncode == 0, full.stderr
    assert _whole_set(out) == "2"
    rng = random.Random(17)
    seen = {"old": 0, "new": 0}
    for i in range(10):
        seed = str(3 + i)
        before = _whole_set(out)
        proc = subprocess.Popen(
            _pamid("identify", cfg, "--out", out, "--quiet", "--force", "--seed", seed),
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        if i % 2:  # while the new set is written: once its sibling folder appears
            deadline = time.time() + 120
            while time.time() < deadline and proc.poll() is None and not list(out.glob(f"{STAGE_PREFIX}*")):
                time.sleep(0.005)
            time.sleep(rng.uniform(0, 0.5))
        else:
            time.sleep(rng.uniform(0.3, duration))
        proc.kill()
        proc.wait()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "log.csv", "out"]
        now = _whole_set(out)
        assert now in (before, seed)
        seen["old" if now == before else "new"] += 1
    print(f"10 SIGKILLs: old set {seen['old']}, new set {seen['new']} (a whole run {duration:.1f} s)")
    again = subprocess.run(
        _pamid("identify", cfg, "--out", out, "--quiet", "--force", "--seed", 1),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode == 0, again.stderr
    assert _whole_set(out) == "1"
    assert not [p for p in tmp_path.rglob("*") if STAGE_PREFIX in p.name]  # the killed runs' staging is tidied


def test_a_set_is_replaced_whole_or_not_at_all(tmp_path):
    """publish_set: an interrupt or an error while the new files are written leaves the old
    set as it was (no file of the new one, no temporary file); a finished write replaces
    the old set, drops its files the new one does not write, and keeps what is not a result
    (the checkpoint folder, a user's file)."""
    out = tmp_path / "run"
    publish_set(out, lambda d: (write_text(d / "a.txt", "old"), write_text(d / "b.txt", "old")))
    (out / "checkpoint").mkdir()
    (out / "checkpoint" / "checkpoint.json").write_text("{}")
    (out / "notes.txt").write_text("mine")

    for exc in (KeyboardInterrupt(), OSError(28, "No space left on device")):

        def half(d, exc=exc):
            write_text(d / "a.txt", "new")
            raise exc

        with pytest.raises((KeyboardInterrupt, OSError)):
            publish_set(out, half)
        assert (out / "a.txt").read_text() == "old" and (out / "b.txt").read_text() == "old"
        assert not [p for p in tmp_path.iterdir() if p.name != "run"]
        assert not [p for p in out.iterdir() if p.name.startswith(STAGE_PREFIX)]
    publish_set(out, lambda d: write_text(d / "a.txt", "new"))
    assert (out / "a.txt").read_text() == "new"
    assert not (out / "b.txt").exists()  # the old set's, not written by the new one
    assert (out / "notes.txt").read_text() == "mine" and (out / "checkpoint" / "checkpoint.json").exists()
    assert read_set(out)["files"] == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_ctrl_c_while_the_results_are_written_leaves_no_result_file(tmp_path, root, monkeypatch):
    """Ctrl-C between two result files: exit 130, one line, and the folder holds no result
    file (a fresh run) or the old set unchanged (a --force rerun)."""
    cfg = _config(tmp_path, root)
    real = report.write_json

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "write_json", interrupted)
    res = invoke("identify", cfg, "--out", tmp_path / "fresh", "--quiet")
    assert res.exit_code == 130, res.output
    assert "Traceback" not in res.output and "no result files were written" in res.output
    left = sorted(p.name for p in (tmp_path / "fresh").iterdir())
    assert not set(left) & set(RESULTS), left
    monkeypatch.setattr(report, "write_json", real)
    assert invoke("identify", cfg, "--out", tmp_path / "old", "--quiet", "--seed", 4).exit_code == 0
    monkeypatch.setattr(report, "write_json", interrupted)
    res = invoke("identify", cfg, "--out", tmp_path / "old", "--quiet", "--force", "--seed", 5)
    assert res.exit_code == 130, res.output
    assert _whole_set(tmp_path / "old") == "4"


_HOLDER = """
import sys, time
sys.path.insert(0, {src!r})
from pamid.io.writers import lock_folder
lock = lock_folder({folder!r}, "pamid identify")
print("locked", flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize("command", ["identify", "tune-controller", "simulate", "control", "synth"])
def test_a_second_process_is_refused_while_the_first_holds_the_folder(tmp_path, root, command):
    """While another process holds the folder's lock, every command that writes the folder
    refuses in one line naming the holder; once the holder is killed, the folder is free."""
    folder = tmp_path / "conc"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.format(src=SRC, folder=str(folder))], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        cfgs = {
            "identify": root / "configs" / "quickstart.yaml",
            "tune-controller": root / "configs" / "tune-quick.yaml",
            "simulate": root / "configs" / "quickstart.yaml",
            "control": root / "configs" / "tune-quick.yaml",
            "synth": root / "configs" / "synth-sample.yaml",
        }
        quiet = ["--quiet"] if command in ("identify", "tune-controller") else []
        res = invoke(command, cfgs[command], "--out", folder, *quiet)
        line = one_error_line(res.output, res.exit_code)
        assert "another pamid process is writing to this folder" in line and f"pid {holder.pid}" in line, line
    finally:
        holder.kill()
        holder.wait()
    from pamid.io.writers import lock_folder

    with lock_folder(folder):  # a killed holder released it
        assert (folder / LOCK_NAME).exists()


@pytest.mark.slow
def test_two_runs_at_once_one_is_refused(tmp_path, root):
    """Two ``pamid identify CFG --out X`` at once: one finishes, the other is refused in one
    line (before its search), and the folder holds the first one's whole set."""
    cfg = _config(tmp_path, root)
    out = tmp_path / "conc"
    procs = [
        subprocess.Popen(
            _pamid("identify", cfg, "--out", out, "--quiet", "--seed", s),
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for s in (1, 2)
    ]
    results = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    codes = sorted(r[2] for r in results)
    refused = [r for r in results if r[2] == 1]
    assert codes == [0, 1], results
    line = refused[0][1].strip()
    assert len(line.splitlines()) == 1, line
    assert "another pamid process is writing to this folder" in line or "holds the results of a finished run" in line
    winner = [s for s, r in zip("12", results, strict=True) if r[2] == 0][0]
    assert _whole_set(out) == winner


def _wait_for_checkpoint(proc, ckpt: Path, at_least: int = 1) -> None:
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        try:
            if json.loads(ckpt.read_text())["generation"] >= at_least:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint before the run ended: {proc.communicate()}")


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_save_a_checkpoint_like_ctrl_c(tmp_path, root, signum, code):
    """SIGTERM / SIGHUP during the search: a checkpoint of the last completed generation, one
    line naming the signal and --resume, exit code 143 / 129, no result file; the run then
    resumes."""
    cfg = _config(tmp_path, root, generations=400, checkpoint_every=0)  # only the signal's checkpoint
    out = tmp_path / "sig"
    # the signal once the search is under way: after its first progress line (whole lines on
    # stderr outside a terminal, one every tenth of the generations)
    proc = subprocess.Popen(
        _pamid("identify", cfg, "--out", out),
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        bufsize=1,
    )
    seen = []
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        line = proc.stderr.readline()
        seen.append(line)
        if line.startswith("gen "):
            break
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    err = "".join(seen) + err
    assert proc.returncode == code, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip() and not ln.startswith(("gen ", "polish"))]
    assert len(lines) == 1 and signal.Signals(signum).name in lines[0] and "--resume" in lines[0], err
    assert "checkpoint saved" in lines[0]
    meta = json.loads((out / "checkpoint" / "checkpoint.json").read_text())
    assert not set(p.name for p in out.iterdir()) & set(RESULTS)
    res = subprocess.run(
        _pamid("identify", cfg, "--resume", out, "--quiet", "--generations", meta["generation"] + 1),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert _whole_set(out)


@pytest.mark.slow
def test_ctrl_c_at_start_prints_no_traceback(tmp_path):
    """Ctrl-C 0 to 300 ms after the program starts (while it imports, parses, loads): at most
    one line, exit code 130 (or the command's own one-line outcome), never a traceback from
    pamid's code. The interpreter's own start-up, before the first line of pamid runs, is
    Python's: a signal there is counted, not failed."""
    rng = random.Random(50)
    before_pamid = 0
    for _ in range(12):
        delay = rng.uniform(0.0, 0.3)
        proc = subprocess.Popen(
            _pamid("identify", tmp_path / "none.yaml"),
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        if ("Traceback" in err and "pamid" not in err) or (proc.returncode == -signal.SIGINT and not err):
            # still inside the interpreter's start-up: a traceback from its own imports, or,
            # before it installs its SIGINT handler, the default action (killed, silent)
            before_pamid += 1
            continue
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, (delay, err)
        assert len(err.strip().splitlines()) <= 1, (delay, err)
        if proc.returncode == -signal.SIGINT:
            # the command had finished (its one line is out): the signal landed in the
            # interpreter's shutdown, where Python has restored the default action
            assert err.startswith("error:"), (delay, err)
            continue
        assert proc.returncode in (130, 1), (delay, proc.returncode, err)
    assert before_pamid < 12
    print(f"Ctrl-C at start: {12 - before_pamid} of 12 after pamid's first line, all quiet")

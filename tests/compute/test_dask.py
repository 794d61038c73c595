"""The search on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on
127.0.0.1, started and stopped by the tests. The same seed gives the result of the run in
this process, bit for bit; a worker killed mid-run costs time, not the result; a client
killed mid-run resumes to the same result; an unreachable scheduler is one line."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pamid import api

pytestmark = pytest.mark.slow

HISTORY = ["generation", "best", "mean", "std", "evaluations"]
ISLANDS = {"count": 4, "migration_every": 2, "migrants": 1, "restart_after": 4}


def _dask(*args) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]


def _wait_for(pred, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"{what} did not happen within {timeout} s")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-threaded workers without nannies (a SIGKILL kills one for good)."""
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = []

    def start(args, log):
        procs.append(
            subprocess.Popen(
                args, stdout=open(d / log, "wb"), stderr=subprocess.STDOUT, env=env, start_new_session=True
            )
        )
        return procs[-1]

    try:
        start(
            _dask(
                "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)
            ),
            "scheduler.log",
        )
        _wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 60, "the scheduler start")
        address = json.loads(sched_file.read_text())["address"]
        workers = [
            start(
                _dask(
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    f"w{i}",
                ),
                f"worker{i}.log",
            )
            for i in range(2)
        ]
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        yield {"address": address, "workers": workers, "dir": d}
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


@pytest.fixture()
def config(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 2.0]
    cfg["ga"] = {
        "population": 12,
        "generations": 6,
        "cutoff_quantile": 0.5,
        "checkpoint_every": 2,
        "islands": ISLANDS,
        "polish": {"enabled": True, "method": "CMA-ES", "maxiter": 3, "sigma0": [0.1, 0.03]},
        "windows": {"length_s": 0.5},  # the search on windows, the polish on the whole logs
    }
    cfg["seed"] = 4
    cfg["output_dir"] = str(tmp_path / "out")
    p = tmp_path / "run.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def _same(a, b) -> None:
    assert a.params == b.params and a.fitness == b.fitness
    assert a.evaluations == b.evaluations
    assert a.history[HISTORY].equals(b.history[HISTORY])


def test_a_cluster_gives_the_result_of_this_process(cluster, config):
    here = api.identify(config)
    there = api.identify(config, overrides={"compute": {"scheduler": cluster["address"]}})
    _same(here, there)
    assert here.polish["starts"] > 1  # a CMA-ES polish at two step sizes from each member, one task each
    # one population: each generation's batch split over the workers
    yaml_cfg = yaml.safe_load(config.read_text())
    yaml_cfg["ga"].pop("islands")
    config.write_text(yaml.safe_dump(yaml_cfg))
    _same(api.identify(config), api.identify(config, overrides={"compute": {"scheduler": cluster["address"]}}))
    # CMA-ES: each generation split over the workers (the polish from its best runs here)
    yaml_cfg["ga"].update(method="cma-es", generations=5)
    config.write_text(yaml.safe_dump(yaml_cfg))
    _same(api.identify(config), api.identify(config, overrides={"compute": {"scheduler": cluster["address"]}}))


def _generation(ck: Path) -> int:
    try:
        return json.loads(ck.read_text())["generation"]
    except (OSError, ValueError, KeyError):
        return -1


def _cli(*args):
    return [sys.executable, "-m", "pamid", *map(str, args)]


def test_a_worker_killed_mid_run_and_a_client_killed_and_resumed_give_the_same_result(cluster, config, tmp_path):
    # long enough that kills land mid-run
    cfg = yaml.safe_load(config.read_text())
    cfg["ga"]["generations"] = 16
    config.write_text(yaml.safe_dump(cfg))
    reference = api.identify(config)
    out = tmp_path / "out"

    # 1. the client is killed after its first checkpoint, then resumed
    p = subprocess.Popen(
        _cli("identify", config, "--quiet", "--scheduler", cluster["address"]),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    ck = out / "checkpoint" / "checkpoint.json"
    try:
        _wait_for(lambda: _generation(ck) >= 2 or p.poll() is not None, 240, "a checkpoint after generation 0")
        assert p.poll() is None, "the run ended before it could be killed"
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    assert ck.exists()
    gen = json.loads(ck.read_text())["generation"]
    assert 0 < gen < 16
    r = subprocess.run(
        _cli("identify", config, "--quiet", "--scheduler", cluster["address"], "--resume", out),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    ref_doc = {k: float(v) for k, v in reference.params.items()}
    assert yaml.safe_load((out / "params.yaml").read_text())["parameters"] == ref_doc

    # 2. one worker SIGKILLed while the run goes on: the other finishes the work
    shutil.rmtree(out)
    p = subprocess.Popen(
        _cli("identify", config, "--quiet", "--scheduler", cluster["address"]),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        _wait_for(lambda: _generation(ck) >= 2 or p.poll() is not None, 240, "a checkpoint after generation 0")
        assert p.poll() is None, "the run ended before the worker could be killed"
        victim = cluster["workers"][0]
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
        _, err = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 0, err
    assert yaml.safe_load((out / "params.yaml").read_text())["parameters"] == ref_doc


def test_an_unreachable_scheduler_is_one_line(config):
    cfg = yaml.safe_load(config.read_text())
    cfg["compute"] = {"scheduler": "tcp://127.0.0.1:9", "connect_timeout_s": 2}
    config.write_text(yaml.safe_dump(cfg))
    r = subprocess.run(_cli("identify", config, "--quiet"), capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Dask scheduler" in lines[0] and "Traceback" not in r.stderr


def test_a_local_cluster_started_by_pamid_gives_the_same_result(config):
    cfg = yaml.safe_load(config.read_text())
    cfg["ga"]["generations"] = 4
    config.write_text(yaml.safe_dump(cfg))
    _same(api.identify(config), api.identify(config, overrides={"compute": {"workers": 2}}))

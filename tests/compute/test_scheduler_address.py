"""``--scheduler`` and ``compute.scheduler`` are checked before a log is read or a kernel
compiled: a malformed address, a scheme pamid cannot use, a tls:// address without
certificates, a server that is not a Dask scheduler (garbage, HTTP, a huge frame, silence),
a scheduler without a worker and a run whose only worker dies are each one error line, in
a bounded time.

The configs name a log that does not exist: an error about the scheduler, not about the
log, shows that the log was not read first. Fake servers are small socket servers on
127.0.0.1 in a thread, stopped at the end of their test (or after a bounded lifetime).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.reliability.hostile import invoke, one_error_line, small_config, write


@pytest.fixture()
def no_log_config(tmp_path, root) -> dict:
    """A small identify config whose log does not exist (reading it would be an error)."""
    cfg = small_config(root, tmp_path)
    cfg["experiments"][0]["log"] = str(tmp_path / "missing.csv")
    return cfg


def _identify(tmp_path, cfg, *args):
    p = write(tmp_path, cfg)
    t0 = time.monotonic()
    r = invoke("identify", p, "--quiet", *args)
    return r, time.monotonic() - t0


LONG_HOST = "1" * 3000

BAD_ADDRESSES = {
    "no port": ("tcp://127.0.0.1", "port"),
    "port abc": ("tcp://127.0.0.1:abc", "port"),
    "port 0": ("tcp://127.0.0.1:0", "port"),
    "port too large": ("tcp://127.0.0.1:70000", "port"),
    "unbalanced [": ("tcp://[::1:8786", "["),
    "ipv6 without brackets": ("tcp://::1:8786", "bracket"),
    "path and query": ("tcp://h:1/x?y", "path"),
    "user part": ("tcp://u@h:1", "path"),
    "inproc": ("inproc://127.0.0.1/1/2", "inproc"),
    "ucx": ("ucx://127.0.0.1:8786", "ucx"),
    "unknown scheme": ("http://127.0.0.1:8786", "scheme"),
    "no scheme": ("127.0.0.1:8786", "scheme"),
    "3000-digit host": (f"tcp://{LONG_HOST}:8786", "host"),
    "bad host": ("tcp://a..b:8786", "host"),
    "control character": ("tcp://h\x1b[31m:8786", "control"),
    "tls without certificates": ("tls://127.0.0.1:8786", "compute.tls"),
}


@pytest.mark.parametrize("address,word", BAD_ADDRESSES.values(), ids=BAD_ADDRESSES.keys())
def test_a_bad_scheduler_option_is_one_line_before_the_logs_are_read(tmp_path, no_log_config, address, word):
    r, _ = _identify(tmp_path, no_log_config, "--scheduler", address)
    line = one_error_line(r.output, r.exit_code)
    assert "--scheduler" in line and word in line and "missing.csv" not in line
    assert LONG_HOST not in line and "\x1b" not in line


@pytest.mark.parametrize("name", ["port abc", "unbalanced [", "ucx", "3000-digit host", "tls without certificates"])
def test_a_bad_compute_scheduler_is_one_line_before_the_logs_are_read(tmp_path, no_log_config, name):
    address, word = BAD_ADDRESSES[name]
    no_log_config["compute"] = {"scheduler": address}
    r, _ = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "compute" in line and word in line and "missing.csv" not in line


def test_good_addresses_are_accepted_as_written():
    from pamid.compute.address import check_address

    for a in ("tcp://127.0.0.1:8786", "tcp://[::1]:8786", "tls://sched.example.org:8786", "TCP://h-1.b_c:1"):
        assert check_address(a) == a[:3].lower() + a[3:]


def test_tls_certificates_must_exist_and_tls_needs_a_tls_address(tmp_path, no_log_config):
    no_log_config["compute"] = {
        "scheduler": "tls://127.0.0.1:8786",
        "tls": {"ca_file": "ca.pem", "cert": "cert.pem", "key": "key.pem"},
    }
    r, _ = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "compute.tls.ca_file" in line and "ca.pem" in line and "missing.csv" not in line

    _self_signed(tmp_path)
    no_log_config["compute"]["tls"]["ca_file"] = "cert.pem"
    no_log_config["compute"]["scheduler"] = "tcp://127.0.0.1:8786"
    r, _ = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "tls://" in line and "missing.csv" not in line


def test_tls_files_that_are_not_certificates_are_one_line(tmp_path, no_log_config):
    for name in ("ca.pem", "cert.pem", "key.pem"):
        (tmp_path / name).write_text("not a certificate")
    no_log_config["compute"] = {
        "scheduler": "tls://127.0.0.1:8786",
        "tls": {"ca_file": "ca.pem", "cert": "cert.pem", "key": "key.pem"},
    }
    r, _ = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "compute.tls" in line and "PEM" in line and "missing.csv" not in line


def _self_signed(d: Path) -> tuple[Path, Path]:
    """A certificate for 127.0.0.1 and its key, made by the openssl command (skips without it)."""
    import shutil

    if shutil.which("openssl") is None:
        pytest.skip("no openssl command to make a certificate")
    cert, key = d / "cert.pem", d / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", cert, "-days", "2",
         "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"],
        check=True, capture_output=True, timeout=60,
    )  # fmt: skip
    return cert, key


# ---------------------------------------------------------------- servers that are not schedulers


@contextlib.contextmanager
def fake_server(send: bytes | None, lifetime_s: float = 30.0):
    """A TCP server on 127.0.0.1 that writes ``send`` to each connection it accepts (None:
    nothing) and keeps the connection open, never answering; yields its address. Stopped
    (sockets closed) on exit or after ``lifetime_s`` seconds, whichever comes first."""
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    server.settimeout(0.1)
    stop = threading.Event()
    accepted: list[socket.socket] = []

    def run() -> None:
        t_end = time.monotonic() + lifetime_s
        while not stop.is_set() and time.monotonic() < t_end:
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            accepted.append(conn)
            if send:
                with contextlib.suppress(OSError):
                    conn.sendall(send)
        for conn in accepted:
            conn.close()
        server.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(timeout=5)


FAKES = {
    "garbage": b"\x07garbage" * 64,
    "http": b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
    "a 2**62-byte frame": struct.pack("<Q", 2**62) + b"\0" * 64,
    "a 2**62-byte frame count": struct.pack("<Q", 1) + struct.pack("<Q", 2**62) + b"\0" * 64,
    "silence": None,
}


@pytest.mark.parametrize("send", FAKES.values(), ids=FAKES.keys())
def test_a_server_that_is_not_a_scheduler_is_one_line_in_bounded_time(tmp_path, no_log_config, send):
    with fake_server(send) as address:
        no_log_config["compute"] = {"scheduler": address, "connect_timeout_s": 1.5}
        r, elapsed = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "Dask scheduler" in line and address in line and "missing.csv" not in line
    assert elapsed < 10, elapsed
    if send is None:
        assert "compute.connect_timeout_s" in line


def test_the_scheduler_option_keeps_the_configs_timeouts(tmp_path, no_log_config):
    no_log_config["compute"] = {"workers": 1, "connect_timeout_s": 1}
    with fake_server(None) as address:
        r, elapsed = _identify(tmp_path, no_log_config, "--scheduler", address)
    line = one_error_line(r.output, r.exit_code)
    assert "1 s" in line and elapsed < 10, (line, elapsed)


# ---------------------------------------------------------------- a real scheduler


def _dask(*args) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]


def _wait_for(pred, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"{what} did not happen within {timeout} s")
        time.sleep(0.1)


@contextlib.contextmanager
def _started(args, log: Path):
    """A process of ``args`` in its own session, SIGKILLed (with its children) on exit."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    with open(log, "wb") as out:
        p = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        yield p
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)


@pytest.fixture()
def scheduler(tmp_path):
    """A `dask scheduler` on 127.0.0.1 without any worker; yields its address."""
    sched_file = tmp_path / "scheduler.json"
    args = _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", sched_file)
    with _started([str(a) for a in args], tmp_path / "scheduler.log"):
        _wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 60, "the scheduler start")
        yield json.loads(sched_file.read_text())["address"]


def test_a_scheduler_without_a_worker_is_one_line_after_worker_timeout_s(tmp_path, no_log_config, scheduler):
    no_log_config["compute"] = {"scheduler": scheduler, "worker_timeout_s": 1}
    r, elapsed = _identify(tmp_path, no_log_config)
    line = one_error_line(r.output, r.exit_code)
    assert "no worker" in line and "compute.worker_timeout_s" in line and "missing.csv" not in line
    assert elapsed < 30, elapsed


def test_a_tls_scheduler_is_reached_with_its_certificates(tmp_path, no_log_config):
    cert, key = _self_signed(tmp_path)
    sched_file = tmp_path / "scheduler.json"
    args = _dask(
        "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--protocol", "tls",
        "--tls-ca-file", cert, "--tls-cert", cert, "--tls-key", key, "--scheduler-file", sched_file,
    )  # fmt: skip
    with _started([str(a) for a in args], tmp_path / "scheduler.log"):
        _wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 60, "the scheduler start")
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tls://")
        tls = {"ca_file": str(cert), "cert": str(cert), "key": str(key)}
        no_log_config["compute"] = {"scheduler": address, "tls": tls, "connect_timeout_s": 5, "worker_timeout_s": 0.5}
        r, _ = _identify(tmp_path, no_log_config)
        line = one_error_line(r.output, r.exit_code)
        assert "no worker" in line  # the TLS handshake and the identity call went through
        no_log_config["compute"] = {"workers": 1, "connect_timeout_s": 5}
        r, elapsed = _identify(tmp_path, no_log_config, "--scheduler", address.replace("tls://", "tcp://"))
        line = one_error_line(r.output, r.exit_code)
        assert "does not answer as a Dask scheduler" in line and elapsed < 15


@pytest.mark.slow
def test_a_run_whose_only_worker_is_killed_is_one_line(tmp_path, root, scheduler):
    from pamid import api
    from pamid.errors import ComputeError

    cfg = small_config(root, tmp_path)
    cfg["ga"] = {"population": 8, "generations": 100_000, "polish": {"enabled": False}}
    cfg["compute"] = {"scheduler": scheduler, "worker_timeout_s": 2}
    config = write(tmp_path, cfg)
    args = _dask("worker", scheduler, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1")
    with _started([str(a) for a in args], tmp_path / "worker.log") as worker:
        killed: list[float] = []

        def progress(p) -> bool:
            if p.generation == 2 and not killed:
                os.killpg(worker.pid, signal.SIGKILL)
                worker.wait(timeout=30)
                killed.append(time.monotonic())
            return False

        with pytest.raises(ComputeError) as info:
            api.identify(config, progress=progress)
    assert killed and time.monotonic() - killed[0] < 30
    line = info.value.one_line()
    assert "worker" in line and "compute.worker_timeout_s" in line and "\n" not in line
    r = invoke("identify", config, "--quiet", "--scheduler", scheduler, "--generations", "3")
    one_error_line(r.output, r.exit_code)  # the CLI: no worker any more, one line

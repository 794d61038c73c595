"""The ``pamid`` command under a hostile environment: numba and matplotlib settings, missing
or unusable home and cache folders, odd streams, low resource limits, huge counts, control
characters in user text and usage errors. Each is one ``error:`` line (or one ``warning:``
line and a normal run), never a traceback, an internal error, stray output or a hang.

Most run ``python -m pamid`` in a subprocess with a changed environment; those that finish
a run (a few seconds each, the kernels loaded from numba's cache) are marked slow.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.reliability.hostile import invoke, one_error_line, small_config, write

TIMEOUT_S = 240


@pytest.fixture()
def cfg(tmp_path, root) -> Path:
    """A small identify config (one log of 200 rows, GA 4 x 1, no polish)."""
    c = small_config(root, tmp_path)
    c["ga"]["polish"] = {"enabled": False}
    return write(tmp_path, c)


def _env(changes: dict[str, str | None]) -> dict[str, str]:
    env = dict(os.environ)
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def _pamid(*args, env=None, preexec=None, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "pamid", *map(str, args)],
        env=_env(env or {}),
        stdout=stdout,
        stderr=stderr,
        text=True,
        timeout=TIMEOUT_S,
        preexec_fn=preexec,
        cwd=cwd,
    )


def _one_line(r, word: str, code: int = 1) -> str:
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert word in lines[0], lines[0]
    return lines[0]


def _tbb_installed() -> bool:
    try:
        import numba.np.ufunc.tbbpool  # noqa: F401
    except Exception:
        return False
    return True


BAD_NUMBA = {
    "threads 0": ("NUMBA_NUM_THREADS", "0"),
    "threads -1": ("NUMBA_NUM_THREADS", "-1"),
    "threads abc": ("NUMBA_NUM_THREADS", "abc"),
    "layer bogus": ("NUMBA_THREADING_LAYER", "bogus"),
    "layer tbb": ("NUMBA_THREADING_LAYER", "tbb"),
    "no jit": ("NUMBA_DISABLE_JIT", "1"),
    "opt 9": ("NUMBA_OPT", "9"),
}


@pytest.mark.parametrize("name,value", BAD_NUMBA.values(), ids=BAD_NUMBA.keys())
def test_a_numba_setting_pamid_cannot_run_with_is_one_line(cfg, tmp_path, name, value):
    if value == "tbb" and _tbb_installed():
        pytest.skip("TBB is installed: the tbb layer works")
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", env={name: value})
    line = _one_line(r, name)
    assert "environment variable" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_an_unknown_mplbackend_is_one_warning_and_the_plots_are_written(cfg, tmp_path):
    c = yaml.safe_load(cfg.read_text())
    cfg.write_text(yaml.safe_dump({**c, "plots": True}))
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", env={"MPLBACKEND": "bogus"})
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning:") and "MPLBACKEND" in lines[0], r.stderr
    assert list((tmp_path / "o").glob("fit_*.png"))


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,value", [("OMP_NUM_THREADS", "0"), ("OMP_NUM_THREADS", "abc"), ("MKL_NUM_THREADS", "-1")]
)
def test_a_bad_thread_count_of_the_openmp_runtime_is_one_warning(cfg, tmp_path, name, value):
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", env={name: value, "NUMBA_THREADING_LAYER": "omp"})
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning:") and name in lines[0], r.stderr


def _no_stray_files(tmp: Path, out: Path) -> None:
    """Nothing but ``out`` (and the config and log) was written under ``tmp``'s home and temp."""
    leftovers = [p for p in (tmp / "tmp").rglob("*")]
    assert not leftovers, leftovers
    assert not [p for p in (tmp / "home").rglob("*")] if (tmp / "home").is_dir() else True


@pytest.mark.slow
@pytest.mark.parametrize("home", ["a file", "empty", "unset"])
def test_an_unusable_home_gives_a_quiet_run_that_writes_only_its_output(cfg, tmp_path, home):
    (tmp_path / "tmp").mkdir()
    value = {"a file": str(tmp_path / "home-file"), "empty": "", "unset": None}[home]
    (tmp_path / "home-file").write_text("not a folder")
    env = {"HOME": value, "TMPDIR": str(tmp_path / "tmp"), "XDG_CACHE_HOME": None, "XDG_CONFIG_HOME": None}
    env["MPLCONFIGDIR"] = None
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", env=env, cwd=tmp_path / "tmp")
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr  # no matplotlib or numba complaint
    assert (tmp_path / "home-file").read_text() == "not a folder"
    _no_stray_files(tmp_path, tmp_path / "o")


def _unshare_ro() -> list[str]:
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("needs root and unshare to mount folders read-only in a private mount namespace")
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True, timeout=30)
    if probe.returncode != 0:
        pytest.skip("unshare -m is not allowed here")
    return ["unshare", "-m"]


@pytest.mark.slow
def test_a_read_only_install_and_home_with_a_cold_cache_compile_into_a_temporary_cache(cfg, tmp_path, root):
    """The installation's source folder and the home folder mounted read-only (in a private
    mount namespace), no user cache: the replay kernel compiles into a temporary folder, said
    once, the compile is announced, and the run succeeds; nothing is left behind."""
    unshare = _unshare_ro()
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    tmp.mkdir()
    src = Path(__import__("pamid").__file__).resolve().parent
    script = (
        f"mount --bind -o ro {src} {src} && mount --bind -o ro {home} {home} && "
        f"exec {sys.executable} -m pamid simulate {cfg} -o {tmp_path / 'o'}"
    )
    env = _env({"HOME": str(home), "TMPDIR": str(tmp), "XDG_CACHE_HOME": None, "NUMBA_CACHE_DIR": None})
    env.pop("MPLCONFIGDIR", None)
    r = subprocess.run([*unshare, "sh", "-c", script], env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 2 and lines[0].startswith("warning:") and "compiled-kernel cache" in lines[0], r.stderr
    assert lines[1].startswith("compiling the simulator for this machine, once"), r.stderr  # the cold cache said
    assert not list(tmp.iterdir()) and not list(home.iterdir())


def test_no_writable_cache_folder_at_all_is_one_line(monkeypatch):
    from pamid import environment
    from pamid.errors import ConfigError

    monkeypatch.setattr(environment, "_writable", lambda folder: False)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    problems = environment.refusals()
    assert problems and isinstance(problems[-1], ConfigError)
    assert "NUMBA_CACHE_DIR" in problems[-1].one_line()


@pytest.mark.slow
def test_an_ascii_terminal_shows_a_non_ascii_out_path_escaped(cfg, tmp_path):
    out = tmp_path / "résultats"
    r = _pamid("identify", cfg, "--quiet", "-o", out, env={"PYTHONIOENCODING": "ascii"})
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "r\\xe9sultats" in r.stdout, (r.stdout, r.stderr)
    assert (out / "params.yaml").exists()


@pytest.mark.slow
@pytest.mark.parametrize("json_output", [False, True])
def test_stdout_into_a_closed_pipe_exits_quietly(cfg, tmp_path, json_output):
    p = subprocess.Popen(
        [sys.executable, "-m", "pamid", "identify", cfg, "--quiet", "-o", tmp_path / "o"]
        + (["--json"] if json_output else []),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    p.stdout.close()  # the reader has gone, as in `pamid ... | true`
    _, err = p.communicate(timeout=TIMEOUT_S)
    assert p.returncode in (0, 1) and err == "", err
    assert (tmp_path / "o" / "params.yaml").exists()


@pytest.mark.slow
def test_a_closed_stderr_is_no_error(cfg, tmp_path):
    r = _pamid("identify", cfg, "-o", tmp_path / "o", preexec=lambda: os.close(2), stderr=None)
    assert r.returncode == 0 and "results in" in r.stdout
    for f in (tmp_path / "o").iterdir():  # no stray text in an output file that took fd 2
        if f.suffix in (".yaml", ".md", ".json", ".csv"):
            assert "gen 0/1" not in f.read_text(errors="replace")


def _limit(kind, value):
    def set_limit():
        resource.setrlimit(kind, (value, value))

    return set_limit


def test_an_open_file_limit_too_low_for_the_workers_is_one_line(cfg, tmp_path):
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", "--workers", "1",
               preexec=_limit(resource.RLIMIT_NOFILE, 16))  # fmt: skip
    _one_line(r, "ulimit -n")


def test_an_address_space_limit_too_low_is_one_out_of_memory_line(cfg, tmp_path):
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", preexec=_limit(resource.RLIMIT_AS, 800 * 2**20))
    line = _one_line(r, "out of memory")
    assert "ulimit -v" in line


def test_a_memory_error_is_one_out_of_memory_line(cfg, monkeypatch):
    from pamid import api

    def exhausted(*args, **kwargs):
        raise MemoryError("Unable to allocate 6.34 EiB for an array")

    monkeypatch.setattr(api, "identify", exhausted)
    r = invoke("identify", cfg, "--quiet", "--force")
    line = one_error_line(r.output, r.exit_code)
    assert "out of memory" in line and "6.34 EiB" in line


def test_a_population_that_does_not_fit_in_memory_is_refused_before_it_is_allocated(cfg, monkeypatch):
    monkeypatch.setenv("PAMID_MEMORY_MB", "50")
    r = invoke("identify", cfg, "--quiet", "--population", "1000000", "--generations", "1")
    line = one_error_line(r.output, r.exit_code)
    assert "out of memory" in line and "ga.population" in line and "1,000,000" in line


def test_the_population_estimate_covers_a_measured_run():
    from pamid.ga.budget import population_bytes

    # the arm, 1,000,000 individuals: 0.73 GB measured above the resident memory of 20,000
    assert 0.73e9 <= population_bytes(1_000_000, 9, 3) <= 1.5e9


@pytest.mark.parametrize(
    "option,value,words",
    [
        ("--generations", str(2**70), ("generations",)),
        ("--workers", str(4 * (os.cpu_count() or 1) + 1), ("per CPU core", "256")),
    ],
)
def test_huge_counts_are_one_line(cfg, tmp_path, option, value, words):
    r = _pamid("identify", cfg, "--quiet", "-o", tmp_path / "o", option, value)  # in a subprocess: bounded in time
    line = _one_line(r, option.removeprefix("--")[:6])
    assert any(w in line for w in words), line


def test_a_newline_in_a_path_cannot_forge_a_second_error_line(tmp_path):
    bad = tmp_path / "x\nerror: forged\x1b[31m.yaml"
    r = invoke("identify", bad, "--quiet")
    line = one_error_line(r.output, r.exit_code)
    assert "\\n" in line and "\\x1b" in line


def test_a_null_output_dir_says_it_is_null(tmp_path, root):
    c = small_config(root, tmp_path)
    text = write(tmp_path, c).read_text().replace(f"output_dir: {c['output_dir']}", "output_dir: ~")
    p = write(tmp_path, text)
    r = invoke("identify", p, "--quiet")
    line = one_error_line(r.output, r.exit_code)
    assert "output_dir" in line and "null" in line and "got None" not in line


@pytest.mark.parametrize(
    "args",
    [["identify", "--bogus", "x"], ["identify"], ["bogus"], ["identify", "c.yaml", "--population"]],
    ids=["unknown option", "missing argument", "unknown command", "option without value"],
)
def test_a_usage_error_is_one_line(args, tmp_path):
    r = _pamid(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "--help" in lines[0], r.stderr
    assert "╭" not in r.stderr and r.stdout == ""

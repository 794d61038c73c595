"""A run folder pamid owns only in part: it replaces its own files and nothing else.

* ``--force`` replaces the files pamid wrote (and that are unchanged since), never a user's
  file, a changed result file, one of the run's inputs, a symbolic link's target outside
  the folder or what is under a mount point inside it.
* Every refusal comes before the search (the search function is never called) and leaves
  the folder as it was: no lock file, no staging folder.
* The folder is never renamed: a symbolic link to it, a mount point at or inside it and a
  process working in it keep working, and nothing is written beside it.
* A set killed while it is moved into place is finished by the next command.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from pamid import api
from pamid.io import writers
from pamid.io.writers import LOCK_NAME, SET_NAME, STAGE_PREFIX, lock_folder, publish_set, read_set, write_text

from .hostile import invoke, one_error_line, small_config, write
from .test_run_folder import _HOLDER, SRC


def _config(tmp_path: Path, root: Path, out: Path | None = None, **extra) -> Path:
    cfg = small_config(root, tmp_path)
    cfg["ga"] = {"population": 4, "generations": 1, "polish": {"enabled": False}}
    cfg.setdefault("simulator", {})["step_check"] = "off"  # the folder is tested here, not the fit
    if out is not None:
        cfg["output_dir"] = str(out)
    cfg.update(extra)
    return write(tmp_path, cfg)


def _listing(folder: Path) -> dict[str, tuple]:
    """Every entry below ``folder`` (not following links): kind, size, inode and content hash."""
    seen = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            seen[str(p.relative_to(folder))] = (
                p.is_symlink(),
                p.is_dir(),
                st.st_size,
                st.st_ino,
                writers.file_digest(p),
            )
    return seen


@pytest.fixture()
def no_search(monkeypatch):
    """Fail the test if a command reaches its search or simulation."""

    def refuse(*args, **kwargs):
        raise AssertionError("the command ran its search: the refusal should have come first")

    for name in ("identify", "simulate", "assess", "tune_controller", "control"):
        monkeypatch.setattr(api, name, refuse)


@pytest.fixture(scope="module")
def _finished_once(tmp_path_factory, root) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("finished")
    out = d / "run"
    cfg = _config(d, root, out, plots=True)  # a whole set: figures too
    res = invoke("identify", cfg, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    return cfg, out


@pytest.fixture()
def finished(_finished_once, tmp_path) -> tuple[Path, Path]:
    """A config and the folder of its finished identify run (a copy of one run: the set
    record's checksums hold for a copy)."""
    import shutil

    cfg, out = _finished_once
    shutil.copy2(cfg.parent / "log.csv", tmp_path / "log.csv")
    text = cfg.read_text().replace(str(cfg.parent / "log.csv"), str(tmp_path / "log.csv"))
    mine = write(tmp_path, text)
    shutil.copytree(out, tmp_path / "run", symlinks=True)
    return mine, tmp_path / "run"


def test_assess_force_keeps_the_parameter_file_it_reads_and_the_identify_set(finished):
    """``assess --params OUT/params.yaml --out OUT --force``: the parameter file, the history,
    the traces and the fit plots of the identify run stay, unchanged."""
    cfg, out = finished
    before = _listing(out)
    res = invoke("assess", cfg, "--params", out / "params.yaml", "--out", out, "--force", "--no-profiles", "--quiet")
    assert res.exit_code == 0, res.output
    after = _listing(out)
    for name in ("params.yaml", "history.parquet", "traces.parquet", "convergence.png", "fit_short.png"):
        assert after.get(name) == before[name], name
    assert (out / "uncertainty.json").is_file()
    record = read_set(out)
    assert record["command"] == "assess" and "params.yaml" in record["owned"]
    assert record["owned"]["params.yaml"]["command"] == "identify"


def test_simulate_force_over_an_identify_folder_keeps_what_it_does_not_write(finished):
    cfg, out = finished
    before = _listing(out)
    res = invoke("simulate", cfg, "--params", out / "params.yaml", "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)  # params.yaml is an input that simulate would overwrite
    assert "params.yaml" in line and "input" in line
    assert _listing(out) == before
    params = out.parent / "p.yaml"
    params.write_bytes((out / "params.yaml").read_bytes())
    res = invoke("simulate", cfg, "--params", params, "--out", out, "--force", "--quiet")
    assert res.exit_code == 0, res.output
    after = _listing(out)
    assert after["history.parquet"] == before["history.parquet"]
    assert after["convergence.png"] == before["convergence.png"]
    assert (out / "simulated.csv").is_file()


def test_force_leaves_a_users_own_files_alone(tmp_path, root, no_search):
    """A folder holding the user's own ``summary.md`` and ``params.yaml`` (no record that pamid
    wrote them): ``--force`` is refused before the search, naming them, and nothing changes."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.md").write_text("my notes\n")
    (out / "params.yaml").write_text("J_S: 1\n")
    before = _listing(out)
    res = invoke("identify", _config(tmp_path, root), "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "params.yaml" in line and "summary.md" in line and "not pamid's" in line
    assert _listing(out) == before  # no lock file either


def test_force_refuses_a_result_file_changed_since_pamid_wrote_it(finished, no_search):
    cfg, out = finished
    (out / "summary.md").write_text("my own words\n")
    before = _listing(out)
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "summary.md" in line and "changed" in line
    assert _listing(out) == before


def test_force_keeps_a_users_file_and_its_inode(finished):
    """A user's own file beside the results is left as it is (same inode, same content: never
    copied, linked or rewritten), and a result file is replaced by a new one."""
    cfg, out = finished
    (out / "notes.txt").write_text("mine\n")
    ino = (out / "notes.txt").stat().st_ino
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 9)
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").stat().st_ino == ino and (out / "notes.txt").read_text() == "mine\n"
    assert "notes.txt" not in read_set(out)["owned"]
    assert not [p for p in out.iterdir() if p.name.startswith(STAGE_PREFIX)]


def test_a_symlinked_checkpoint_folder_is_refused_and_its_target_untouched(tmp_path, root, no_search):
    other = tmp_path / "other-run" / "checkpoint"
    other.mkdir(parents=True)
    (other / "checkpoint-000001-abc.npz").write_bytes(b"x" * 10)
    (other / "checkpoint.json").write_text('{"generation": 1}')
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint").symlink_to(other)
    before = _listing(other)
    res = invoke("identify", _config(tmp_path, root), "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "checkpoint" in line and "symbolic link" in line
    assert _listing(other) == before


@pytest.mark.parametrize("command", ["identify", "simulate"])
def test_a_log_inside_out_that_the_results_would_overwrite_is_refused_first(tmp_path, root, no_search, command):
    out = tmp_path / "out"
    out.mkdir()
    cfg = small_config(root, tmp_path)
    name = "traces.parquet" if command == "identify" else "simulated.csv"
    import pandas as pd

    frame = pd.read_csv(cfg["experiments"][0]["log"])
    log = out / name
    if name.endswith(".parquet"):
        frame.to_parquet(log)
    else:
        frame.to_csv(log, index=False)
    before = _listing(out)
    if command == "identify":
        cfg["experiments"][0]["log"] = str(log)
        res = invoke("identify", write(tmp_path, cfg), "--out", out, "--force", "--quiet")
    else:
        res = invoke("simulate", write(tmp_path, cfg), "--log", log, "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert name in line and "input" in line
    assert _listing(out) == before


def test_a_symlinked_out_gets_the_results_in_its_target(tmp_path, root):
    target = tmp_path / "real"
    target.mkdir()
    (target / "notes.txt").write_text("mine\n")
    link = tmp_path / "link"
    link.symlink_to(target)
    cfg = _config(tmp_path, root)
    res = invoke("identify", cfg, "--out", link, "--force", "--quiet")
    assert res.exit_code == 0, res.output
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert (target / "params.yaml").is_file() and (target / "notes.txt").read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["real", "link", "c.yaml", "log.csv"])


def test_out_dot_dotdot_and_sub_dotdot_work(tmp_path, root, monkeypatch):
    """``--out .`` in an empty working folder, ``--out ..`` and ``--out proj/sub/..`` (with
    ``--force``: they hold the working folder): the results land there, nothing else moves."""
    cfg = _config(tmp_path, root)
    work = tmp_path / "proj" / "sub"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    res = invoke("identify", cfg, "--out", ".", "--quiet")
    assert res.exit_code == 0, res.output
    assert (work / "params.yaml").is_file()
    res = invoke("identify", cfg, "--out", "..", "--force", "--quiet")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "proj" / "params.yaml").is_file() and (work / "params.yaml").is_file()
    monkeypatch.chdir(tmp_path)
    res = invoke("identify", cfg, "--out", "proj/sub/..", "--force", "--quiet", "--seed", 3)
    assert res.exit_code == 0, res.output
    assert read_set(tmp_path / "proj")["command"] == "identify"
    assert not [p for p in tmp_path.rglob(".*pamid-new*")]


@contextlib.contextmanager
def _tmpfs(where: Path):
    where.mkdir(parents=True, exist_ok=True)
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "pamid-test", str(where)], capture_output=True)
    except OSError as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_mount_inside_out_is_untouched_and_out_may_be_a_mount_point(tmp_path, root):
    cfg = _config(tmp_path, root)
    out = tmp_path / "run"
    with _tmpfs(out / "data") as mnt:
        (mnt / "keep.txt").write_text("on the mount\n")
        before = _listing(mnt)
        res = invoke("identify", cfg, "--out", out, "--force", "--quiet")
        assert res.exit_code == 0, res.output
        assert _listing(mnt) == before
    with _tmpfs(tmp_path / "mnt") as mnt:
        (mnt / "keep.txt").write_text("mine\n")
        res = invoke("identify", cfg, "--out", mnt, "--force", "--quiet")
        assert res.exit_code == 0, res.output
        assert (mnt / "params.yaml").is_file() and (mnt / "keep.txt").read_text() == "mine\n"


_APPENDER = """
import os, sys, time
os.chdir(sys.argv[1])
n = 0
end = time.time() + float(sys.argv[2])
while time.time() < end:
    with open("app.log", "a") as fh:
        fh.write(f"line {n}\\n")
    n += 1
    time.sleep(0.002)
print(n)
"""


def test_a_process_appending_in_the_folder_loses_no_line(finished):
    """Another process that appends to a log by a relative path (its working folder is the
    output folder) during a ``--force`` rerun: every line it wrote is in the file."""
    cfg, out = finished
    proc = subprocess.Popen([sys.executable, "-c", _APPENDER, str(out), "3"], stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 5)
    written = int(proc.communicate(timeout=60)[0])
    assert res.exit_code == 0, res.output
    lines = (out / "app.log").read_text().splitlines()
    assert len(lines) == written and lines[-1] == f"line {written - 1}"


def test_a_refused_run_creates_no_lock_file(tmp_path, root, no_search):
    """A non-empty folder without ``--force`` is refused and left without a ``.pamid.lock``;
    so is ``/`` (where a lock file must not appear)."""
    out = tmp_path / "full"
    out.mkdir()
    (out / "x.txt").write_text("x")
    cfg = _config(tmp_path, root)
    res = invoke("identify", cfg, "--out", out, "--quiet")
    assert "--force" in one_error_line(res.output, res.exit_code)
    assert sorted(p.name for p in out.iterdir()) == ["x.txt"]
    had_lock = Path("/", LOCK_NAME).exists()
    res = invoke("identify", cfg, "--out", "/", "--quiet")
    one_error_line(res.output, res.exit_code)
    assert Path("/", LOCK_NAME).exists() == had_lock


def test_an_overlong_name_and_a_file_in_the_way_are_one_line_before_the_search(tmp_path, root, no_search):
    cfg = _config(tmp_path, root)
    res = invoke("identify", cfg, "--out", tmp_path / ("x" * 300), "--quiet")
    assert "longer than" in one_error_line(res.output, res.exit_code)
    (tmp_path / "afile").write_text("x")
    res = invoke("identify", cfg, "--out", tmp_path / "afile" / "sub", "--quiet")
    one_error_line(res.output, res.exit_code)
    res = invoke("identify", cfg, "--out", tmp_path / "afile", "--quiet")
    assert "not a directory" in one_error_line(res.output, res.exit_code)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes anywhere: no permission test")
def test_an_unwritable_folder_is_refused_before_the_search(tmp_path, root, no_search):  # pragma: no cover - non-root
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        res = invoke("identify", _config(tmp_path, root), "--out", locked / "out", "--quiet")
        one_error_line(res.output, res.exit_code)
    finally:
        locked.chmod(0o755)


def _three(d: Path, tag: str) -> None:
    for name in ("a.txt", "b.txt", "c.txt"):
        write_text(d / name, tag)


@pytest.mark.parametrize("moves", [0, 1, 2, 3])
def test_a_set_killed_while_moved_into_place_is_finished_by_the_next_command(tmp_path, monkeypatch, moves):
    """A kill (here: an exception no handler catches) after ``moves`` of the new set's files
    are in place leaves the journal; the next lock of the folder finishes the set."""
    out = tmp_path / "run"
    publish_set(out, lambda d: _three(d, "old"), command="t")
    real = os.replace
    count = {"n": 0}

    class Killed(BaseException):
        pass

    def dying(src, dst):
        if Path(src).parent.name.startswith(STAGE_PREFIX) and Path(dst).parent == out:
            if count["n"] == moves:
                raise Killed
            count["n"] += 1
        return real(src, dst)

    monkeypatch.setattr(writers.os, "replace", dying)
    with pytest.raises(Killed):
        publish_set(out, lambda d: _three(d, "new"), command="t")
    monkeypatch.setattr(writers.os, "replace", real)
    assert [p for p in out.iterdir() if p.name.startswith(STAGE_PREFIX)]  # the journal is there
    with lock_folder(out):
        pass
    assert [(out / n).read_text() for n in ("a.txt", "b.txt", "c.txt")] == ["new"] * 3
    assert read_set(out)["files"] == ["a.txt", "b.txt", "c.txt"]
    assert not [p for p in out.iterdir() if p.name.startswith(STAGE_PREFIX)]
    assert sorted(p.name for p in out.iterdir()) == sorted([SET_NAME, "a.txt", "b.txt", "c.txt"])  # no lock left


def test_a_users_file_that_appears_during_the_run_keeps_the_results_aside(tmp_path):
    """A file of a result's name that is not pamid's when the set is written: nothing is
    replaced, the new set is kept whole in a visible folder, one error names both."""
    out = tmp_path / "run"
    publish_set(out, lambda d: _three(d, "old"), command="t")
    (out / "b.txt").write_text("the user's now")
    with pytest.raises(writers.OutputError, match="b.txt") as info:
        publish_set(out, lambda d: _three(d, "new"), command="t")
    aside = [p for p in out.iterdir() if p.name.startswith("pamid-results-")]
    assert len(aside) == 1 and aside[0].name in str(info.value)
    assert [(aside[0] / n).read_text() for n in ("a.txt", "b.txt", "c.txt")] == ["new"] * 3
    assert (out / "a.txt").read_text() == "old" and (out / "b.txt").read_text() == "the user's now"


def test_a_planted_staging_folder_cannot_move_or_remove_what_is_not_pamids(tmp_path):
    """A ``.pamid-staging-*`` folder with a crafted record (names with ``..``, absolute paths,
    a user's file to remove or to overwrite): the next lock moves and removes nothing outside
    pamid's own files, inside the folder or beside it."""
    out = tmp_path / "run"
    publish_set(out, lambda d: _three(d, "old"), command="t")
    (out / "mine.txt").write_text("the user's")
    (tmp_path / "outside.txt").write_text("beside the folder")
    stage = out / f"{STAGE_PREFIX}999"
    stage.mkdir()
    (stage / "mine.txt").write_text("overwritten?")
    (stage / "evil").write_text("moved out?")
    record = {
        "files": ["mine.txt", "../evil", str(tmp_path / "abs-evil"), "a.txt"],
        "remove": [["../outside.txt", writers.file_digest(tmp_path / "outside.txt")], ["mine.txt", "0" * 64]],
        "owned": {},
    }
    (stage / "a.txt").write_text("new")
    (stage / SET_NAME).write_text(json.dumps(record))
    (stage / writers.STAGE_MARK).write_text("pid 999\n")  # an adversary who knows the format
    before = (tmp_path / "outside.txt").read_text()
    with lock_folder(out):
        pass
    assert (out / "mine.txt").read_text() == "the user's"
    assert (tmp_path / "outside.txt").read_text() == before
    assert not (tmp_path / "evil").exists() and not (tmp_path / "abs-evil").exists()
    assert (out / "a.txt").read_text() == "new"  # pamid's own file: the roll-forward's to replace
    assert not stage.exists()


def test_a_run_refused_after_the_lock_leaves_no_folder_it_created(tmp_path, root):
    """A parameter file refused once the folder is locked: the folder the run created is gone
    again (nothing but the lock was in it); an existing folder stays."""
    cfg = _config(tmp_path, root)
    bad = tmp_path / "bad.yaml"
    bad.write_text("J_S: yes\n")
    out = tmp_path / "new" / "sub"
    res = invoke("simulate", cfg, "--params", bad, "--out", out, "--quiet")
    one_error_line(res.output, res.exit_code)
    assert not out.exists()
    out.mkdir(parents=True)
    res = invoke("simulate", cfg, "--params", bad, "--out", out, "--quiet")
    one_error_line(res.output, res.exit_code)
    assert out.is_dir() and not list(out.iterdir())  # as it was: no lock file either


def _fake_record(out: Path, owned: dict, command: str = "simulate") -> None:
    (out / SET_NAME).write_text(json.dumps({"version": 2, "command": command, "files": [], "owned": owned}))


@pytest.mark.parametrize(
    "record",
    [
        {"notes.txt": {"command": "simulate"}},
        {"notes.txt": {"command": "simulate", "sha256": None}},
        "old",
    ],
)
def test_a_record_without_a_checksum_never_makes_a_users_file_pamids(finished, record):
    """A set record (hand-made, or of a pamid before checksums) that lists a user's file
    without a SHA-256: ``--force`` leaves the file alone."""
    cfg, run = finished
    out = run.parent / "t1"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    if record == "old":
        (out / SET_NAME).write_text(json.dumps({"command": "simulate", "files": ["notes.txt"]}))
    else:
        _fake_record(out, record)
    res = invoke("simulate", cfg, "--params", run / "params.yaml", "--out", out, "--force", "--quiet")
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "mine\n"


def test_a_set_killed_mid_move_is_finished_by_the_next_force_run(finished, monkeypatch):
    """SIGKILL (here: an uncatchable exception) after 3 of a rerun's files are moved into
    place: the next ``--force`` run finishes the killed set first, then runs."""
    cfg, out = finished
    real = os.replace
    count = {"n": 0}

    class Killed(BaseException):
        pass

    def dying(src, dst):
        if Path(src).parent.name.startswith(STAGE_PREFIX) and Path(dst).parent == out:
            if count["n"] == 3:
                raise Killed
            count["n"] += 1
        return real(src, dst)

    monkeypatch.setattr(writers.os, "replace", dying)
    with pytest.raises(Killed):
        invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 7)
    monkeypatch.setattr(writers.os, "replace", real)
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 8)
    assert res.exit_code == 0, res.output
    assert "seed 8" in (out / "summary.md").read_text()
    assert not [p for p in out.iterdir() if p.name.startswith(STAGE_PREFIX)]


def test_an_input_linked_from_outside_into_out_is_not_overwritten(finished, tmp_path, no_search):
    cfg, out = finished
    link = tmp_path / "lnk.yaml"
    link.symlink_to(out / "params.yaml")
    before = _listing(out)
    res = invoke("simulate", cfg, "--params", link, "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "params.yaml" in line and "input" in line
    assert _listing(out) == before


def test_a_users_staging_like_folder_is_left_alone(finished):
    """Folders named like pamid's staging (``.pamid-staging-backup``, ``.pamid-staging-123``)
    that pamid did not make are never removed."""
    cfg, out = finished
    for name in (".pamid-staging-backup", ".pamid-staging-123"):
        (out / name).mkdir()
        (out / name / "thesis.tex").write_text("important")
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 4)
    assert res.exit_code == 0, res.output
    for name in (".pamid-staging-backup", ".pamid-staging-123"):
        assert (out / name / "thesis.tex").read_text() == "important"


def test_a_users_file_of_a_name_the_run_does_not_write_is_not_in_the_way(finished):
    cfg, out = finished
    (out / "fit_my_drawing.png").write_bytes(b"\x89PNG mine")
    res = invoke("identify", cfg, "--out", out, "--force", "--quiet", "--seed", 5)
    assert res.exit_code == 0, res.output
    assert (out / "fit_my_drawing.png").read_bytes() == b"\x89PNG mine"


def test_resume_checks_the_folder_before_the_search(finished, no_search):
    cfg, out = finished
    (out / "summary.md").write_text("my notes\n")
    res = invoke("identify", cfg, "--resume", out, "--generations", 3, "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "summary.md" in line and "not pamid's" in line


@pytest.mark.parametrize("kind", ["folder", "fifo", "link"])
def test_a_set_record_that_is_not_a_file_is_refused_before_the_search(tmp_path, root, no_search, kind):
    out = tmp_path / "run"
    out.mkdir()
    rec = out / SET_NAME
    if kind == "folder":
        rec.mkdir()
    elif kind == "fifo":
        os.mkfifo(rec)
    else:
        rec.symlink_to("/dev/zero")
    res = invoke("identify", _config(tmp_path, root), "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert SET_NAME in line and "not a plain file" in line


def test_a_failed_run_removes_the_parent_folders_it_created(tmp_path, root):
    cfg = _config(tmp_path, root)
    bad = tmp_path / "bad.yaml"
    bad.write_text("J_S: yes\n")
    res = invoke("simulate", cfg, "--params", bad, "--out", tmp_path / "newA" / "newB", "--quiet")
    one_error_line(res.output, res.exit_code)
    assert not (tmp_path / "newA").exists()


def test_a_folder_in_use_is_named_as_in_use_not_as_interrupted(tmp_path, root):
    """While another run holds the folder (its checkpoint already there), a second run is told
    that another process writes there, not that the folder holds an interrupted run."""
    out = tmp_path / "busy"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "checkpoint.json").write_text('{"generation": 0}')
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.format(src=SRC, folder=str(out))], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        res = invoke("identify", _config(tmp_path, root), "--out", out, "--quiet")
        assert "another pamid process is writing" in one_error_line(res.output, res.exit_code)
    finally:
        holder.kill()
        holder.wait()


def test_a_loop_of_links_as_out_is_named(tmp_path, root, no_search):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    res = invoke("identify", _config(tmp_path, root), "--out", a, "--quiet")
    assert "loop" in one_error_line(res.output, res.exit_code)


def test_synth_does_not_overwrite_another_commands_results(finished, root, tmp_path):
    cfg, out = finished
    synth = yaml.safe_load((root / "configs" / "synth-sample.yaml").read_text())
    synth["logs"] = [{"name": "p", "configuration": "short", "path": "params.yaml"}]
    synth["duration_s"] = 1.0
    before = (out / "params.yaml").read_bytes()
    res = invoke("synth", write(tmp_path, synth, "s.yaml"), "--out", out, "--force", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "result of pamid identify" in line
    assert (out / "params.yaml").read_bytes() == before

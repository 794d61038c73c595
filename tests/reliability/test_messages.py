"""Outcomes said as they are: no numpy warning lines, a run without a valid candidate is an
error, a finished run is not an interrupted one, a refused resume says why, and a time
column that looks like milliseconds declared as seconds is one warning line."""

from __future__ import annotations

import copy

import pandas as pd
import pytest

from .hostile import invoke, one_error_line, small_config, write


@pytest.fixture()
def cfg(tmp_path, root):
    c = small_config(root, tmp_path)
    c["ga"] = {"population": 4, "generations": 2, "checkpoint_every": 1}
    return c


def _huge_bounds(c, d):
    c["parameters"] = {"J_S": {"lower": -1e308, "upper": 1e308}}


def _huge_weights(c, d):
    c["fitness"]["weights"] = {"theta1": 1e308, "p_left": 1e308, "p_right": 1e308}


def _huge_sample(c, d):
    log = pd.read_csv(c["experiments"][0]["log"])
    log.loc[50, "theta1_deg"] = 1e308
    log.to_csv(d / "huge.csv", index=False)
    c["experiments"][0]["log"] = str(d / "huge.csv")


@pytest.mark.parametrize("damage", [_huge_bounds, _huge_weights, _huge_sample])
def test_no_valid_candidate_is_one_error_line_without_warnings(cfg, tmp_path, damage):
    """Bounds of +-1e308, weights of 1e308, a log sample of 1e308 deg: every candidate scores
    the worst fitness; that is one error line (exit 1), no RuntimeWarning, no result file."""
    c = copy.deepcopy(cfg)
    damage(c, tmp_path)
    res = invoke("identify", write(tmp_path, c), "--out", tmp_path / "o", "--quiet")
    line = one_error_line(res.output, res.exit_code)
    assert "no candidate was valid" in line and "reached the maximum" not in line, line
    assert "RuntimeWarning" not in res.output
    assert not (tmp_path / "o" / "params.yaml").exists()


def test_a_finished_run_is_not_called_interrupted(cfg, tmp_path):
    p = write(tmp_path, cfg)
    out = tmp_path / "o"
    assert invoke("identify", p, "--out", out, "--quiet").exit_code == 0
    line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--out", out, "--quiet")))
    assert "holds the results of a finished run" in line and "interrupted" not in line, line
    assert "--force" in line and "--resume" in line


def test_a_refused_resume_names_the_overrides_that_differ(cfg, tmp_path):
    p = write(tmp_path, cfg)
    out = tmp_path / "o"
    assert invoke("identify", p, "--out", out, "--quiet", "--population", 6, "--seed", 3).exit_code == 0
    res = invoke("identify", p, "--resume", out, "--quiet", "--seed", 3)
    line = one_error_line(res.output, res.exit_code)
    assert "ga.population (--population) is 4 here, 6 in the checkpoint" in line, line
    assert "command-line overrides" in line


def test_resume_below_the_checkpoint_generation_is_a_clear_message(cfg, tmp_path):
    c = copy.deepcopy(cfg)
    c["ga"]["generations"] = 3
    p = write(tmp_path, c)
    out = tmp_path / "o"
    assert invoke("identify", p, "--out", out, "--quiet").exit_code == 0
    res = invoke("identify", p, "--resume", out, "--quiet", "--generations", 2)
    line = one_error_line(res.output, res.exit_code)
    assert "the checkpoint is at generation 3, beyond the run's maximum of 2 generations" in line, line
    assert "after 3 generations" not in line
    # the same number of generations still writes the results (a run interrupted while writing them)
    assert invoke("identify", p, "--resume", out, "--quiet", "--generations", 3).exit_code == 0


def test_milliseconds_declared_as_seconds_is_one_warning(cfg, tmp_path):
    """A time column in ms declared as s: one warning line that names the unit to set; an
    ordinary log warns nothing."""
    c = copy.deepcopy(cfg)
    c["ga"] = {"population": 2, "generations": 1}
    res = invoke("identify", write(tmp_path, c), "--out", tmp_path / "ok", "--quiet")
    assert res.exit_code == 0 and "warning" not in res.output, res.output
    log = pd.read_csv(c["experiments"][0]["log"]).iloc[:40]
    log["time_s"] = log["time_s"] * 1000.0
    log.to_csv(tmp_path / "ms.csv", index=False)
    c["experiments"][0]["log"] = str(tmp_path / "ms.csv")
    res = invoke("identify", write(tmp_path, c), "--out", tmp_path / "ms", "--quiet")
    warn = [ln for ln in res.output.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "milliseconds declared as seconds" in warn[0] and "ms" in warn[0], res.output
    assert "Traceback" not in res.output

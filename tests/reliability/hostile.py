"""Helpers of the hostile-input tests: a small identify config and the one-error-line check."""

from __future__ import annotations

import copy
from pathlib import Path

import pandas as pd
import yaml
from hypothesis import HealthCheck, settings
from typer.testing import CliRunner

from pamid.cli import app

runner = CliRunner()
#: derandomised like tests/reliability/test_fuzz.py: CI sees the same cases every time
HOSTILE = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def small_config(root: Path, d: Path, rows: int = 200) -> dict:
    """The quickstart on the first ``rows`` rows of the short sample, GA 4 x 1, the step
    checked but not refined, no figures, output in ``d/out``."""
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    log = d / "log.csv"
    if not log.exists():
        pd.read_csv(root / "data" / "sample_short.csv").iloc[:rows].to_csv(log, index=False)
    cfg["experiments"] = [{"name": "short", "log": str(log), "configuration": "short"}]
    cfg["ga"] = {"population": 4, "generations": 1}
    # step doubling still checks the result's step, without the local re-optimisation that
    # "refine" starts when a step is shortened (about 2500 replays, 15 s of every run here;
    # refine itself is tested in tests/identification/test_steps.py)
    cfg["simulator"] = {**cfg.get("simulator", {}), "step_check": "check"}
    cfg["output_dir"] = str(d / "out")
    # these runs test folders, messages and processes, not figures: the figures cost 1-3 s
    # a run (tests/io/test_plots.py, tests/test_cli.py and the MPLBACKEND test keep them)
    cfg["plots"] = False
    return copy.deepcopy(cfg)


def write(d: Path, cfg_or_text, name: str = "c.yaml") -> Path:
    p = d / name
    p.write_text(cfg_or_text if isinstance(cfg_or_text, str) else yaml.safe_dump(cfg_or_text, sort_keys=False))
    return p


def invoke(*args) -> object:
    return runner.invoke(app, [str(a) for a in args])


def one_error_line(output: str, exit_code: int, *, longest: int = 700) -> str:
    """Assert a CLI failure is one ``error:`` line (exit code 1, no traceback, no internal error,
    at most ``longest`` characters); returns the line."""
    assert exit_code == 1, output
    assert "Traceback" not in output and "internal error" not in output, output
    lines = [ln for ln in output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), output
    assert len(lines[0]) <= longest, f"{len(lines[0])} characters: {lines[0][:300]}..."
    return lines[0]

"""Small things a new user meets on the command line: --help, --quiet, progress lines outside a
terminal, a config given to the wrong command, gauge labels in the fit plots."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from pamid.cli import app

runner = CliRunner()


@pytest.mark.parametrize("command", ["", "identify", "simulate", "synth", "control", "tune-controller", "example"])
def test_help_shows_no_bool_on_flags(command):
    res = runner.invoke(app, [*command.split(), "--help"], terminal_width=140)
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output
    assert "--help" in res.output


@pytest.mark.parametrize(
    "command, config, right",
    [
        ("identify", "hosmc-paper", "pamid control or tune-controller"),
        ("simulate", "tune-quick", "pamid control or tune-controller"),
        ("assess", "hosmc-paper", "pamid control or tune-controller"),
        ("control", "quickstart", "pamid identify, simulate or assess"),
        ("tune-controller", "synth-sample", "pamid synth"),
        ("synth", "quickstart", "pamid identify, simulate or assess"),
    ],
)
def test_config_for_another_command_names_it(root, command, config, right):
    args = [command, str(root / "configs" / f"{config}.yaml")] + (["-p", "x.yaml"] if command == "assess" else [])
    res = runner.invoke(app, args)
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert f"a config for {right}" in lines[0]


def test_progress_outside_a_terminal_is_whole_lines_and_simulate_quiet(tiny_config, tmp_path):
    res = runner.invoke(app, ["identify", str(tiny_config)])
    assert res.exit_code == 0, res.output
    gens = [ln for ln in res.output.splitlines() if ln.startswith("gen ")]
    assert gens and gens[-1].startswith("gen 3/3: best ") and "RMSE theta1 " in gens[-1], res.output
    assert "…" not in res.output
    res = runner.invoke(app, ["simulate", str(tiny_config), "--quiet", "-p", str(tmp_path / "out" / "params.yaml")])
    assert res.exit_code == 0, res.output
    assert res.output.startswith("fitness ") and "results in" in res.output, res.output
    assert "RMSE" not in res.output and "parameter" not in res.output  # no tables


def test_fit_plots_label_gauge_pressures_as_gauge(root):
    from pamid.config import load_identify_config
    from pamid.io.report import plotted_pressures

    cfg = load_identify_config(root / "configs" / "quickstart.yaml")
    df = pd.DataFrame(
        {
            "log": ["short"] * 2,
            "time_s": [0.0, 0.01],
            "theta1_measured": [1.0, 2.0],
            "theta1_simulated": [1.0, 2.0],
            "p_left_measured": [401.3, 101.3],
            "p_left_simulated": [400.0, 100.0],
            "p_right_measured": [201.3, 201.3],
            "p_right_simulated": [200.0, 200.0],
        }
    )
    result = SimpleNamespace(
        signals=("theta1", "p_left", "p_right"), units={"theta1": "deg", "p_left": "kPa", "p_right": "kPa"}
    )
    shown, units = plotted_pressures(result, df, "short", cfg)
    assert units == {"theta1": "deg", "p_left": "kPa gauge", "p_right": "kPa gauge"}
    np.testing.assert_allclose(shown["p_left_measured"], [300.0, 0.0])
    np.testing.assert_allclose(shown["theta1_measured"], [1.0, 2.0])
    assert df["p_left_measured"].tolist() == [401.3, 101.3]  # the traces themselves stay absolute
    _, units = plotted_pressures(result, df, "short", None)  # no config: what the model computes
    assert units["p_left"] == "kPa absolute"


def test_progress_of_a_time_budget_counts_the_time():
    from pamid.cli import _done_fraction, _generation_label
    from pamid.ga.search import Progress

    def at(gen, elapsed):
        return Progress(gen, 100000, 1.0, {}, gen * 10, elapsed, None)

    # a time budget that ends the search long before its generations: the time is what counts
    assert _generation_label(at(50, 30.0), 100000, 60.0).split() == "gen 50 of a 60 s budget".split()
    assert _done_fraction(at(50, 30.0), 100000, 60.0) == 0.5
    assert _done_fraction(at(50, 90.0), 100000, 60.0) == 1.0
    # without one, or when the generations run out first: the generations
    assert _generation_label(at(50, 30.0), 100000, None).split() == ["gen", "50/100000"]
    assert _generation_label(at(90, 1.0), 100, 60.0).split() == ["gen", "90/100"]
    assert _done_fraction(at(90, 1.0), 100, 60.0) == 0.9

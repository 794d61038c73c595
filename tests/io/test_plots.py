"""Tests of pamid.io.plots: report figures."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from pamid.io import plots

PNG = b"\x89PNG\r\n\x1a\n"


def is_png(path) -> bool:
    data = path.read_bytes()
    return data[:8] == PNG and len(data) > 5_000


def traces(n: int = 200) -> pd.DataFrame:
    t = np.linspace(0.0, 4.0, n)
    return pd.DataFrame(
        {
            "time_s": t,
            "theta1_measured": 30 * np.sin(t),
            "theta1_simulated": 30 * np.sin(t) + 1.0,
            "p_left_measured": 200 + 50 * np.cos(t),
            "p_left_simulated": 200 + 50 * np.cos(t),
            "p_right_measured": 150 + t,
            "p_right_simulated": np.full(n, np.nan),
        }
    )


def test_plot_traces_png(tmp_path):
    before = plt.get_fignums()
    out = plots.plot_traces(
        traces(),
        ["theta1", "p_left", "p_right"],
        {"theta1": "deg", "p_left": "kPa", "p_right": "kPa"},
        tmp_path / "traces.png",
        title="run 1",
    )
    assert out == tmp_path / "traces.png" and is_png(out)
    assert plt.get_fignums() == before == []


def test_plot_traces_units_as_sequence_and_mapping_input(tmp_path):
    df = traces(50)
    out = plots.plot_traces({c: df[c].to_numpy() for c in df.columns}, ["theta1"], ["deg"], tmp_path / "one.png")
    assert is_png(out) and plt.get_fignums() == []


def test_plot_traces_missing_column(tmp_path):
    with pytest.raises(ValueError, match="theta2_measured"):
        plots.plot_traces(traces(), ["theta2"], {"theta2": "deg"}, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_rmse():
    assert plots.rmse([0, 0, 0], [1, -1, 1]) == pytest.approx(1.0)
    assert plots.rmse([0, np.nan], [2, 5]) == pytest.approx(2.0)
    assert np.isnan(plots.rmse([np.nan], [1.0]))


def test_plot_convergence_dict_log_scale(tmp_path):
    g = np.arange(30)
    hist = {
        "generation": list(g),
        "best": list(10 * np.exp(-0.2 * g) + 0.1),
        "mean": list(20 * np.exp(-0.1 * g) + 0.5),
        "std": list(np.full(30, 15.0)),
    }
    out = plots.plot_convergence(hist, tmp_path / "conv.png", title="GA")
    assert is_png(out) and plt.get_fignums() == []


def test_plot_convergence_dataframe_linear_with_inf(tmp_path):
    df = pd.DataFrame(
        {
            "generation": [0, 1, 2, 3],
            "best": [np.inf, 0.5, -0.1, -0.2],
            "mean": [np.inf, 1.0, 0.4, 0.1],
            "std": [np.nan, 0.3, 0.2, 0.1],
        }
    )
    out = plots.plot_convergence(df, tmp_path / "conv.png")
    assert is_png(out) and plt.get_fignums() == []


def test_plot_convergence_best_only_and_errors(tmp_path):
    assert is_png(plots.plot_convergence({"best": [3.0, 2.0, 1.0]}, tmp_path / "b.png"))
    with pytest.raises(ValueError, match="'best'"):
        plots.plot_convergence({"mean": [1.0]}, tmp_path / "c.png")
    with pytest.raises(ValueError, match="has 1 values"):
        plots.plot_convergence({"best": [1.0, 2.0], "mean": [1.0]}, tmp_path / "c.png")

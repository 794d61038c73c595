"""Input pressures below the atmosphere (a regulator commanded to -0.1 bar gauge): clipped with
one warning by default, refused with ``below_range: error``; measured pressures stay strict."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from pamid.errors import LogError, PamidWarning
from pamid.io.logs import LogFormat, load_log

P_ATM = 101_300.0


def _fmt(**p1) -> LogFormat:
    return LogFormat.model_validate(
        {
            "time": {"column": "t"},
            "signals": {
                "p1_cmd": {"column": "p1_bar", "unit": "bar", "reference": "gauge", "hold": "zoh", **p1},
                "p1": {"column": "p1_meas_bar", "unit": "bar", "reference": "gauge"},
            },
        }
    )


def _log(tmp_path, cmd, meas=None):
    n = len(cmd)
    df = pd.DataFrame(
        {"t": 0.01 * np.arange(n), "p1_bar": cmd, "p1_meas_bar": np.full(n, 0.5) if meas is None else meas}
    )
    path = tmp_path / "log.csv"
    df.to_csv(path, index=False)
    return path


def test_input_below_atmosphere_is_clipped_with_one_warning(tmp_path):
    cmd = np.array([0.0, -0.1, -0.05, 0.2, 1.5, -0.1, 0.0])
    with pytest.warns(PamidWarning) as caught:
        log = load_log(_log(tmp_path, cmd), _fmt(), inputs=("p1_cmd",))
    assert len(caught) == 1
    msg = str(caught[0].message)
    assert "3 of 7 samples of input 'p1_cmd' below the atmosphere" in msg
    assert "lowest -0.1 bar gauge, row 3" in msg and "below_range: error" in msg
    expected = np.maximum(cmd, 0.0) * 1e5 + P_ATM
    np.testing.assert_allclose(log["p1_cmd"], expected)
    assert log["p1_cmd"].min() == P_ATM


def test_input_within_range_is_untouched_and_silent(tmp_path):
    cmd = np.array([0.0, 0.1, 2.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = load_log(_log(tmp_path, cmd), _fmt(), inputs=("p1_cmd",))
    np.testing.assert_array_equal(log["p1_cmd"], cmd * 1e5 + P_ATM)


def test_below_range_error_refuses_the_input(tmp_path):
    path = _log(tmp_path, np.array([0.0, -0.1, -0.1, 0.3]))
    with pytest.raises(LogError, match=r"column 'p1_bar', row 3: pressure -0.1 bar gauge"):
        load_log(path, _fmt(below_range="error"), inputs=("p1_cmd",))


def test_far_below_is_still_a_unit_error(tmp_path):
    """-0.8 bar gauge is no regulator's command: a gauge/absolute mix-up, refused."""
    path = _log(tmp_path, np.array([0.0, -0.8, 0.3]))
    with pytest.raises(LogError, match="gauge/absolute mix-up"):
        load_log(path, _fmt(), inputs=("p1_cmd",))


def test_measured_pressure_stays_strict(tmp_path):
    path = _log(tmp_path, np.zeros(4), meas=np.array([0.5, -0.1, 0.5, 0.5]))
    with pytest.raises(LogError, match="column 'p1_meas_bar', row 3"):
        load_log(path, _fmt(), inputs=("p1_cmd",))
    # a signal that is not an input is measured: the default there is strict, and clip is refused
    with pytest.raises(LogError, match="below the atmospheric"):
        load_log(_log(tmp_path, np.array([0.0, -0.1, 0.2])), _fmt())
    with pytest.raises(LogError, match="below_range: clip is for input signals"):
        load_log(_log(tmp_path, np.zeros(3)), _fmt(below_range="clip"))


def test_below_range_is_for_pressures_only():
    with pytest.raises(Exception, match="below_range is given for unit 'V'"):
        LogFormat.model_validate({"signals": {"command": {"column": "u", "unit": "V", "below_range": "clip"}}})


def test_identify_passes_the_model_inputs(tmp_path):
    """Through an identify config of the pressure-regulated joint (inputs p1_cmd, p2_cmd)."""
    import yaml

    from pamid.api import build_problem

    n = 200
    t = 0.01 * np.arange(n)
    cmd = np.where(np.arange(n) % 50 == 0, -0.1, 1.0)
    pd.DataFrame({"time_s": t, "p1_cmd_bar": cmd, "p2_cmd_bar": np.full(n, 1.0), "theta_rad": 0.01 * np.sin(t)}).to_csv(
        tmp_path / "run.csv", index=False
    )
    cfg = {
        "model": "pam-joint",
        "output_dir": "out",
        "format": {
            "time": {"column": "time_s", "unit": "s"},
            "signals": {
                "p1_cmd": {"column": "p1_cmd_bar", "unit": "bar", "reference": "gauge", "hold": "zoh"},
                "p2_cmd": {"column": "p2_cmd_bar", "unit": "bar", "reference": "gauge", "hold": "zoh"},
                "theta": {"column": "theta_rad", "unit": "rad"},
            },
        },
        "experiments": [{"name": "run", "log": "run.csv"}],
    }
    (tmp_path / "joint.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.warns(PamidWarning, match="4 of 200 samples of input 'p1_cmd'"):
        build_problem(tmp_path / "joint.yaml")

"""Each log's first-sample values fitted as nuisance parameters (``simulator.initial_state:
estimate``, :mod:`pamid.identification.initial`).

The reference is the shipped sample's synthesis (configs/synth-sample.yaml): Table 4, both
muscles at 300 kPa absolute at t = 0; the logged first samples carry the 0.5 kPa sensor
noise, and the tests add a known error to one of them."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.config import load_identify_config
from pamid.errors import ConfigError
from pamid.ga.checkpoint import fingerprint
from pamid.identification.initial import NOISE_MULTIPLE, initial_estimates, noise_std
from pamid.pipeline import problem as problem_mod

runner = CliRunner()
TRUE_P0_KPA = 300.0  # absolute, both muscles (configs/synth-sample.yaml)
SHIFT_KPA = 4.0


def test_noise_std_reads_white_noise_on_a_smooth_signal_and_zero_on_a_resting_encoder():
    rng = np.random.default_rng(5)
    t = np.arange(2000) * 0.01
    smooth = 50 * np.sin(2 * np.pi * 0.3 * t) + 20 * np.sin(2 * np.pi * 0.05 * t)
    for s in (0.1, 0.5, 2.0):
        est = noise_std(smooth + rng.normal(0, s, t.size))
        assert est == pytest.approx(s, rel=0.1)
    slow = np.round(0.5 * t / t[-1] / 0.045) * 0.045  # 11 encoder counts over 20 s: quantised,
    assert np.unique(slow).size > 10 and noise_std(slow) == 0.0  # slower than one count a sample
    assert noise_std(np.array([1.0, 2.0])) == 0.0


@pytest.fixture()
def shifted(tmp_path, root):
    """The quick start on the first 3 s of the short log, whose first p_left sample is
    moved by +4 kPa; initial values searched within 6 kPa."""
    df = pd.read_csv(root / "data" / "sample_short.csv")
    df.loc[0, "p_left_kPa"] += SHIFT_KPA
    df.to_csv(tmp_path / "short.csv", index=False)
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    cfg["experiments"] = [
        {"name": "short", "log": str(tmp_path / "short.csv"), "configuration": "short", "window": [0, 3]}
    ]
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["ga"] = {"population": 8, "generations": 2, "polish": {"enabled": False}}
    cfg["uncertainty"] = {"enabled": False}
    cfg["simulator"].update(
        {
            "initial_state": "estimate",
            "initial_signals": ["p_left", "p_right"],
            "initial_range": {"p_left": 6, "p_right": 6},
        }
    )
    path = tmp_path / "shifted.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_the_estimates_are_named_per_log_and_bounded_around_the_first_sample(shifted, sample_problem):
    problem = api.build_problem(shifted)
    assert [x.name for x in problem.initial] == ["short:p_left(0)", "short:p_right(0)"]
    assert problem.names[-2:] == ("short:p_left(0)", "short:p_right(0)") and problem.dim == problem.n_model + 2
    first = problem.first_samples()
    assert first[0] == pytest.approx(199.0 + 101.3 + SHIFT_KPA, abs=2.0)  # absolute kPa
    np.testing.assert_allclose(problem.upper[-2:] - first, 6.0)
    np.testing.assert_allclose(first - problem.lower[-2:], 6.0)
    assert problem.unit_of("short:p_left(0)") == "kPa" and problem.unit_of("J_S") == "kg mm^2"
    # the default range: NOISE_MULTIPLE times each log's noise level, every measured output
    e, spec = sample_problem.experiments, sample_problem.fitness_spec
    xs = initial_estimates(e, spec)
    p_left = next(x for x in xs if x.name == "long:p_left(0)")
    j = spec.signals.index("p_left")
    h = NOISE_MULTIPLE * noise_std(e[1].measured[:, j] * spec.scales[j])
    assert h == pytest.approx(NOISE_MULTIPLE * 0.5, rel=0.15)  # the sample's sensors: 0.5 kPa
    assert (p_left.upper - p_left.lower) / 2 == pytest.approx(h)


def test_the_measured_first_samples_replay_as_the_measured_mode_bit_for_bit(shifted):
    est = api.build_problem(shifted)
    measured = api.build_problem(load_identify_config(shifted, {"simulator": {"initial_state": "measured"}}))
    assert measured.initial == () and measured.dim == measured.n_model
    v = measured.spec.defaults
    a = est.evaluate_params(est.full(v)[None, :])
    b = measured.evaluate_params(v[None, :])
    assert a.fitness[0] == b.fitness[0] and np.array_equal(a.rmse, b.rmse)
    # a moved initial value changes the replay (it is used)
    moved = est.full(v, {"short:p_left(0)": float(est.first_samples()[0]) - SHIFT_KPA})
    assert est.evaluate_params(moved[None, :]).fitness[0] != a.fitness[0]


def test_the_fit_recovers_the_true_first_sample_and_the_fitness_of_the_truth(shifted):
    """With the model at its truth, the estimated p_left(0) lands within 1 kPa of the true
    300 kPa (the measured one is 4 kPa off), and the fitness beats the measured start's."""
    cfg = load_identify_config(shifted)
    problem = api.build_problem(cfg)
    truth = problem.spec.defaults
    full = problem_mod._complete(cfg, problem, truth)
    assert abs(full[-2] - TRUE_P0_KPA) < 1.0 < abs(problem.first_samples()[0] - TRUE_P0_KPA)
    assert abs(full[-1] - TRUE_P0_KPA) < 1.5
    f = problem.evaluate_params(np.array([full, problem.full(truth)])).fitness
    assert f[0] > f[1]


def test_identify_writes_the_estimates_and_simulate_replays_them(shifted, tmp_path):
    res = runner.invoke(app, ["identify", str(shifted), "--quiet"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "out"
    params = yaml.safe_load((out / "params.yaml").read_text())
    assert set(params["parameters"]) == set(api.build_problem(shifted).spec.names)
    assert set(params["initial_state"]) == {"short"} and set(params["initial_state"]["short"]) == {"p_left", "p_right"}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["initial_state"] == params["initial_state"]
    assert "## Estimated initial state" in (out / "summary.md").read_text()
    sim = api.simulate(shifted, out / "params.yaml")
    assert sim.initial_state == params["initial_state"]  # read back, not fitted again
    assert sim.fitness == pytest.approx(metrics["fitness"], rel=1e-12)


def test_a_bad_signal_or_range_and_a_model_that_cannot_take_arrays_are_one_line(shifted, monkeypatch):
    with pytest.raises(ConfigError, match="did you mean 'p_left'"):
        api.build_problem(load_identify_config(shifted, {"simulator": {"initial_signals": ["p_lfet"]}}))
    with pytest.raises(ConfigError, match=">= 0"):
        api.build_problem(load_identify_config(shifted, {"simulator": {"initial_range": {"p_left": -1}}}))
    from pamid.models.arm import ArmModel

    original = ArmModel.initial_state

    def scalar_only(self, y0, dy0, c):
        return original(self, {k: float(v) for k, v in y0.items()}, dy0, c)

    monkeypatch.setattr(ArmModel, "initial_state", scalar_only)
    with pytest.raises(ConfigError, match="one first-sample value per candidate"):
        api.build_problem(shifted)


def test_the_setting_enters_the_resume_fingerprint_only_when_it_estimates(quickstart):
    cfg = load_identify_config(quickstart)
    same = load_identify_config(quickstart, {"simulator": {"initial_range": {"p_left": 3}}})
    est = load_identify_config(quickstart, {"simulator": {"initial_state": "estimate"}})
    wider = load_identify_config(
        quickstart, {"simulator": {"initial_state": "estimate", "initial_range": {"p_left": 9}}}
    )
    logs = [e.log for e in cfg.experiments]
    fps = [fingerprint(c, logs) for c in (cfg, same, est, wider)]
    assert fps[0] == fps[1] and len(set(fps[1:])) == 3


def test_completing_a_set_fits_only_the_initial_values(shifted):
    """The model's values come back bit for bit, even outside the config's box; a given initial
    value outside this problem's range (another log of the same name) is fitted again."""
    cfg = load_identify_config(shifted)
    problem = api.build_problem(cfg)
    v = problem.spec.defaults.copy()
    v[problem.spec.index("J_S")] = 1.2 * problem.upper[problem.spec.index("J_S")]
    full = problem_mod._complete(cfg, problem, v)
    assert np.array_equal(full[: problem.n_model], v)
    assert not np.array_equal(full[problem.n_model :], problem.first_samples())  # fitted
    kept = float(problem.first_samples()[1])
    far = problem_mod._complete(cfg, problem, problem.spec.defaults, {"short:p_left(0)": 1e6, "short:p_right(0)": kept})
    assert problem.lower[-2] <= far[-2] <= problem.upper[-2] and far[-1] == kept


def test_validation_log_names_must_be_unique(shifted):
    cfg = yaml.safe_load(shifted.read_text())
    cfg["validation"] = [cfg["experiments"][0], cfg["experiments"][0]]
    with pytest.raises(ValueError, match="validation log names must be unique"):
        from pamid.config import IdentifyConfig

        IdentifyConfig.model_validate({**cfg, "source": shifted})

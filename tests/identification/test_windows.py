"""``ga.windows``: the logs cut into windows that each start from their measured first sample
(multiple shooting); the global search runs on them, the polish on the whole logs."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from pamid import api
from pamid.errors import ConfigError
from pamid.identification.experiments import initial_slope, slopes, window_experiments
from pamid.identification.problem import Experiment, IdentificationProblem
from pamid.pipeline import problem as problem_mod, search as search_mod


def _log(t_len: int, dt: float) -> Experiment:
    t = np.arange(t_len) * dt
    y = np.column_stack([t**2, 3.0 * t, np.zeros(t_len)])  # a quadratic, a ramp, an unused output
    return Experiment(
        name="run",
        time=t + 5.0,
        dt=dt,
        inputs=np.column_stack([t, -t]),
        measured=y,
        used=np.array([True, True, False]),
        dy0={"a": 7.0},
    )


def test_windows_share_one_sample_and_a_short_tail_joins_the_last():
    e = _log(11, 0.1)  # samples 0..10, windows of 3 steps: 0-3, 3-6, 6-10 (a tail of 1 step joins)
    ws = window_experiments([e], ("a", "b", "c"), length_s=0.3, slope_s=0.5)
    ends = np.array([(w.time[0], w.time[-1]) for w in ws]) - 5.0
    assert ends == pytest.approx(np.array([(0.0, 0.3), (0.3, 0.6), (0.6, 1.0)]))
    assert [w.name for w in ws] == ["run@0s", "run@0.3s", "run@0.6s"]
    for w, (s, end) in zip(ws, [(0, 4), (3, 7), (6, 11)], strict=True):
        assert np.array_equal(w.measured, e.measured[s:end]) and np.array_equal(w.inputs, e.inputs[s:end])
        assert w.dt == e.dt and np.array_equal(w.used, e.used)
    # the first window starts as the log does; the others from the derivatives of the
    # measured outputs at their first sample (exact for a quadratic and a ramp), none for
    # the unused one
    assert ws[0].dy0 == {"a": 7.0}
    assert ws[1].dy0 == pytest.approx({"a": 2 * 0.3, "b": 3.0}, abs=1e-12)
    assert ws[2].dy0 == pytest.approx({"a": 2 * 0.6, "b": 3.0}, abs=1e-12)


def test_a_tail_of_half_a_window_or_more_is_a_window_of_its_own():
    ws = window_experiments([_log(9, 0.1)], ("a", "b", "c"), length_s=0.3, slope_s=0.5)  # steps 0-3, 3-6, 6-8
    assert [len(w.time) for w in ws] == [4, 4, 3]
    ws = window_experiments([_log(9, 0.1)], ("a", "b", "c"), length_s=10.0, slope_s=0.5)  # one window: the log
    assert len(ws) == 1 and np.array_equal(ws[0].measured, _log(9, 0.1).measured) and ws[0].dy0 == {"a": 7.0}


def test_slopes_are_centred_savitzky_golay_derivatives():
    t = np.arange(200) * 0.01
    y = np.sin(2 * np.pi * t)
    d = slopes(y, 0.01, 0.05)  # 5 samples, degree 2
    inner = slice(10, -10)
    assert np.max(np.abs(d[inner] - 2 * np.pi * np.cos(2 * np.pi * t[inner]))) < 0.02 * 2 * np.pi
    assert np.array_equal(slopes(y[:4], 0.01, 0.05), np.zeros(4))  # too short to fit
    # the first sample's slope of a log (the same fit, one-sided over 0.2 s): exact for a quadratic
    assert initial_slope(3.0 * t**2 + 0.5 * t, 0.01) == pytest.approx(0.5, abs=1e-9)
    assert initial_slope(y[:4], 0.01) == 0.0


def _noise_free(problem: IdentificationProblem, values: np.ndarray) -> IdentificationProblem:
    """``problem`` with its logs' outputs replaced by its simulation at ``values`` (SI)."""
    sims = problem.simulate(values)
    sc = problem.fitness_spec.scales
    ex = [
        Experiment(e.name, e.time, e.dt, e.inputs, s["simulated"] / sc, e.used, e.dy0)
        for e, s in zip(problem.experiments, sims, strict=True)
    ]
    return IdentificationProblem(
        problem.model, ex, problem.fitness_spec, problem.lower, problem.upper, step=problem.step
    )


def test_windows_of_a_noise_free_log_start_on_its_trajectory(sample_problem):
    truth = (sample_problem.lower + sample_problem.upper) / 2
    clean = _noise_free(sample_problem, truth)
    win = clean.windowed(1.0, 0.05)
    assert len(win.experiments) > 2 * len(clean.experiments)
    assert sum(len(w.time) - 1 for w in win.experiments) == sum(len(e.time) - 1 for e in clean.experiments)
    # each window restarts from the measured angle and pressures and the fitted velocity: at
    # the parameters that made the log, its error is below the arm's sensors' resolution
    # (0.01 deg, 0.5 kPa), and below that of a 10 % error of the inertia
    other = truth.copy()
    other[0] *= 1.1
    ev = win.evaluate_params(np.vstack([truth, other]))
    assert np.all(ev.rmse[0] < [0.01, 0.5, 0.5]) and np.all(ev.rmse[0] < ev.rmse[1])
    # one window as long as the log is the log itself
    whole = clean.windowed(1e3, 0.05)
    assert np.array_equal(whole.evaluate_params(other[None]).rmse, clean.evaluate_params(other[None]).rmse)


def test_windows_weigh_each_signal_as_the_whole_logs_do(sample_problem):
    whole = sample_problem.noise_weighted()
    win = whole.windowed(1.0, 0.05)
    assert win.fitness_spec == whole.fitness_spec and np.array_equal(win._norm, whole._norm)
    # the windows' own estimate would differ (the test can fail)
    own = IdentificationProblem(
        whole.model, win.experiments, whole.fitness_spec, whole.lower, whole.upper, step=whole.step
    )
    assert not np.allclose(own._norm, whole._norm, rtol=1e-3)
    # and the windows' objective is 1 / the sum of each pooled RMSE over the whole logs' level
    x = np.vstack([(whole.lower + whole.upper) / 2, whole.lower * 0.6 + whole.upper * 0.4])
    ev = win.evaluate_params(x)
    assert ev.fitness == pytest.approx(1.0 / np.sum(ev.rmse / whole._norm, axis=1), rel=1e-12)


def test_windows_refuse_estimated_first_samples(sample_problem):
    import copy

    p = copy.copy(sample_problem)
    p.initial = (object(),)
    with pytest.raises(ConfigError, match="first samples are estimated"):
        p.windowed(1.0, 0.05)


def test_the_search_runs_on_windows_and_the_polish_on_the_whole_logs(tiny_config, monkeypatch):
    cfg = yaml.safe_load(tiny_config.read_text())
    cfg["ga"].update(windows={"length_s": 0.5}, polish={"enabled": True, "method": "CMA-ES", "maxiter": 2})
    cfg["simulator"] = {"step_check": "off"}
    cfg["uncertainty"] = {"enabled": False}
    tiny_config.write_text(yaml.safe_dump(cfg))
    seen = {}
    real = search_mod.Search

    def spy(optimizer, problem, *args, **kw):
        seen["search"] = problem.evaluate.__self__
        seen["polish"] = kw["polish"].evaluate.__self__
        return real(optimizer, problem, *args, **kw)

    monkeypatch.setattr(search_mod, "Search", spy)
    res = api.identify(tiny_config)
    logs = [e.name for e in seen["polish"].experiments]
    assert logs == [e["name"] for e in cfg["experiments"]]  # the whole logs, 3 s each
    wins = [e.name for e in seen["search"].experiments]
    assert len(wins) == 6 * len(logs) and wins[1] == f"{logs[0]}@0.5s"
    assert res.polish["nfev"] > 0 and res.polish["windows"] == len(wins)
    from pamid.io.report import write_identification

    summary = (write_identification(res, tiny_config.parent / "report") / "summary.md").read_text()
    assert f"on {len(wins)} windows -> " in summary and " on the whole logs in " in summary


def test_windows_without_a_model_that_allows_them(tiny_config, monkeypatch):
    from pamid.models.arm import ArmModel

    monkeypatch.setattr(ArmModel, "window_starts", False)  # as for a model with an unmeasured state
    cfg = yaml.safe_load(tiny_config.read_text())
    cfg.pop("ga")
    tiny_config.write_text(yaml.safe_dump(cfg))
    # the default search leaves its windows out
    default = problem_mod._as_config(tiny_config)
    assert default.uses_default_search and default.ga.windows is not None
    assert problem_mod._windows(api.build_problem(default), default) is None
    # and its checkpoints' fingerprint hashes no windows, as the run uses none
    from pamid.ga.checkpoint import fingerprint_settings

    assert fingerprint_settings(default)["ga.windows"] is None
    # written in the config, they are refused in one line that says why
    cfg["ga"] = {"population": 8, "generations": 2, "windows": {"length_s": 1.0}}
    tiny_config.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="does not follow from its measured outputs"):
        api.identify(tiny_config)
    monkeypatch.undo()
    written = problem_mod._as_config(tiny_config)
    assert not written.uses_default_search
    assert fingerprint_settings(written)["ga.windows.length_s"] == 1.0
    assert len(problem_mod._windows(api.build_problem(written), written).experiments) == 6


def test_the_default_search_leaves_windows_out_where_first_samples_are_estimated(tiny_config):
    cfg = yaml.safe_load(tiny_config.read_text())
    cfg.pop("ga")
    cfg["simulator"] = {"initial_state": "estimate"}
    tiny_config.write_text(yaml.safe_dump(cfg))
    default = problem_mod._as_config(tiny_config)
    assert problem_mod._windows(api.build_problem(default), default) is None
    cfg["ga"] = {"population": 8, "generations": 2, "windows": {"length_s": 1.0}}
    tiny_config.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="first samples are estimated") as err:
        api.identify(tiny_config)
    assert not str(err.value).startswith("ga.windows: ga.windows")

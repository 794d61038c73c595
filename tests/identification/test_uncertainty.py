"""The uncertainty of a fit against closed forms: a linear-in-parameters toy problem whose
least-squares covariance is sigma^2 (X^T X)^-1, an exactly degenerate pair, and the envelope."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pamid.ga.box import BoxProblem
from pamid.identification.diagnostics import envelope_excursions, residual_tests, training_envelope
from pamid.identification.uncertainty import assess, autocorrelation, correlation_length, refine


class LinearProblem(BoxProblem):
    """y = X theta + noise, one output measured; duck-types IdentificationProblem for assess."""

    def __init__(self, X, y, lower, upper, names=("a", "b", "c")):
        super().__init__(names, lower, upper)
        self.X, self.y = X, y
        T = len(y)
        self.model = SimpleNamespace(n_outputs=1, inputs=("u",), outputs=("y",), quantities={})
        self.spec = _Spec(names)
        self.fitness_spec = SimpleNamespace(
            signals=("y",), units=("-",), scales=np.ones(1), weights=np.ones(1), variant="rmse"
        )
        self._used = np.array([True])
        self._n_total = np.array([float(T)])
        self._std = np.array([np.std(y)])
        self.experiments = (
            SimpleNamespace(name="toy", measured=y[:, None], used=np.array([True]), inputs=X[:, :1].copy()),
        )

    def unit_of(self, name):
        return self.spec[name].unit

    def residuals(self, values):
        v = np.atleast_2d(values)
        r = self.X @ v.T - self.y[:, None]  # (T, n)
        return [r[:, None, :]], np.zeros(v.shape[0], dtype=np.int8)


class _Spec:
    def __init__(self, names):
        self.names = names

    def __getitem__(self, name):
        return SimpleNamespace(unit="-")


def _toy(seed=0, T=4000, degenerate=False):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 10, T)
    X = np.stack([np.sin(t), np.cos(0.7 * t) + 0.3 * np.sin(t), 1.0 + 0.1 * t], axis=1)
    if degenerate:
        X[:, 2] = X[:, 1]
    theta = np.array([1.5, -0.7, 2.0])
    sigma = 0.05
    y = X @ theta + sigma * rng.standard_normal(T)
    return X, y, theta, sigma


def test_linear_covariance_matches_closed_form():
    X, y, theta, sigma = _toy()
    p = LinearProblem(X, y, [-5, -5, -5], [5, 5, 5])
    est = np.linalg.lstsq(X, y, rcond=None)[0]
    a = assess(p, est, profiles=True, grid=6, iterations=2)
    s2 = np.sum((X @ est - y) ** 2) / (len(y) - 3)
    cov = s2 * np.linalg.inv(X.T @ X)
    std = np.sqrt(np.diag(cov))
    np.testing.assert_allclose(a.std, std, rtol=0.1)  # the robust (White) estimator vs the textbook one
    corr = cov / np.outer(std, std)
    np.testing.assert_allclose(a.correlation, corr, atol=0.05)
    np.testing.assert_allclose(a.sigma["y"], np.sqrt(s2), rtol=1e-6)
    assert a.determined.all() and not a.at_bound.any() and a.undetermined == []
    # a quadratic objective: the profile interval is the Wald interval
    np.testing.assert_allclose(a.profile_ci95, a.ci95, rtol=0, atol=0.15 * std.max())
    doc = a.document()
    assert set(doc) == {"parameters", "correlation", "undetermined"}
    assert set(doc["parameters"]["a"]) == {"value", "std", "ci95", "profile_ci95", "determined", "regular", "at_bound"}
    assert all(d["regular"] for d in doc["parameters"].values())  # the toy declares nothing irregular


def test_refine_reaches_least_squares():
    X, y, theta, _ = _toy(1)
    p = LinearProblem(X, y, [-5, -5, -5], [5, 5, 5])
    est = refine(p, theta + 0.3, iterations=6)
    np.testing.assert_allclose(est, np.linalg.lstsq(X, y, rcond=None)[0], atol=1e-6)


def test_degenerate_pair_is_reported_undetermined():
    X, y, theta, _ = _toy(2, degenerate=True)
    p = LinearProblem(X, y, [-5, -5, -5], [5, 5, 5])
    a = assess(p, np.array([1.5, -0.7, 2.0]), profiles=False)
    assert a.determined.tolist() == [True, False, False]
    assert sorted(a.undetermined[0]["parameters"]) == ["b", "c"]
    assert abs(a.correlation[1, 2]) > 0.99
    assert not np.isfinite(a.std[1:]).any()


def test_at_bound_flag():
    X, y, theta, _ = _toy(3)
    p = LinearProblem(X, y, [-5, -5, 2.0], [5, 5, 5])
    a = assess(p, np.array([1.5, -0.7, 2.0]), profiles=False)
    assert a.at_bound.tolist() == [False, False, True]


def test_correlation_helpers():
    rng = np.random.default_rng(4)
    white = rng.standard_normal(5000)
    assert correlation_length(white) <= 2
    smooth = np.convolve(white, np.ones(50) / 50, mode="same")
    assert correlation_length(smooth) > 20
    rho = autocorrelation(smooth, 5)
    assert rho[0] == pytest.approx(1.0) and rho[1] > 0.9


def test_residual_tests_and_envelope():
    X, y, theta, _ = _toy(6)  # (seed 5 is one of the 1 % of white sequences the test rejects)
    p = LinearProblem(X, y, [-5, -5, -5], [5, 5, 5])
    est = np.linalg.lstsq(X, y, rcond=None)[0]
    assert residual_tests(p, est)["toy"]["pass"]  # white noise, independent of the input
    assert not residual_tests(p, est + np.array([0.0, 0.0, 0.1]))["toy"]["pass"]  # a biased fit
    env = training_envelope(p)
    assert env["inputs"]["u"] == [pytest.approx(X[:, 0].min()), pytest.approx(X[:, 0].max())]
    assert envelope_excursions(p, env) == []  # inside: nothing
    wide = LinearProblem(2 * X, y, [-5, -5, -5], [5, 5, 5])
    (x,) = [e for e in envelope_excursions(wide, env) if e["signal"] == "u" and e["side"] == "above"]
    assert x["by"] == pytest.approx(X[:, 0].max(), rel=1e-6)

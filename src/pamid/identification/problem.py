"""The identification problem: logs + model + fitness, evaluated for a whole population.

The GA hands over genomes in the unit cube; :meth:`IdentificationProblem.decode` maps them
linearly onto each parameter's search range (user units), the model converts to SI and
packs its constants once, and every log is replayed for all candidates in one call per
log. The fitness is the paper's eq. 20 (docs/model.md section 10)::

    fitness = 1 / sum_s w_s * RMSE_s

with RMSE_s pooled over all samples of all logs and expressed in the report unit of signal
s (deg and kPa by default), or with the ``"nrmse"`` variant, RMSE_s divided by the
standard deviation of the pooled measurement, or with the ``"noise"`` variant, divided by
the signal's noise level estimated from the logs (each signal then weighs by how far its
error is above what the sensor alone explains). Invalid or unstable candidates score 0.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pamid.errors import ConfigError
from pamid.ga.box import BoxProblem
from pamid.identification.data import Experiment, FitnessSpec, InitialEstimate
from pamid.identification.experiments import window_experiments
from pamid.identification.initial import noise_level
from pamid.identification.metrics import fit_percent, rmse
from pamid.models.base import Model, as_population
from pamid.sim.replay import STATUS_INVALID, STATUS_OK, STATUS_STOPPED, Backend, Precision, replay, substeps_for

__all__ = ["Experiment", "FitnessSpec", "IdentificationProblem", "Evaluation", "InitialEstimate"]


@dataclass
class Evaluation:
    """Fitness and pooled RMSEs of a population.

    Attributes
    ----------
    fitness : ndarray, shape (N,)
        Eq. 20 fitness; 0 for invalid or unstable candidates.
    rmse : ndarray, shape (N, Y)
        Pooled RMSE per output in report units (``inf`` where flagged).
    status : ndarray of int8, shape (N,)
        Worst status over the logs (0 ok, 1 invalid, 2 unstable, 3 stopped early below
        the cutoff: its fitness and RMSEs are bounds, see
        :meth:`IdentificationProblem.evaluate_params`).
    """

    fitness: np.ndarray
    rmse: np.ndarray
    status: np.ndarray


class IdentificationProblem(BoxProblem):
    """Identify a model's parameters from logs (a :class:`~pamid.ga.box.BoxProblem` over the
    model's parameters: bounds, fixed values and the genome mapping).

    Parameters
    ----------
    model : Model
        The plant.
    experiments : sequence of Experiment
        Logs, already converted to SI and mapped onto the model's inputs and outputs.
    fitness : FitnessSpec
        Units, weights and variant of the fitness.
    lower, upper : ndarray, shape (d,)
        Search range of each parameter (user units, e.g. kg mm^2).
    fixed : mapping of str to float, optional
        Parameters held at a value (user units), which must lie within their range.
    step : float
        Largest internal RK4 step (s).
    backend : {"numba", "numpy"}
        Simulator backend.
    initial : sequence of InitialEstimate, optional
        First-sample values fitted as nuisance parameters (report units); they follow the
        model's parameters in :attr:`names`, with their own bounds. A parameter set of the
        problem is then ``(d + len(initial),)``: the model's ``d`` values (user units), then
        these (report units); a set of only the model's ``d`` values takes the measured first
        samples (:meth:`full`).
    """

    def __init__(
        self,
        model: Model,
        experiments: Sequence[Experiment],
        fitness: FitnessSpec,
        lower: np.ndarray,
        upper: np.ndarray,
        fixed: Mapping[str, float] | None = None,
        step: float = 5e-3,
        backend: Backend = "numba",
        initial: Sequence[InitialEstimate] = (),
    ):
        self.model = model
        self.spec = model.params
        self.initial = tuple(initial)
        #: number of the model's parameters (the first entries of a parameter set)
        self.n_model = len(self.spec)
        names = tuple(self.spec.names) + tuple(x.name for x in self.initial)
        lower = np.concatenate([np.asarray(lower, dtype=float), [x.lower for x in self.initial]])
        upper = np.concatenate([np.asarray(upper, dtype=float), [x.upper for x in self.initial]])
        super().__init__(names, lower, upper, fixed, where="parameters")
        self.experiments = tuple(experiments)
        self.fitness_spec = fitness
        self.step = float(step)
        self.backend = backend
        #: the replay's arithmetic: "float64", or "float32" on a :meth:`screening` copy
        self.precision: Precision = "float64"
        if not self.experiments:
            raise ConfigError("no experiments to fit", where="experiments", hint="list at least one log")
        self.substeps = [substeps_for(e.dt, self.step, where=f"log {e.name}") for e in self.experiments]
        y = model.n_outputs
        self._n_total = np.zeros(y)
        for e in self.experiments:
            self._n_total += e.used * e.measured.shape[0]
        self._used = self._n_total > 0
        self._std = np.array([np.std(np.concatenate(p)) if p else np.nan for p in self._pooled()])
        if fitness.variant == "nrmse" and np.any(self._used & ~(self._std > 0)):
            raise ConfigError(
                "the nrmse fitness needs signals that vary",
                where="fitness.variant",
                hint="use variant: rmse for constant signals",
            )
        norm = np.ones(y) if fitness.variant == "rmse" else self._std
        if fitness.variant == "noise":  # estimated only where used: it reads every log once
            norm, bad = self._noise_levels()
            if bad:
                raise ConfigError(
                    f"the noise fitness cannot estimate the noise of {', '.join(map(repr, bad))}: it never changes",
                    where="fitness.variant",
                    hint="use variant: rmse, or give that signal weight 0",
                )
        #: what each signal's RMSE (report units) is divided by in the fitness (1: none)
        self._norm = np.where(norm > 0, norm, 1.0)  # a signal of weight 0 may have none

    def _pooled(self) -> list[list[np.ndarray]]:
        """Per output, its measured values (report units) in each log that uses it."""
        sc = self.fitness_spec.scales
        return [[e.measured[:, j] * sc[j] for e in self.experiments if e.used[j]] for j in range(self.model.n_outputs)]

    def _noise_levels(self) -> tuple[np.ndarray, list[str]]:
        """Each output's noise level pooled over the logs (report units; NaN where unused),
        and the weighted signals whose noise cannot be estimated (they never change)."""
        fs = self.fitness_spec
        norm = np.array([_pooled_noise(p) if p else np.nan for p in self._pooled()])
        weighed = self._used & (np.asarray(fs.weights, dtype=float) > 0)
        bad = [fs.signals[j] for j in range(len(norm)) if weighed[j] and not norm[j] > 0]
        return norm, bad

    def noise_weighted(self) -> IdentificationProblem | None:
        """A copy whose fitness divides each signal's RMSE by its noise level estimated from
        the logs (the ``noise`` variant), everything else shared: what ``ga.objective: noise``
        searches on. None when a weighted signal's noise cannot be estimated (it never
        changes); the problem itself when its fitness is already the ``noise`` variant."""
        if self.fitness_spec.variant == "noise":
            return self
        norm, bad = self._noise_levels()
        if bad:
            return None
        other = copy.copy(self)
        other.fitness_spec = dataclasses.replace(self.fitness_spec, variant="noise")
        other._norm = np.where(norm > 0, norm, 1.0)
        return other

    def windowed(self, length_s: float, slope_s: float) -> IdentificationProblem:
        """The problem on its logs cut into windows of about ``length_s`` seconds, each window
        simulated from its own measured first sample (multiple shooting; what ``ga.windows``
        searches on): :func:`~pamid.identification.experiments.window_experiments`, with the
        outputs' derivatives at each window's start from a centred fit of ``slope_s`` seconds.
        The same parameters, bounds, fixed values, step and backend; each window is integrated
        with its log's substeps, and scored with the whole logs' normalisation of each signal
        (its noise level or standard deviation, estimated from the whole logs, so that the
        windows and the whole logs weigh the signals alike). Not for a problem that estimates
        first samples (``initial``: they belong to whole logs)."""
        if self.initial:
            raise ConfigError(
                "the logs cannot be cut into windows while their first samples are estimated",
                where="ga.windows",
                hint="remove ga.windows, or set simulator.initial_state: measured",
            )
        parts = [window_experiments([e], self.model.outputs, length_s, slope_s) for e in self.experiments]
        other = IdentificationProblem(
            self.model,
            [w for ws in parts for w in ws],
            dataclasses.replace(self.fitness_spec, variant="rmse"),  # the normalisation follows
            self.lower,
            self.upper,
            self.fixed,
            step=self.step,
            backend=self.backend,
        )
        other.fitness_spec = self.fitness_spec
        other._norm = self._norm.copy()
        other._std = self._std.copy()
        other.substeps = [s for ws, s in zip(parts, self.substeps, strict=True) for _ in ws]
        return other

    def screening(self) -> IdentificationProblem:
        """A copy that replays in float32 (:mod:`pamid.sim.single`; twice the SIMD lanes),
        everything else shared: what ``ga.screening`` ranks the GA's first generations with.
        Its fitness carries float32 rounding (about 4e-4 relative on the shipped sample):
        never reported. The numpy backend, and a model without float32 kernels, stay float64."""
        other = copy.copy(self)
        other.precision = "float32"
        return other

    def with_substeps(self, substeps: Sequence[int]) -> IdentificationProblem:
        """A copy of the problem that integrates log ``i`` with ``substeps[i]`` RK4 steps per
        sample (everything else shared)."""
        subs = [int(s) for s in substeps]
        if len(subs) != len(self.experiments) or min(subs) < 1:
            raise ValueError("one positive number of substeps per log is needed")
        other = copy.copy(self)
        other.substeps = subs
        return other

    # ---------------------------------------------------------------- parameter sets
    def first_samples(self) -> np.ndarray:
        """The measured first sample of each estimated initial value ``(len(initial),)``
        (report units): the values a set of only the model's parameters takes."""
        sc = self.fitness_spec.scales
        return np.array([self.experiments[x.log].measured[0, x.output] * sc[x.output] for x in self.initial])

    def full(self, values: np.ndarray, initial: Mapping[str, float] | None = None) -> np.ndarray:
        """A whole parameter set ``(dim,)`` from the model's values ``(d,)`` (user units) and,
        optionally, estimated initial values by name (report units); initial values not given
        are the measured first samples. A set already ``(dim,)`` is returned as it is."""
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size == self.dim:
            return values
        if values.size != self.n_model:
            raise ValueError(f"expected {self.n_model} or {self.dim} values, got {values.size}")
        x0 = self.first_samples()
        for k, x in enumerate(self.initial):
            if initial is not None and x.name in initial:
                x0[k] = float(initial[x.name])
        return np.concatenate([values, x0])

    def model_values(self, values: np.ndarray) -> np.ndarray:
        """The model's parameters (user units) of parameter sets ``(..., dim)``: the first ``d`` entries."""
        return np.asarray(values, dtype=float)[..., : self.n_model]

    def initial_values(self, values: np.ndarray) -> dict[str, dict[str, float]]:
        """The estimated initial values of one parameter set ``(dim,)`` as ``{log: {signal:
        value}}`` (report units); empty when none are estimated."""
        vals = np.asarray(values, dtype=float).reshape(-1)
        out: dict[str, dict[str, float]] = {}
        for k, x in enumerate(self.initial):
            log = self.experiments[x.log].name
            out.setdefault(log, {})[self.fitness_spec.signals[x.output]] = float(vals[self.n_model + k])
        return out

    def unit_of(self, name: str) -> str:
        """The unit of parameter ``name``: the model's user unit, or the fitness's report unit
        of an estimated initial value."""
        if name in self.spec.names:
            return self.spec[name].unit
        for x in self.initial:
            if x.name == name:
                return self.fitness_spec.units[x.output]
        raise KeyError(name)

    def _pack(self, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Packed constants and validity of parameter sets ``(n, dim)``."""
        return self.model.pack(self.spec.to_si(vals[:, : self.n_model]))

    def trace(self, i: int, values: np.ndarray, substeps: int) -> tuple[np.ndarray, int]:
        """Simulated outputs ``(T, Y)`` (SI) of one parameter set ``(dim,)`` (user units) on log
        ``i`` with ``substeps`` RK4 steps per sample, and the replay's status (0 ok)."""
        vals = as_population(self.full(values), self.dim)[:1]
        c, valid = self._pack(vals)
        r = self._recorded(i, c, valid, substeps, vals)
        assert r.traces is not None  # recorded
        return r.traces[:, :, 0], int(r.status[0])

    def _recorded(self, i: int, c: np.ndarray, valid: np.ndarray, substeps: int, vals: np.ndarray):
        """:func:`~pamid.sim.replay.replay` of log ``i`` for packed constants ``c`` of parameter
        sets ``vals`` ``(n, dim)``, keeping the traces."""
        e = self.experiments[i]
        return replay(
            self.model,
            c,
            valid,
            self._initial_states(i, c, vals),
            e.inputs,
            e.dt,
            int(substeps),
            e.measured,
            record=True,
            backend=self.backend,
        )

    # ---------------------------------------------------------------- evaluation
    def _initial_states(self, log: Experiment | int, c: np.ndarray, vals: np.ndarray | None = None) -> np.ndarray:
        """The model's initial state ``(S, n)`` on a log (an experiment of the problem or its
        index) from the first sample: measured outputs, and the first inputs under their own
        names (for states a log does not measure, e.g. regulated pressures that start at their
        command); an estimated first-sample value enters as one value per candidate ``(n,)``
        (SI), taken from the parameter sets ``vals`` ``(n, dim)`` (None: the measured ones)."""
        i = (
            log
            if isinstance(log, (int, np.integer))
            else next((k for k, x in enumerate(self.experiments) if x is log), -1)
        )
        e = self.experiments[i] if isinstance(log, (int, np.integer)) else log
        y0: dict = {name: e.inputs[0, j] for j, name in enumerate(self.model.inputs)}
        y0.update({name: e.measured[0, j] for j, name in enumerate(self.model.outputs)})
        sc = self.fitness_spec.scales
        if vals is not None:
            first = self.first_samples()
            for k, x in enumerate(self.initial):
                if x.log == i:  # the measured value plus the change (exact where there is none)
                    change = (vals[:, self.n_model + k] - first[k]) / sc[x.output]
                    y0[self.model.outputs[x.output]] = e.measured[0, x.output] + change
        return self.model.initial_state(y0, e.dy0, c)

    def evaluate_params(self, values: np.ndarray, cutoff: float | None = None) -> Evaluation:
        """Fitness and pooled RMSEs for parameter sets ``(n, d)`` in user units.

        ``cutoff`` (a fitness, or one per candidate ``(n,)``, optional): candidates whose
        fitness is certainly below their cutoff may stop early (:func:`~pamid.sim.replay.replay`'s
        ``stop``). The fitness is ``1 / sum_j w_j RMSE_j`` and every RMSE only grows along a log, so once the partial
        sum exceeds ``1 / cutoff`` the candidate cannot reach the cutoff; it gets status 3
        and the fitness of its partial errors (an upper bound of its true fitness, below
        ``cutoff``). Candidates at or above the cutoff are exact.
        """
        vals = as_population(values, self.dim)
        n = vals.shape[0]
        c, valid = self._pack(vals)
        y = self.model.n_outputs
        sse = np.zeros((y, n))
        status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(np.int8)
        w = np.where(self._used, self.fitness_spec.weights, 0.0)
        coef = self._coefficients()
        limit = None  # the bound on the fitness's denominator, one per candidate
        if cutoff is not None:
            cf = np.broadcast_to(np.asarray(cutoff, dtype=float), (n,))
            with np.errstate(divide="ignore"):
                limit = np.where(np.isfinite(cf) & (cf > 0), 1.0 / np.where(cf > 0, cf, 1.0), np.inf)
        cut = limit is not None and bool(np.any(limit < np.inf))
        live = np.flatnonzero(valid)  # candidates still running
        for i, (e, sub) in enumerate(zip(self.experiments, self.substeps, strict=True)):
            if live.size == 0:
                break
            # only the candidates not stopped or flagged on an earlier log, packed together
            # so that the kernel's queues share them out evenly
            cl = c[:, live] if live.size < n else c
            vl = vals[live] if live.size < n else vals
            stop = (np.where(e.used, coef, 0.0), sse[:, live], limit[live]) if cut and limit is not None else None
            r = replay(
                self.model,
                cl,
                np.ones(live.size, dtype=bool),
                self._initial_states(i, cl, vl),
                e.inputs,
                e.dt,
                sub,
                e.measured,
                backend=self.backend,
                stop=stop,
                precision=self.precision,
            )
            sse[:, live] += np.where(e.used[:, None], r.sse, 0.0)
            status[live] = np.maximum(status[live], r.status)
            live = live[r.status == STATUS_OK]
        with np.errstate(invalid="ignore", divide="ignore"):
            r_si = np.sqrt(sse / np.where(self._used, self._n_total, 1.0)[:, None])  # (Y, n)
        rm = (r_si * self.fitness_spec.scales[:, None]).T  # (n, Y) report units
        scored = (status == STATUS_OK) | (status == STATUS_STOPPED)
        rm[~scored] = np.inf
        terms = rm if self.fitness_spec.variant == "rmse" else rm / self._norm
        total = np.sum(np.where(w > 0, terms * w, 0.0), axis=1)  # inf where flagged
        fit = 1.0 / np.maximum(total, 1e-12)  # a perfect fit is capped, never inf
        fit[~scored | ~np.isfinite(total)] = 0.0
        return Evaluation(fitness=fit, rmse=rm, status=status)

    def _coefficients(self) -> np.ndarray:
        """``(Y,)``: the fitness's denominator is ``sum_j coef_j sqrt(SSE_j)``, SSE in SI pooled
        over the logs (0 for an output no log uses)."""
        w = np.where(self._used, self.fitness_spec.weights, 0.0)
        coef = w * self.fitness_spec.scales / np.sqrt(np.where(self._used, self._n_total, 1.0))
        if self.fitness_spec.variant != "rmse":
            coef = coef / np.where(self._used, self._norm, 1.0)  # unused outputs: already 0
        return coef

    def residual_function(self, genome: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """The least-squares polish's residual vector weighted at ``genome`` (``(d,)``, unit cube).

        Returns ``fun(genomes (n, d)) -> (n, M)``: every used sample of every log, simulated
        minus measured (SI) times ``sqrt(a_j)``, ``a_j = coef_j / sqrt(SSE_j)`` at ``genome``,
        so that half its sum of squares has the gradient of the fitness's denominator
        ``sum_j coef_j sqrt(SSE_j)`` there (:mod:`pamid.ga.lsq`); NaN rows for candidates that
        fail. Replays of the whole logs at the problem's steps, a population per call.
        """
        coef = self._coefficients()

        def raw(genomes: np.ndarray) -> tuple[list, np.ndarray]:
            vals = self.decode(np.atleast_2d(np.asarray(genomes, dtype=float)))
            c, valid = self._pack(vals)
            status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(np.int8)
            parts = []
            for i, (e, sub) in enumerate(zip(self.experiments, self.substeps, strict=True)):
                r = self._recorded(i, c, valid, sub, vals)
                assert r.traces is not None  # recorded
                res = r.traces[:, e.used, :] - e.measured[:, e.used, None]  # (T, Y_i, n)
                parts.append((res, np.flatnonzero(e.used)))
                status = np.maximum(status, r.status)
            return parts, status

        parts, status = raw(np.asarray(genome, dtype=float)[None, :])
        sse = np.zeros(self.model.n_outputs)
        for res, cols in parts:
            sse[cols] += np.nansum(res[:, :, 0] ** 2, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(coef > 0, coef / np.sqrt(np.maximum(sse, 1e-300)), 0.0)
        root = np.sqrt(a)

        def fun(genomes: np.ndarray) -> np.ndarray:
            parts, status = raw(genomes)
            n = status.size
            out = np.concatenate([(res * root[cols][None, :, None]).reshape(-1, n) for res, cols in parts], axis=0).T
            out[status != STATUS_OK] = np.nan
            return np.ascontiguousarray(out)

        return fun

    def evaluate(self, genomes: np.ndarray, cutoff: float | None = None) -> np.ndarray:
        """GA objective: fitness ``(n,)`` of unit-cube genomes ``(n, d)`` (to maximise);
        ``cutoff`` as in :meth:`evaluate_params`."""
        return self.evaluate_params(self.decode(genomes), cutoff).fitness

    def residuals(self, values: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """Simulated minus measured outputs of every log for a population ``(n, d)`` (user units).

        Returns
        -------
        residuals : list of ndarray, shape (T, Y, n)
            Per log, in the report units of the fitness (deg, kPa ...); columns a log does not
            measure hold 0; NaN after a candidate failed.
        status : ndarray of int8, shape (n,)
            Worst status over the logs (0 ok).
        """
        vals = as_population(values, self.dim)
        c, valid = self._pack(vals)
        sc = self.fitness_spec.scales
        status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(np.int8)
        out = []
        for i, (e, sub) in enumerate(zip(self.experiments, self.substeps, strict=True)):
            r = self._recorded(i, c, valid, sub, vals)
            res = (r.traces - e.measured[:, :, None]) * sc[None, :, None]
            res[:, ~e.used, :] = 0.0
            out.append(res)
            status = np.maximum(status, r.status)
        return out, status

    # ---------------------------------------------------------------- reporting
    def simulate(self, values: np.ndarray) -> list[dict]:
        """Replay every log with one parameter set ``(d,)`` (user units), keeping traces.

        Returns
        -------
        list of dict
            Per log: ``name``, ``time`` (s), ``measured`` and ``simulated`` ``(T, Y)`` in
            report units, ``used`` (Y,), ``status`` (int), ``rmse`` and ``fit_percent``
            dicts keyed by signal (report units).
        """
        vals = as_population(self.full(values), self.dim)[:1]
        c, valid = self._pack(vals)
        sc = self.fitness_spec.scales
        out = []
        for i, (e, sub) in enumerate(zip(self.experiments, self.substeps, strict=True)):
            r = self._recorded(i, c, valid, sub, vals)
            assert r.traces is not None  # recorded
            sim = r.traces[:, :, 0] * sc
            meas = e.measured * sc
            res = {
                "name": e.name,
                "time": e.time,
                "measured": meas,
                "simulated": sim,
                "used": e.used,
                "status": int(r.status[0]),
                "rmse": {},
                "fit_percent": {},
            }
            for j, s in enumerate(self.fitness_spec.signals):
                if e.used[j]:
                    res["rmse"][s] = rmse(meas[:, j], sim[:, j])
                    res["fit_percent"][s] = fit_percent(meas[:, j], sim[:, j])
            out.append(res)
        return out


def _pooled_noise(parts: Sequence[np.ndarray]) -> float:
    """The noise level of one signal over several logs (report units): the root mean square of
    each log's :func:`~pamid.identification.initial.noise_level`, weighted by its samples."""
    n = np.array([p.size for p in parts], dtype=float)
    s = np.array([noise_level(p) for p in parts])
    return float(np.sqrt(np.sum(n * s * s) / np.sum(n))) if np.sum(n) > 0 else 0.0

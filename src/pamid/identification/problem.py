"""The identification problem: logs + model + fitness, evaluated for a whole population.

The GA hands over genomes in the unit cube; :meth:`IdentificationProblem.decode` maps them
linearly onto each parameter's search range (user units), the model converts to SI and
packs its constants once, and every log is replayed for all candidates in one call per
log. The fitness is the paper's eq. 20 (docs/model.md section 10)::

    fitness = 1 / sum_s w_s * RMSE_s

with RMSE_s pooled over all samples of all logs and expressed in the report unit of signal
s (deg and kPa by default), or with the ``"nrmse"`` variant, RMSE_s divided by the
standard deviation of the pooled measurement. Invalid or unstable candidates score 0.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pamid.errors import ConfigError
from pamid.ga.box import BoxProblem
from pamid.identification.metrics import fit_percent, rmse
from pamid.models.base import Model, as_population
from pamid.sim.replay import STATUS_INVALID, STATUS_OK, STATUS_STOPPED, Backend, replay, substeps_for

__all__ = ["Experiment", "FitnessSpec", "IdentificationProblem", "Evaluation"]


@dataclass(frozen=True)
class Experiment:
    """One log prepared for the simulator (SI units).

    Attributes
    ----------
    name : str
        Log name used in reports.
    time : ndarray, shape (T,)
        Sample instants (s), uniform.
    dt : float
        Sample time (s).
    inputs : ndarray, shape (T, U)
        Model inputs at each sample, in the model's input order (SI / normalised).
    measured : ndarray, shape (T, Y)
        Measured outputs in the model's output order (SI); columns not measured hold 0.
    used : ndarray of bool, shape (Y,)
        Which outputs are measured and enter the fitness.
    dy0 : mapping
        Derivatives (SI per s) of outputs at the first sample, for the initial state.
    """

    name: str
    time: np.ndarray
    dt: float
    inputs: np.ndarray
    measured: np.ndarray
    used: np.ndarray
    dy0: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FitnessSpec:
    """How errors turn into a fitness.

    Attributes
    ----------
    signals : tuple of str
        Report name of each model output (e.g. ``("theta1", "p_left", "p_right")``).
    units : tuple of str
        Report unit of each output (e.g. ``("deg", "kPa", "kPa")``).
    scales : ndarray, shape (Y,)
        Factor from SI to the report unit (``180/pi`` for deg, ``1e-3`` for kPa).
    weights : ndarray, shape (Y,)
        Weight of each signal's RMSE in the sum.
    variant : {"rmse", "nrmse"}
        Plain RMSE in report units (the paper) or RMSE / std(measured).
    """

    signals: tuple[str, ...]
    units: tuple[str, ...]
    scales: np.ndarray
    weights: np.ndarray
    variant: Literal["rmse", "nrmse"] = "rmse"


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
    ):
        self.model = model
        self.spec = model.params
        super().__init__(self.spec.names, lower, upper, fixed, where="parameters")
        self.experiments = tuple(experiments)
        self.fitness_spec = fitness
        self.step = float(step)
        self.backend = backend
        if not self.experiments:
            raise ConfigError("no experiments to fit", where="experiments", hint="list at least one log")
        self.substeps = [substeps_for(e.dt, self.step) for e in self.experiments]
        y = model.n_outputs
        self._n_total = np.zeros(y)
        pooled: list[list[np.ndarray]] = [[] for _ in range(y)]
        for e in self.experiments:
            self._n_total += e.used * e.measured.shape[0]
            for j in range(y):
                if e.used[j]:
                    pooled[j].append(e.measured[:, j] * fitness.scales[j])
        self._used = self._n_total > 0
        self._std = np.array([np.std(np.concatenate(p)) if p else np.nan for p in pooled])
        if fitness.variant == "nrmse" and np.any(self._used & ~(self._std > 0)):
            raise ConfigError(
                "the nrmse fitness needs signals that vary",
                where="fitness.variant",
                hint="use variant: rmse for constant signals",
            )

    def with_substeps(self, substeps: Sequence[int]) -> IdentificationProblem:
        """A copy of the problem that integrates log ``i`` with ``substeps[i]`` RK4 steps per
        sample (everything else shared)."""
        subs = [int(s) for s in substeps]
        if len(subs) != len(self.experiments) or min(subs) < 1:
            raise ValueError("one positive number of substeps per log is needed")
        other = copy.copy(self)
        other.substeps = subs
        return other

    def trace(self, i: int, values: np.ndarray, substeps: int) -> tuple[np.ndarray, int]:
        """Simulated outputs ``(T, Y)`` (SI) of one parameter set ``(d,)`` (user units) on log
        ``i`` with ``substeps`` RK4 steps per sample, and the replay's status (0 ok)."""
        e = self.experiments[i]
        vals = as_population(values, self.dim)[:1]
        c, valid = self.model.pack(self.spec.to_si(vals))
        r = self._recorded(e, c, valid, substeps)
        assert r.traces is not None  # recorded
        return r.traces[:, :, 0], int(r.status[0])

    def _recorded(self, e: Experiment, c: np.ndarray, valid: np.ndarray, substeps: int):
        """:func:`~pamid.sim.replay.replay` of log ``e`` for packed constants ``c``, keeping the traces."""
        return replay(
            self.model,
            c,
            valid,
            self._initial_states(e, c),
            e.inputs,
            e.dt,
            int(substeps),
            e.measured,
            record=True,
            backend=self.backend,
        )

    # ---------------------------------------------------------------- evaluation
    def _initial_states(self, e: Experiment, c: np.ndarray) -> np.ndarray:
        """The model's initial state from the first sample: measured outputs, and the first
        inputs under their own names (for states a log does not measure, e.g. regulated
        pressures that start at their command)."""
        y0 = {name: e.inputs[0, j] for j, name in enumerate(self.model.inputs)}
        y0.update({name: e.measured[0, j] for j, name in enumerate(self.model.outputs)})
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
        c, valid = self.model.pack(self.spec.to_si(vals))
        y = self.model.n_outputs
        sse = np.zeros((y, n))
        status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(np.int8)
        w = np.where(self._used, self.fitness_spec.weights, 0.0)
        # sum_j coef_j sqrt(SSE_j) is the fitness's denominator, SSE in SI
        coef = w * self.fitness_spec.scales / np.sqrt(np.where(self._used, self._n_total, 1.0))
        if self.fitness_spec.variant == "nrmse":
            coef = coef / np.where(self._used, self._std, 1.0)  # unused outputs: already 0
        limit = None  # the bound on the fitness's denominator, one per candidate
        if cutoff is not None:
            cf = np.broadcast_to(np.asarray(cutoff, dtype=float), (n,))
            with np.errstate(divide="ignore"):
                limit = np.where(np.isfinite(cf) & (cf > 0), 1.0 / np.where(cf > 0, cf, 1.0), np.inf)
        cut = limit is not None and bool(np.any(limit < np.inf))
        live = np.flatnonzero(valid)  # candidates still running
        for e, sub in zip(self.experiments, self.substeps, strict=True):
            if live.size == 0:
                break
            # only the candidates not stopped or flagged on an earlier log, packed together
            # so that the kernel's queues share them out evenly
            cl = c[:, live] if live.size < n else c
            stop = (np.where(e.used, coef, 0.0), sse[:, live], limit[live]) if cut and limit is not None else None
            r = replay(
                self.model,
                cl,
                np.ones(live.size, dtype=bool),
                self._initial_states(e, cl),
                e.inputs,
                e.dt,
                sub,
                e.measured,
                backend=self.backend,
                stop=stop,
            )
            sse[:, live] += np.where(e.used[:, None], r.sse, 0.0)
            status[live] = np.maximum(status[live], r.status)
            live = live[r.status == STATUS_OK]
        with np.errstate(invalid="ignore", divide="ignore"):
            r_si = np.sqrt(sse / np.where(self._used, self._n_total, 1.0)[:, None])  # (Y, n)
        rm = (r_si * self.fitness_spec.scales[:, None]).T  # (n, Y) report units
        scored = (status == STATUS_OK) | (status == STATUS_STOPPED)
        rm[~scored] = np.inf
        terms = rm if self.fitness_spec.variant == "rmse" else rm / self._std
        total = np.sum(np.where(w > 0, terms * w, 0.0), axis=1)  # inf where flagged
        fit = 1.0 / np.maximum(total, 1e-12)  # a perfect fit is capped, never inf
        fit[~scored | ~np.isfinite(total)] = 0.0
        return Evaluation(fitness=fit, rmse=rm, status=status)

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
        c, valid = self.model.pack(self.spec.to_si(vals))
        sc = self.fitness_spec.scales
        status = np.where(valid, STATUS_OK, STATUS_INVALID).astype(np.int8)
        out = []
        for e, sub in zip(self.experiments, self.substeps, strict=True):
            r = self._recorded(e, c, valid, sub)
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
        vals = as_population(values, self.dim)[:1]
        c, valid = self.model.pack(self.spec.to_si(vals))
        sc = self.fitness_spec.scales
        out = []
        for e, sub in zip(self.experiments, self.substeps, strict=True):
            r = self._recorded(e, c, valid, sub)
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

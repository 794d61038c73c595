"""The ``ga:`` and ``compute:`` sections: the search, its local phase, islands, CMA-ES, the cluster."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from pamid.config.common import MAX_GENERATIONS, MAX_POPULATION, WORKERS_PER_CPU, Int, Strict, _expand, _max_workers
from pamid.errors import shown

# --------------------------------------------------------------------------- loading

#: The ``ga:`` section of an identify config that has none: the default search for a fit
#: from scratch (docs/config.md, section ``ga``). Islands with restarts keep several basins
#: alive, children surely below the median stop simulating, the run ends once its best has not
#: improved for ``stall_generations``, and a CMA-ES polish starts from each distinct best of the
#: archive. Where the model allows it (:attr:`~pamid.models.base.Model.window_starts`), the
#: search runs on the logs cut into 1 s windows, each from its measured first sample, and the
#: polish on the whole logs (elsewhere the windows are left out). The search and the polish
#: maximise the fitness of each signal's RMSE over its noise level (no signal is ignored; the
#: result is reported in the config's fitness). Overrides
#: (``--population``, ``--generations``) apply on top of it. Measured by
#: ``benchmarks/arm_scratch.py`` on plants spread over Table 4's ranges (docs/performance.md).
DEFAULT_SEARCH: dict[str, Any] = {
    "population": 30,
    "generations": 500,
    "cutoff_quantile": 0.5,
    "stall_generations": 150,
    "islands": {
        "count": 8,
        "migration_every": 10,
        "migrants": 1,
        "topology": "random",
        "restart_after": 30,
        "restart_tol": 1e-3,
        "archive": 4,
    },
    "polish": {"enabled": True, "method": "CMA-ES", "maxiter": 500, "sigma0": [0.1, 0.03, 0.01]},
    "windows": {"length_s": 1.0, "slope_s": 0.05},
    "objective": "noise",
}


def default_search(overrides: Any = None, base: Mapping | None = None) -> dict[str, Any]:
    """A copy of :data:`DEFAULT_SEARCH` (or of ``base``, a ``ga`` section made from it) for the
    ``ga`` overrides ``overrides`` to be merged into, less its keys that those overrides make
    meaningless: its islands when they choose ``method: cma-es``, its CMA-ES step sizes when
    they choose another polish method (so that an override never meets an error about a key
    the user did not write)."""
    out = copy.deepcopy(dict(DEFAULT_SEARCH if base is None else base))
    over = overrides if isinstance(overrides, Mapping) else {}
    if over.get("method") == "cma-es" and over.get("islands") is None:
        out.pop("islands", None)
    pol = over.get("polish")
    if isinstance(pol, Mapping) and pol.get("method") not in (None, "CMA-ES") and pol.get("sigma0") is None:
        if isinstance(out.get("polish"), dict):
            out["polish"].pop("sigma0", None)
    return out


class PolishConfig(Strict):
    """Optional local optimisation of the GA's best (scipy.optimize)."""

    enabled: bool = False
    method: Literal["Powell", "Nelder-Mead", "L-BFGS-B", "CMA-ES", "least-squares"] = Field(
        "Powell",
        description="the local method; least-squares: trust-region steps on the logs' residual vector with "
        "batched finite-difference Jacobians (pamid identify only)",
    )
    maxiter: Int | None = Field(None, ge=1)
    sigma0: float | list[float] | None = Field(
        None,
        description="CMA-ES's initial step size, a fraction of each parameter's range (null: 0.1); a list "
        "runs CMA-ES once per step size, each run from the best so far, each up to maxiter generations",
    )

    @field_validator("sigma0", mode="before")
    @classmethod
    def _sigma0_not_bool(cls, v):
        if isinstance(v, bool) or (isinstance(v, list) and any(isinstance(x, bool) for x in v)):
            raise ValueError(f"must be a step size in (0, 1] or a list of them, got {str(v).lower()} (a yes/no value)")
        return v

    @field_validator("sigma0")
    @classmethod
    def _sigma0_range(cls, v):
        if v is None:
            return v
        values = v if isinstance(v, list) else [v]
        if not values or any(not 0.0 < float(x) <= 1.0 for x in values):  # yes/no values: refused before
            raise ValueError(f"must be a step size in (0, 1] or a non-empty list of them, got {v!r}")
        return v

    @model_validator(mode="after")
    def _sigma0_needs_cma(self) -> PolishConfig:
        if self.sigma0 is not None and self.method != "CMA-ES":
            raise ValueError(f"polish.sigma0 is CMA-ES's step size; method {self.method} has none")
        return self

    def cma_sigma0(self) -> float | list[float] | None:
        """``sigma0`` where the polish runs CMA-ES, else None (what :func:`pamid.ga.polish` takes)."""
        return self.sigma0 if self.enabled and self.method == "CMA-ES" else None


class CMAConfig(Strict):
    """CMA-ES with IPOP restarts as the global search (``ga.method: cma-es``, docs/ga.md)."""

    sigma0: float = Field(0.3, gt=0, le=1, description="initial step size, as a fraction of each parameter's range")
    popsize: Int | None = Field(
        None, ge=2, le=100_000, description="candidates per generation of the first run (null: 4 + 3 ln n)"
    )
    restarts: Int = Field(9, ge=0, le=100, description="restarts from fresh random means")
    incpopsize: float = Field(2.0, ge=1, le=10, description="population factor at each restart (IPOP)")
    restart_after: Int | None = Field(
        None,
        ge=1,
        le=MAX_GENERATIONS,
        description="also end a run whose best rose by at most restart_tol of itself over this many generations",
    )
    restart_tol: float = Field(
        0.0, ge=0, lt=1, description="the fraction of its best that a run must gain over restart_after generations"
    )

    @model_validator(mode="after")
    def _tol_needs_after(self) -> CMAConfig:
        if self.restart_tol > 0 and self.restart_after is None:
            raise ValueError("ga.cma.restart_tol needs ga.cma.restart_after (the generations it is measured over)")
        return self

    def options(self):
        """These settings as :class:`~pamid.ga.cmaes.CMAOptions`."""
        from pamid.ga.cmaes import CMAOptions

        return CMAOptions(
            sigma0=float(self.sigma0),
            popsize=self.popsize,
            restarts=int(self.restarts),
            incpopsize=float(self.incpopsize),
            restart_after=self.restart_after,
            restart_tol=float(self.restart_tol),
        )


class IslandsConfig(Strict):
    """The island model (docs/ga.md): several populations of ``ga.population`` each, evolving
    apart, the best migrating every ``migration_every`` generations, stagnant ones restarted."""

    count: Int = Field(4, ge=1, le=1024, description="islands (each of ga.population individuals)")
    migration_every: Int = Field(
        10, ge=1, le=MAX_GENERATIONS, description="generations between migrations (and restarts, stop checks)"
    )
    migrants: Int = Field(2, ge=0, description="best individuals each island sends per migration")
    topology: Literal["ring", "random"] = Field("ring", description="to the next island, or to a random other one")
    restart_after: Int | None = Field(
        60,
        ge=1,
        le=MAX_GENERATIONS,
        description="restart an island whose best did not improve for this many generations (null: never)",
    )
    archive: Int = Field(3, ge=1, le=100, description="distinct bests kept; the polish starts from each")
    restart_tol: float = Field(
        0.0,
        ge=0,
        lt=1,
        description="with > 0: also restart an island whose best rose by at most this fraction of itself over "
        "restart_after generations (0: only one that did not improve at all)",
    )

    def options(self):
        """These settings as :class:`~pamid.ga.islands.IslandOptions`."""
        from pamid.ga.islands import IslandOptions

        return IslandOptions(
            count=self.count,
            migration_every=self.migration_every,
            migrants=self.migrants,
            topology=self.topology,
            restart_after=self.restart_after,
            archive=self.archive,
            restart_tol=self.restart_tol,
        )


class TLSConfig(Strict):
    """The certificates of a ``tls://`` scheduler (docs/config.md): the certificate authority
    that signed the scheduler's certificate, and this client's certificate and key. Relative
    paths resolve against the config file's folder; each file must exist."""

    ca_file: Path = Field(description="PEM file of the certificate authority that signed the scheduler's certificate")
    cert: Path = Field(description="PEM file of this client's certificate")
    key: Path | None = Field(None, description="PEM file of this client's private key (null: it is in cert)")

    @field_validator("ca_file", "cert", "key")
    @classmethod
    def _readable(cls, v: Path | None, info: ValidationInfo) -> Path | None:
        if v is None:
            return v
        base = (info.context or {}).get("base")
        p = _expand(Path(v))
        if not p.is_absolute() and base is not None:
            p = (Path(base) / p).resolve()
        if not p.is_file():
            raise ValueError(
                f"{shown(str(v))} is not a file: give the PEM file's path (relative paths resolve against "
                "the config file's folder)"
            )
        return p

    @model_validator(mode="after")
    def _loads(self) -> TLSConfig:
        """The files load as a certificate authority and a certificate with its key (an
        encrypted key is refused: it would ask for its passphrase on the terminal)."""
        import ssl

        try:
            ctx = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(self.ca_file))
        except (ssl.SSLError, OSError, ValueError) as exc:
            raise ValueError(f"ca_file {shown(str(self.ca_file))} is not a PEM certificate: {exc}") from None
        try:
            ctx.load_cert_chain(str(self.cert), None if self.key is None else str(self.key), password=lambda: b"")
        except (ssl.SSLError, OSError, ValueError) as exc:
            raise ValueError(
                f"cert {shown(str(self.cert))} and key {shown(str(self.key))} do not load as a PEM certificate and "
                f"its unencrypted private key: {exc}"
            ) from None
        return self


class ComputeConfig(Strict):
    """Where the search runs (docs/config.md): a Dask cluster, or in this process when the
    section is absent. The result does not depend on it."""

    scheduler: str | None = Field(
        None, description="address of a running Dask scheduler, tcp://HOST:8786 or tls://HOST:8786"
    )
    workers: Int | None = Field(
        None,
        ge=1,
        le=256,
        description="start a local Dask cluster of this many worker processes (and close it at the end)",
    )
    threads_per_worker: Int = Field(1, ge=1, le=256, description="numba threads of each worker's task")
    connect_timeout_s: float = Field(
        20.0, gt=0, le=3600, description="how long to wait for the scheduler to answer (connect and handshake, s)"
    )
    worker_timeout_s: float = Field(
        60.0,
        gt=0,
        le=86400,
        description="how long a run waits for a worker, at the start and after losing every worker (s)",
    )
    tls: TLSConfig | None = Field(None, description="certificates of a tls:// scheduler")

    @field_validator("workers")
    @classmethod
    def _workers_bound(cls, v: int | None) -> int | None:
        if v is not None and v > _max_workers():
            import os

            raise ValueError(
                f"{v} local workers is more than {WORKERS_PER_CPU} per CPU core ({_max_workers()} on this "
                f"machine's {os.cpu_count() or 1} cores): each worker is a process with its own memory, and more "
                "than the cores only slows the run; for more, start workers on other machines and give "
                "their scheduler"
            )
        return v

    @field_validator("scheduler")
    @classmethod
    def _address(cls, v: str | None) -> str | None:
        from pamid.compute.address import check_address

        return None if v is None else check_address(v)

    @model_validator(mode="after")
    def _one(self) -> ComputeConfig:
        if (self.scheduler is None) == (self.workers is None):
            raise ValueError(
                "give either scheduler: tcp://HOST:PORT (a running cluster) or workers: N "
                "(a local cluster), not both and not neither"
            )
        tls = self.scheduler is not None and self.scheduler.startswith("tls://")
        if tls and self.tls is None:
            raise ValueError(
                "a tls:// scheduler needs certificates: add compute.tls: {ca_file: CA.pem, cert: CLIENT.pem, "
                "key: CLIENT.key} to the config, or give the scheduler's tcp:// address"
            )
        if self.tls is not None and not tls:
            raise ValueError(
                "compute.tls holds the certificates of a tls:// scheduler: give its tls://HOST:PORT address "
                "or remove compute.tls"
            )
        return self


class WindowsConfig(Strict):
    """The global search on the logs cut into windows (multiple shooting, docs/ga.md): each
    window simulated from its own measured first sample, the polish on the whole logs."""

    length_s: float = Field(1.0, gt=0, le=1e6, description="window length (s)")
    slope_s: float = Field(
        0.05,
        gt=0,
        le=1e3,
        description="width of the centred Savitzky-Golay fit that gives the outputs' derivatives "
        "(the arm's angular velocity) at each window's start (s)",
    )


class GAConfig(Strict):
    """Genetic algorithm settings (defaults: the paper's)."""

    population: Int = Field(500, ge=2, description=f"individuals per generation (at most {MAX_POPULATION:,})")
    generations: Int = Field(
        1000, ge=1, le=MAX_GENERATIONS, description=f"maximum generations (at most {MAX_GENERATIONS:,})"
    )
    pc: float = Field(0.6, ge=0, le=1, description="crossover probability")
    pm: float = Field(0.4, ge=0, le=1, description="mutation probability per child")
    elite: Int = Field(1, ge=0, description="elites copied unchanged")
    tournament: Int = Field(2, ge=1, description="tournament size")
    stall_generations: Int | None = Field(
        None, ge=1, le=MAX_GENERATIONS, description="stop after this many generations without improvement"
    )
    stall_tol: float = Field(0.0, ge=0, description="improvement that resets the stall counter")
    target_fitness: float | None = Field(None, description="stop when the best fitness reaches this")
    max_time_s: float | None = Field(None, gt=0, description="wall-clock budget (s)")
    cutoff_quantile: float | None = Field(
        None,
        gt=0,
        lt=1,
        description=(
            "early stop: children whose fitness is certainly below this quantile of the population's "
            "stop simulating and keep an upper bound (identify only; null: every child exact)"
        ),
    )
    screen_generations: Int = Field(
        0,
        ge=0,
        le=MAX_GENERATIONS,
        description=(
            "the first K generations are ranked by a float32 simulation (1.6-2.6x the throughput on AVX2), "
            "each generation's best checked in float64, and the population ranked again in float64 at "
            "generation K; only float64 numbers are reported (identify, the GA of one population; 0: none)"
        ),
    )
    checkpoint_every: Int = Field(
        10,
        ge=0,
        le=MAX_GENERATIONS,
        description="write a checkpoint every K generations (0: never; Ctrl-C always writes one)",
    )
    polish: PolishConfig = PolishConfig()
    islands: IslandsConfig | None = Field(None, description="the island model (null: one population, the paper's GA)")
    method: Literal["ga", "cma-es"] = Field(
        "ga", description="the global search: the GA (one population or islands), or CMA-ES with IPOP restarts"
    )
    cma: CMAConfig = CMAConfig()
    windows: WindowsConfig | None = Field(
        None,
        description="the global search maximises its objective on the logs cut into windows of length_s, "
        "each from its measured first sample; the polish, the step check and the report use the whole logs "
        "(identify, models whose state follows from their measured outputs; null or false: the whole logs)",
    )

    @field_validator("windows", mode="before")
    @classmethod
    def _windows_off(cls, v: Any) -> Any:
        """``windows: false`` switches the windows off, as null does; it is also how an
        override (where null means "not given") switches off the default search's.
        ``windows: true`` gives the default windows."""
        if isinstance(v, bool):
            return {} if v else None
        return v

    objective: Literal["fitness", "noise"] = Field(
        "fitness",
        description="what the search and its polish maximise (identify): the fitness, or 1 / the sum of each "
        "signal's RMSE over its noise level estimated from the logs (the result is reported in the fitness)",
    )

    def options(self):
        """These settings as the engine's :class:`~pamid.ga.GAOptions`."""
        from pamid.ga import GAOptions

        return GAOptions(
            population=self.population,
            generations=self.generations,
            pc=self.pc,
            pm=self.pm,
            elite=self.elite,
            tournament=self.tournament,
            stall_generations=self.stall_generations,
            stall_tol=self.stall_tol,
            target_fitness=self.target_fitness,
            max_time_s=self.max_time_s,
            cutoff_quantile=self.cutoff_quantile,
            screen_generations=self.screen_generations,
        )

    @field_validator("population")
    @classmethod
    def _population_bound(cls, v: int) -> int:
        if v > MAX_POPULATION:
            raise ValueError(
                f"population {v:,} is above the limit of {MAX_POPULATION:,}: every generation simulates "
                "each individual and holds population x parameters numbers (the paper uses 500)"
            )
        return v

    @model_validator(mode="after")
    def _sizes(self) -> GAConfig:
        if self.method == "cma-es":
            if self.islands is not None:
                raise ValueError("ga.method cma-es runs one strategy with restarts, not islands: remove ga.islands")
        if self.screen_generations and (self.method == "cma-es" or self.islands is not None):
            raise ValueError(
                "ga.screen_generations screens the GA of one population: remove it, or ga.islands / ga.method: cma-es"
            )
        if self.elite >= self.population:
            raise ValueError(f"elite ({self.elite}) must be smaller than population ({self.population})")
        if self.tournament > self.population:
            raise ValueError(f"tournament ({self.tournament}) cannot exceed population ({self.population})")
        return self

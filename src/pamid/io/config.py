"""YAML experiment configs, validated with pydantic.

Every config is read with ``yaml.safe_load`` and validated against a schema in which
unknown keys are errors. Problems become one :class:`~pamid.errors.ConfigError` line:
``FILE: key.path: what (how to fix)``. Relative paths in a config resolve against the
config file's folder. Units are the user's and named in the keys (``step_ms``,
``p_atm_kPa``...); they are converted to SI where the config is turned into a model.
"""

from __future__ import annotations

import copy
import difflib
import logging
import math
import unicodedata
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from pamid.errors import ConfigError, PamidError, shown
from pamid.io.logs import LogFormat
from pamid.models import registry
from pamid.models.arm import ARM_PARAMS, ArmConstants
from pamid.models.base import Model, ParamSpec
from pamid.models.elbow import JointConstants
from pamid.models.registry import ModelDescriptor
from pamid.models.tanks import TanksConstants

__all__ = [
    "ConstantsConfig",
    "ParameterConfig",
    "ExperimentConfig",
    "SimulatorConfig",
    "PolishConfig",
    "GAConfig",
    "FitnessConfig",
    "MusclesConfig",
    "IdentifyConfig",
    "SynthConfig",
    "JointConstants",
    "TanksConstants",
    "PythonModel",
    "descriptor_of",
    "load_config",
    "load_identify_config",
    "load_synth_config",
    "read_yaml",
    "DEFAULT_STEP_MS",
    "SYNTH_STEP_MS",
    "MAX_POPULATION",
    "MAX_GENERATIONS",
    "WORKERS_PER_CPU",
    "MAX_SAMPLES",
    "Int",
    "check_name",
    "check_samples",
]

_log = logging.getLogger(__name__)

#: Default internal RK4 step (ms), from the convergence study in docs/model.md.
DEFAULT_STEP_MS = 5.0  #: identification's RK4 step (docs/model.md section 11)
SYNTH_STEP_MS = 2.0  #: a synthetic log's truth simulation, finer than identification's
#: smaller internal steps (ms) are refused: almost surely seconds given for milliseconds
MIN_STEP_MS = 0.01


def yaml_switch(v):
    """YAML 1.1 reads an unquoted ``off`` / ``on`` (and ``no`` / ``yes``) as a boolean: give a
    setting whose values are words the word back (False -> 'off', True -> 'on'); anything else
    unchanged, for the field's own check."""
    if v is False:
        return "off"
    if v is True:
        return "on"
    return v


def check_step_ms(v: float) -> float:
    """Refuse an RK4 step below :data:`MIN_STEP_MS` ms (a value in seconds given for ms)."""
    if v < MIN_STEP_MS:
        raise ValueError(
            f"step_ms is in milliseconds: {v:g} ms is below {MIN_STEP_MS:g} ms and would take "
            f"{1 / v:g} RK4 steps per ms (did you give seconds? 2 ms is step_ms: 2)"
        )
    return v


#: the largest GA population (individuals per generation)
MAX_POPULATION = 10_000_000
#: the most generations a search may be given (and the largest generation count of any key:
#: stall, screening, checkpoint, migration and restart periods); a run meant to end on its
#: time budget (ga.max_time_s) can still be given this many
MAX_GENERATIONS = 1_000_000_000
#: the most local Dask worker processes per CPU core (compute.workers, --workers)
WORKERS_PER_CPU = 4


def _max_workers() -> int:
    import os

    return WORKERS_PER_CPU * (os.cpu_count() or 1)


def _not_null_folder(v: Any) -> Any:
    """Refuse a null output folder in words: ``output_dir: ~`` and ``output_dir:`` are null in
    YAML, not the home folder."""
    if v is None:
        raise ValueError(
            "output_dir is empty (null): in YAML `~` and a missing value are null, not the home folder; "
            "give a folder, e.g. output_dir: runs/identify, or quote a path in the home folder: '~/runs'"
        )
    return v


#: an output folder: a path, never null
OutputDir = Annotated[Path, BeforeValidator(_not_null_folder)]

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


#: the most samples of one simulated log or scenario (duration / sample time)
MAX_SAMPLES = 50_000_000


def check_samples(duration_s: float, sample_time_ms: float, where: str = "duration_s") -> None:
    """Refuse a duration that makes more than :data:`MAX_SAMPLES` samples at the sample time
    (ValueError, before anything is simulated or allocated)."""
    n = duration_s / (sample_time_ms * 1e-3) + 1
    if not math.isfinite(n) or n > MAX_SAMPLES:
        raise ValueError(
            f"{where}: {duration_s:g} s at sample_time_ms {sample_time_ms:g} makes {n:.3g} samples; "
            f"a simulated log holds at most {MAX_SAMPLES:,} (is the duration in seconds and the "
            "sample time in milliseconds?)"
        )


def _whole_number(v: Any) -> Any:
    """Refuse true/false where a whole number belongs (pydantic would read true as 1)."""
    if isinstance(v, bool):
        raise ValueError(f"must be a whole number, got {str(v).lower()} (a yes/no value)")
    return v


#: a whole number that is not a bool (``seed: true`` is an error, not seed 1)
Int = Annotated[int, BeforeValidator(_whole_number)]


def check_name(v: Any) -> Any:
    """Refuse a name that is not a plain name: it goes into file names (``fit_NAME.png``), so it
    must not hold a path separator or a control character, nor be ``.`` or ``..``."""
    if not isinstance(v, str):
        return v
    bad = next((c for c in v if c in "/\\" or unicodedata.category(c) == "Cc"), None)
    if bad is not None or v.strip() in (".", ".."):
        what = f"it contains {bad!r}" if bad is not None else "it is a path component"
        raise ValueError(
            f"name {shown(v)} is not a plain name ({what}): names go into file names; give one "
            "without '/', '\\', control characters, and not '.' or '..'"
        )
    return v


class Strict(BaseModel):
    """Base of every config section: unknown keys are errors, values are checked on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


#: the arm's constants schema (it lives with the arm, :mod:`pamid.models.arm`)
ConstantsConfig = ArmConstants


class PythonModel(Strict):
    """A model in the user's own Python file: ``model: {python: path/to/file.py:ClassName}``."""

    python: str = Field(description="'path/to/file.py:ClassName', the path relative to the config's folder")


ModelRef = str | PythonModel


def _base_of(info) -> Path | None:
    ctx = getattr(info, "context", None) or {}
    base = ctx.get("base")
    return Path(base) if base is not None else None


def descriptor_of(model: ModelRef, base: Path | None = None) -> ModelDescriptor:
    """The registry's descriptor of a config's ``model:`` value (ModelError if unknown)."""
    return registry.resolve(model, base)


def _model_ref(name: Any) -> Any:
    """A config's raw ``model:`` value as a name or a :class:`PythonModel`, or None if malformed."""
    if isinstance(name, dict) and set(name) == {"python"} and isinstance(name["python"], str):
        return PythonModel(python=name["python"])
    if isinstance(name, (str, PythonModel)):
        return name
    return None


def _constants_for(data: Any, info=None) -> Any:
    """Validate ``constants`` with the schema of the config's ``model`` (a before-validator)."""
    if not isinstance(data, dict):
        return data
    ref = _model_ref(data.get("model", "pam-arm"))
    if ref is None or (isinstance(ref, str) and ref not in registry.names()):
        return data  # the model field reports the problem
    try:
        desc = descriptor_of(ref, _base_of(info))
    except PamidError as exc:
        raise ValueError(
            f"model: {exc.what}" + (f" ({exc.where})" if exc.where else "") + (f"; {exc.hint}" if exc.hint else "")
        ) from None
    given = data.get("constants")
    if desc.constants is None:
        if given:
            raise ValueError(f"constants: model {desc.name} has no constants; remove the section")
        return {**data, "constants": None}
    if isinstance(given, desc.constants):
        return data
    if given is not None and not isinstance(given, dict):
        raise ValueError(f"constants must be a mapping, got {shown(given)}")
    try:
        obj = desc.constants.model_validate(given or {})
    except ValidationError as exc:
        where, msg = _validation_message(exc)
        known = ", ".join(desc.constants.model_fields) or "none"
        raise ValueError(f"constants.{where}: {msg} (constants of model {desc.name}: {known})") from None
    return {**data, "constants": obj}


def _check_model_name(v: Any) -> Any:
    if _model_ref(v) is None:
        raise ValueError(
            f"model must be a model name ({', '.join(registry.names())}) or "
            f"{{python: path/to/file.py:ClassName}}, got {shown(v)}"
        )
    if isinstance(v, str) and v not in registry.names():
        import difflib

        known = registry.names()
        close = difflib.get_close_matches(v, list(known), n=1)
        raise ValueError(
            f"unknown model {shown(v)}; "
            + (f"did you mean {close[0]!r}? " if close else "")
            + f"known models: {', '.join(known)}, or {{python: file.py:ClassName}} for your own"
        )
    return v


class ParameterConfig(Strict):
    """Search settings of one parameter, in the paper's units (see docs/config.md)."""

    lower: float | None = Field(None, description="lower bound (default: Table 4)")
    upper: float | None = Field(None, description="upper bound (default: Table 4)")
    fixed: float | None = Field(None, description="hold the parameter at this value")
    initial: float | None = Field(None, description="initial guess, seeded into the first population")

    @field_validator("lower", "upper", "fixed", "initial")
    @classmethod
    def _finite(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError(f"must be a finite number, got {v}")
        return v


Configuration = Literal["short", "long"] | float


class ExperimentConfig(Strict):
    """One log to fit."""

    name: str | None = Field(
        None, description="name in reports and file names (default: the file stem); no '/', '\\' or control characters"
    )
    log: Path = Field(description="CSV or Parquet file, relative to the config's folder")

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    configuration: Configuration = Field(
        "short", description="'short' (theta2 = 0), 'long' (theta2 = 180 deg) or theta2 in deg"
    )
    window: tuple[float, float] | None = Field(None, description="[start, end] time window (s)")
    resample: bool = Field(False, description="resample a non-uniform log onto a uniform grid")
    format: LogFormat | None = Field(None, description="column mapping for this log (default: the top-level format)")

    @field_validator("configuration", mode="before")
    @classmethod
    def _configuration(cls, v):
        return _parse_configuration(v)

    @field_validator("window")
    @classmethod
    def _window_order(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"window start must be before its end, got {list(v)}")
        return v

    @property
    def theta2_rad(self) -> float:
        """theta2 of the configuration (rad)."""
        if self.configuration == "short":
            return 0.0
        if self.configuration == "long":
            return math.pi
        return math.radians(float(self.configuration))


def _parse_configuration(v):
    if isinstance(v, str) and v.strip().lower() in ("short", "long"):
        return v.strip().lower()
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        try:
            angle = float(v)
        except OverflowError:  # an integer beyond a float's range
            angle = math.inf
        if math.isfinite(angle) and 0 <= angle <= 180:
            return angle
    raise ValueError(
        f"configuration must be 'short' (theta2 = 0), 'long' (theta2 = 180 deg) or a theta2 "
        f"angle in deg between 0 and 180, got {shown(v)}"
    )


class SimulatorConfig(Strict):
    """Integrator settings."""

    step_ms: float = Field(
        DEFAULT_STEP_MS,
        gt=0,
        le=1000,
        description="largest internal RK4 step (ms); default: the model's (the arm 2.5 ms), else 5 ms",
    )

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    _switch = field_validator("step_check", mode="before")(classmethod(lambda cls, v: yaml_switch(v)))
    step_check: Literal["refine", "check", "off"] = Field(
        "refine",
        description="per log, halve the step until step doubling puts the reported parameter set's outputs "
        "within tolerance; refine: then re-optimise locally at those steps; check: only re-score; off: fixed step",
    )
    tolerance: dict[str, float] | None = Field(
        None,
        description="largest RK4 error per signal, in the fitness units (default: the model's, "
        "the arm 0.01 deg and 0.5 kPa; else 1 % of the signal's standard deviation)",
    )
    backend: Literal["numba", "numpy"] = Field("numba", description="compiled (numba) or pure numpy")
    threads: Int | None = Field(None, ge=1, description="numba threads (default: all cores)")
    initial_velocity: Literal["derivative", "zero"] = Field(
        "zero", description="initial omega: 0 (log starts at rest) or the smoothed derivative of the logged angle"
    )
    initial_state: Literal["measured", "estimate"] = Field(
        "measured",
        description="each log starts from its first sample (measured), or the first-sample values of "
        "initial_signals are fitted per log as nuisance parameters (estimate)",
    )
    initial_signals: list[str] | None = Field(
        None, description="signals whose first-sample value is estimated (default: every measured output)"
    )
    initial_range: dict[str, float] | None = Field(
        None,
        description="half-width of each estimated first-sample value's search around the measured sample, "
        "fitness units (default: 10 x the log's noise level)",
    )

    @field_validator("tolerance")
    @classmethod
    def _positive_tolerance(cls, v):
        for name, x in (v or {}).items():
            if not (math.isfinite(x) and x > 0):
                raise ValueError(f"the tolerance of {shown(name)} must be a positive number, got {x!r}")
        return v


class PolishConfig(Strict):
    """Optional local optimisation of the GA's best (scipy.optimize)."""

    enabled: bool = False
    method: Literal["Powell", "Nelder-Mead", "L-BFGS-B", "CMA-ES"] = "Powell"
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


class FitnessConfig(Strict):
    """The fitness (eq. 20) and the units in which errors are reported.

    ``units`` and ``weights`` are keyed by the model's output signals (the arm: theta1, p_left,
    p_right); signals not given take the model's default unit and weight 1. They are checked
    against the model by :class:`IdentifyConfig`.
    """

    variant: Literal["rmse", "nrmse", "noise"] = Field(
        "rmse", description="RMSE (paper), RMSE / std(measured), or RMSE / the noise level estimated from the logs"
    )
    units: dict[str, str] = Field(default_factory=dict)
    weights: dict[str, float] = Field(default_factory=dict)

    @field_validator("weights")
    @classmethod
    def _weights(cls, v: dict[str, float]) -> dict[str, float]:
        for k, w in v.items():
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"weight of {k} must be a finite number >= 0, got {w}")
        return v

    def resolved(self, desc: ModelDescriptor) -> FitnessConfig:
        """Units and weights completed with the model's defaults; ValueError for unknown signals/units."""
        outputs = tuple(desc.report_units)
        # filled in one loop below: values of either kind
        units: dict[str, Any] = desc.units()
        weights: dict[str, Any] = {k: 1.0 for k in outputs}
        for key, given, out in (("units", self.units, units), ("weights", self.weights, weights)):
            for k, v in given.items():
                if k not in outputs:
                    close = difflib.get_close_matches(k, outputs, n=1)
                    hint = f"did you mean {close[0]!r}? " if close else ""
                    raise ValueError(
                        f"fitness.{key}: unknown signal {k!r} of model {desc.name}; {hint}"
                        f"expected one of {', '.join(outputs)}"
                    )
                if key == "units" and v not in desc.report_units[k]:
                    raise ValueError(
                        f"fitness.units: unit {v!r} for {k}; expected one of {', '.join(desc.report_units[k])}"
                    )
                out[k] = v
        if not any(w > 0 for w in weights.values()):
            raise ValueError("fitness.weights: at least one weight must be positive")
        return FitnessConfig(variant=self.variant, units=units, weights=weights)


class MusclesConfig(Strict):
    """Which model muscle each logged pressure belongs to (right = the other one)."""

    left: Literal["a", "b"] = Field("a", description="muscle of p_left ('a' lengthens with theta1)")

    @property
    def right(self) -> str:
        return "b" if self.left == "a" else "a"


def _default_format() -> LogFormat:
    """The arm's built-in column mapping."""
    return LogFormat.model_validate(registry.get("pam-arm").default_format)


def _check_param_names(v: dict, spec: ParamSpec = ARM_PARAMS, model: str = "pam-arm") -> dict:
    for name in v:
        if name not in spec.names:
            close = difflib.get_close_matches(name, spec.names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ValueError(f"parameters: unknown parameter {name!r}; {hint}known ({model}): {', '.join(spec.names)}")
    return v


class ModelSection(Strict):
    """What every config that names a model shares: its ``model`` and ``constants`` fields
    (declared by each config), the constants validated with the model's schema, and the
    model's :class:`~pamid.models.registry.ModelDescriptor`."""

    _desc: ModelDescriptor | None = PrivateAttr(None)
    if TYPE_CHECKING:  # the fields each config declares
        model: ModelRef
        constants: Any
        source: Path | None

    @model_validator(mode="before")
    @classmethod
    def _constants(cls, data, info):
        return _constants_for(data, info)

    _model_name = field_validator("model", mode="before", check_fields=False)(
        classmethod(lambda cls, v: _check_model_name(v))
    )

    @property
    def descriptor(self) -> ModelDescriptor:
        """The registry's description of the chosen model."""
        if self._desc is None:
            self._desc = descriptor_of(self.model, self.source.parent if self.source is not None else None)
        return self._desc

    def build_model(self) -> Model:
        """The model object with the config's constants (SI)."""
        return self.descriptor.default_model() if self.constants is None else self.constants.model()


class UncertaintyConfig(Strict):
    """The parameter uncertainty identify computes after the search (docs/uncertainty.md)."""

    enabled: bool = Field(True, description="covariance, intervals and undetermined directions after the search")
    _switch = field_validator("profiles", mode="before")(classmethod(lambda cls, v: yaml_switch(v)))
    profiles: Literal["auto", "on", "off"] = Field(
        "auto", description="profile likelihoods: 'auto' when they cost at most budget x the search's time"
    )
    budget: float = Field(0.2, ge=0, description="largest cost of the assessment, as a fraction of the search's time")
    grid: Int = Field(6, ge=2, le=40, description="profile points per parameter")


class IdentifyConfig(ModelSection):
    """A complete ``pamid identify`` experiment (see docs/config.md)."""

    seed: Int = Field(0, ge=0, description="seed of the numpy Generator (>= 0): same seed, same result")
    output_dir: OutputDir = Field(Path("runs/identify"), description="where results go (relative to the config)")
    model: ModelRef = Field(
        "pam-arm",
        description="the plant: a registered model's name (pam-arm, pam-joint, cascaded-tanks, or one "
        "an installed package provides) or {python: path/to/file.py:ClassName}",
    )
    constants: Any = Field(None, description="fixed constants of the model (schema depends on model)")
    format: LogFormat | None = Field(
        None, description="default column mapping of the logs (the arm has a default; other models need one)"
    )
    experiments: list[ExperimentConfig] = Field(min_length=1)
    validation: list[ExperimentConfig] = Field(
        default_factory=list, description="logs never fitted, scored beside the training logs"
    )
    parameters: dict[str, ParameterConfig] = Field(default_factory=dict)
    simulator: SimulatorConfig = SimulatorConfig()
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    ga: GAConfig = Field(
        default_factory=lambda: GAConfig.model_validate(DEFAULT_SEARCH),
        description="the search (absent: DEFAULT_SEARCH, islands for a fit from scratch; a section: the paper's GA "
        "with what it sets)",
    )
    compute: ComputeConfig | None = Field(None, description="a Dask cluster to run on (null: this process)")
    fitness: FitnessConfig = FitnessConfig()
    #: the ``ga`` section is the default search (the file had none), whatever overrides changed
    _default_ga: bool = PrivateAttr(False)
    muscles: MusclesConfig = MusclesConfig()
    source: Path | None = Field(None, exclude=True, description="the file the config came from (set by the loader)")

    @property
    def model_name(self) -> str:
        """The chosen model's name."""
        return self.descriptor.name

    @property
    def uses_default_search(self) -> bool:
        """The ``ga`` section is :data:`DEFAULT_SEARCH` (the config gave none), whatever
        overrides then changed."""
        return "ga" not in self.model_fields_set or self._default_ga

    def windows_refusal(self) -> tuple[str, str] | None:
        """Why ``ga.windows`` cannot apply to this config, with the fix, or None where it can
        (or is not set): the model's state must follow from its measured outputs
        (:attr:`~pamid.models.base.Model.window_starts`), and the first samples must not be
        estimated per log. The default search then leaves its windows out."""
        if self.ga.windows is None:
            return None
        if not getattr(self.build_model(), "window_starts", False):
            return (
                f"model {self.model_name}'s state at a window's start does not follow from its measured outputs",
                "remove ga.windows (a model whose state does sets window_starts = True)",
            )
        if self.simulator.initial_state == "estimate":
            return (
                "the logs' first samples are estimated (simulator.initial_state: estimate), a window's are not",
                "remove ga.windows, or set simulator.initial_state: measured",
            )
        return None

    @property
    def spec(self) -> ParamSpec:
        """The parameters of the model with the config's constants (names, user units,
        default bounds): a model's options may add parameters of their own."""
        return self.build_model().params

    @property
    def log_format(self) -> LogFormat:
        """The default column mapping (the model's built-in one when none is given)."""
        if self.format is not None:
            return self.format
        if self.descriptor.default_format is None:
            raise ConfigError(
                f"model {self.model_name} has no default column mapping",
                where="format",
                hint="give a format: section (docs/config.md)",
            )
        return LogFormat.model_validate(self.descriptor.default_format)

    def fitness_resolved(self) -> FitnessConfig:
        """The fitness settings completed with the model's default units and weights."""
        return self.fitness.resolved(self.descriptor)

    def forced(self) -> dict[str, float]:
        """Parameter values that the model's options fix (user units)."""
        return dict(self.descriptor.forced(self)) if self.descriptor.forced is not None else {}

    @model_validator(mode="after")
    def _bounds(self, info) -> IdentifyConfig:
        desc = descriptor_of(self.model, _base_of(info) or (self.source.parent if self.source else None))
        self._desc = desc
        if self.constants is None and desc.constants is not None:
            self.__dict__["constants"] = desc.constants()  # not an assignment: no re-validation
        spec = self.build_model().params  # a model's options may add parameters
        _check_param_names(self.parameters, spec, desc.name)
        self.fitness.resolved(desc)  # raises for unknown signals or units
        if "step_ms" not in self.simulator.model_fields_set and desc.default_step_ms is not None:
            # the model's own default step (a copy: the section's default instance is shared)
            step = check_step_ms(float(desc.default_step_ms))
            self.__dict__["simulator"] = self.simulator.model_copy(update={"step_ms": step})
        if self.format is None and desc.default_format is None and any(e.format is None for e in self.experiments):
            ins = ", ".join(desc.inputs)
            raise ValueError(
                f"format: model {desc.name} needs a column mapping of its signals: the inputs {ins} "
                f"and the measured outputs ({', '.join(desc.outputs)}); see docs/config.md"
            )
        own = [
            f"experiments[{i}].{key}"
            for i, e in enumerate(self.experiments)
            for key in ("configuration",)
            if key in e.model_fields_set and key not in desc.experiment_keys
        ]
        own += [key for key in ("muscles",) if key in self.model_fields_set and key not in desc.config_keys]
        if own:
            owners = [
                d.name
                for d in registry.builtin().values()
                if own[0].rsplit(".", 1)[-1] in d.experiment_keys + d.config_keys
            ]
            raise ValueError(
                f"{own[0]}: applies to model {' / '.join(owners) or 'none'} only, not {desc.name}; remove it"
            )
        if desc.check_config is not None:
            desc.check_config(self)
        for name, pc in self.parameters.items():
            p = spec[name]
            lo = p.lower if pc.lower is None else pc.lower
            hi = p.upper if pc.upper is None else pc.upper
            if lo > hi:
                raise ValueError(
                    f"parameters.{name}: lower bound {lo} is above upper bound {hi} (did you swap lower and upper?)"
                )
            for key in ("fixed", "initial"):
                val = getattr(pc, key)
                if val is not None and not lo <= val <= hi:
                    raise ValueError(f"parameters.{name}.{key}: value {val} lies outside its bounds [{lo}, {hi}]")
        for key, logs in (("experiment", self.experiments), ("validation log", self.validation)):
            names = [e.name or e.log.stem for e in logs]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{key} names must be unique, {dup[0]!r} appears twice (set 'name:')")
        return self

    def bounds(self):
        """``(lower, upper, fixed, initial)`` in the model's user units after applying the overrides."""
        spec = self.spec
        lower = spec.lower.copy()
        upper = spec.upper.copy()
        fixed: dict[str, float] = {}
        initial: dict[str, float] = {}
        for name, v in self.forced().items():
            i = spec.index(name)
            lower[i], upper[i] = min(lower[i], v), max(upper[i], v)
            fixed[name] = v
        for name, pc in self.parameters.items():
            i = spec.index(name)
            if pc.lower is not None:
                lower[i] = pc.lower
            if pc.upper is not None:
                upper[i] = pc.upper
            if pc.fixed is not None:
                fixed[name] = pc.fixed
            if pc.initial is not None:
                initial[name] = pc.initial
        return lower, upper, fixed, initial


class ReferenceConfig(Strict):
    """A waveform for synth (angle reference in deg, or valve command in [-1, 1])."""

    kind: Literal["multisine", "sine", "chirp", "steps"] = "multisine"
    amplitude: float = Field(18.0, ge=0, description="deg for a PID reference, valve units for a command")
    frequencies_hz: list[float] = Field(default_factory=lambda: [0.05, 0.11, 0.19, 0.31, 0.5, 0.8])
    f0_hz: float = Field(0.05, gt=0)
    f1_hz: float = Field(1.0, gt=0)
    hold_s: tuple[float, float] = (0.5, 2.0)
    offset: float = 0.0


class PIDConfig(Strict):
    """Synth's PID on the angle error in rad, output in valve units."""

    kp: float = Field(1.0, ge=0)
    ki: float = Field(0.5, ge=0)
    kd: float = Field(0.0, ge=0)
    tau_d_s: float = Field(0.02, gt=0)


class ExcitationConfig(Strict):
    """What drives the synthetic logs."""

    kind: Literal["pid", "multisine", "sine", "chirp", "steps"] = "pid"
    reference: ReferenceConfig = ReferenceConfig()
    pid: PIDConfig = PIDConfig()


class SensorsConfig(Strict):
    """Sensor models of synthetic logs."""

    encoder_counts_per_rev: Int | None = Field(8000, ge=1)
    pressure_noise_kPa: float = Field(0.5, ge=0)


class InputWaveConfig(Strict):
    """The waveform of one model input in a synth config (values in the unit of the input's
    column in ``format``)."""

    kind: Literal["multisine", "sine", "chirp", "steps"] = "steps"
    amplitude: float = Field(1.0, ge=0, description="peak deviation from the offset (the column's unit)")
    offset: float = Field(0.0, description="centre value (the column's unit)")
    frequencies_hz: list[float] = Field(default_factory=lambda: [0.05, 0.11, 0.19, 0.31, 0.5, 0.8])
    f0_hz: float = Field(0.05, gt=0)
    f1_hz: float = Field(1.0, gt=0)
    hold_s: tuple[float, float] = Field((0.5, 2.0), description="range of the hold time of each step (s)")
    minimum: float | None = Field(None, description="clip the waveform below this (the column's unit)")
    maximum: float | None = Field(None, description="clip the waveform above this (the column's unit)")


class SynthLogConfig(Strict):
    """One synthetic log to write."""

    name: str

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    path: Path
    configuration: Configuration = "short"
    inputs: dict[str, InputWaveConfig] | None = Field(
        None, description="this log's own waveforms (open loop), over the top-level inputs"
    )

    @field_validator("configuration", mode="before")
    @classmethod
    def _configuration(cls, v):
        return _parse_configuration(v)

    @property
    def theta2_rad(self) -> float:
        return ExperimentConfig(log=self.path, configuration=self.configuration).theta2_rad


class SynthConfig(ModelSection):
    """A ``pamid synth`` run: parameter set, excitation, sensors, output files.

    The arm is driven by ``excitation:`` (an open-loop valve command or a PID on the measured
    angle) with ``sensors:``; any model can instead be driven open loop by ``inputs:`` (one
    waveform per model input) with ``noise:`` on its outputs.
    """

    seed: Int = Field(0, ge=0)
    model: ModelRef = "pam-arm"
    constants: Any = None
    parameters: dict[str, float] | Path = Field(
        default_factory=dict,
        description="values in the model's units (default: its defaults), or a parameter "
        "file (a params.yaml), relative to the config's folder",
    )
    sample_time_ms: float = Field(10.0, gt=0)
    duration_s: float = Field(20.0, gt=0)
    step_ms: float = Field(SYNTH_STEP_MS, gt=0)

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    initial_pressure_kPa: tuple[float, float] = Field((300.0, 300.0), description="absolute, muscles a and b")
    excitation: ExcitationConfig = ExcitationConfig()
    sensors: SensorsConfig = SensorsConfig()
    inputs: dict[str, InputWaveConfig] | None = Field(None, description="open-loop waveform of each model input")
    initial: dict[str, float] = Field(default_factory=dict, description="initial value of outputs (column units)")
    noise: dict[str, float] = Field(default_factory=dict, description="sensor noise std of each output (column units)")
    format: LogFormat | None = None
    muscles: MusclesConfig = MusclesConfig()
    logs: list[SynthLogConfig] = Field(min_length=1)
    output_dir: OutputDir = Path(".")
    source: Path | None = Field(None, exclude=True)

    @property
    def open_loop(self) -> bool:
        """Whether the logs are driven by ``inputs:`` waveforms (any model) rather than the
        model's own generator (the arm's ``excitation:``)."""
        return self.inputs is not None or any(lg.inputs for lg in self.logs)

    def waves(self, log: SynthLogConfig) -> dict[str, InputWaveConfig]:
        """The waveform of each input for one log: its own, else the top-level ones."""
        return {**(self.inputs or {}), **(log.inputs or {})}

    @model_validator(mode="after")
    def _for_model(self, info) -> SynthConfig:
        check_samples(self.duration_s, self.sample_time_ms)
        desc = descriptor_of(self.model, _base_of(info) or (self.source.parent if self.source else None))
        self._desc = desc
        if self.constants is None and desc.constants is not None:
            self.__dict__["constants"] = desc.constants()
        if isinstance(self.parameters, dict):
            _check_param_names(self.parameters, self.build_model().params, desc.name)
        if self.format is None:
            if desc.default_format is None:
                raise ValueError(
                    f"format: model {desc.name} needs a column mapping of its inputs "
                    f"({', '.join(desc.inputs)}) and outputs ({', '.join(desc.outputs)})"
                )
            self.__dict__["format"] = LogFormat.model_validate(desc.default_format)
        if not self.open_loop:
            if desc.synth is None:
                raise ValueError(
                    f"inputs: model {desc.name} is driven open loop: give a waveform for each of its "
                    f"inputs ({', '.join(desc.inputs)})"
                )
        else:
            for i, lg in enumerate(self.logs):
                waves = self.waves(lg)
                unknown = [k for k in waves if k not in desc.inputs]
                if unknown:
                    raise ValueError(
                        f"inputs.{unknown[0]}: not an input of model {desc.name} (its inputs: {', '.join(desc.inputs)})"
                    )
                missing = [k for k in desc.inputs if k not in waves]
                if missing:
                    raise ValueError(
                        f"logs[{i}]: no waveform for input {missing[0]!r} of model {desc.name}; give "
                        f"inputs: {{{', '.join(desc.inputs)}}} (top level or per log)"
                    )
            for key, given in (("initial", self.initial), ("noise", self.noise)):
                bad = [k for k in given if k not in desc.outputs]
                if bad:
                    raise ValueError(
                        f"{key}.{bad[0]}: not an output of model {desc.name} (its outputs: {', '.join(desc.outputs)})"
                    )
            bad = [k for k, v in self.noise.items() if not (math.isfinite(v) and v >= 0)]
            if bad:
                raise ValueError(f"noise.{bad[0]}: must be a finite number >= 0")
        paths = [str(lg.path) for lg in self.logs]
        dup = sorted({x for x in paths if paths.count(x) > 1})
        if dup:
            raise ValueError(f"logs: two logs write the same file {dup[0]!r}; give each its own path")
        return self


# --------------------------------------------------------------------------- loading

from pamid.io.yamlfile import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, MAX_CONFIG_VALUES, BoundedLoader, read_yaml  # noqa: E402,F401 - re-exported


def _loc(loc: tuple) -> str:
    parts = []
    for x in loc:
        if isinstance(x, int):
            parts.append(f"[{x}]")
        elif x in ("function-after", "function-before", "function-plain", "lax-or-strict"):
            continue
        elif isinstance(x, str) and (
            x.startswith("literal[") or x in ("float", "int", "str", "bool", "tuple[float, float]", "list[float]")
        ):
            continue
        else:
            parts.append(("." if parts else "") + str(x))
    return "".join(parts)


def _validation_message(exc: ValidationError) -> tuple[str, str]:
    errs = exc.errors(include_url=False)
    # a union (configuration: 'short' | 'long' | number) reports one error per branch: show one
    first = errs[0]
    where = _loc(first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
        key = str(first["loc"][-1])
        msg = f"unknown key {shown(key)}"
    elif first["type"] == "missing":
        msg = "required key is missing"
    elif first["type"] in ("model_type", "model_attributes_type", "dict_type") and where:
        given = first.get("input")
        msg = (
            "is empty: give its keys, or remove the line for the defaults"
            if given is None
            else f"must be a mapping of keys (key: value lines indented below it), got {shown(given)}"
        )
    else:
        if "input" in first and first["type"] not in ("value_error",) and not isinstance(first["input"], dict):
            msg = f"{msg} (got {shown(first['input'])})"
    more = len({_loc(e["loc"]) for e in errs}) - 1
    if more > 0:
        msg += f" [and {more} more problem{'s' if more > 1 else ''}]"
    return where, msg


def _model_in(ann: Any):
    """The pydantic model class inside an annotation (``X``, ``X | None``, ``list[X]``, ``dict[str, X]``)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in getattr(ann, "__args__", ()):
        m = _model_in(a)
        if m is not None:
            return m
    return None


def _is_container(ann: Any) -> bool:
    origin = getattr(ann, "__origin__", None)
    if origin in (list, dict, tuple):
        return True
    return any(_is_container(a) for a in getattr(ann, "__args__", ()) if a is not type(None))


def _suggest_key(exc: ValidationError, schema: type[BaseModel]) -> str | None:
    first = exc.errors(include_url=False)[0]
    if first["type"] != "extra_forbidden":
        return None
    model: Any = schema
    loc = list(first["loc"])
    i = 0
    while i < len(loc) - 1:
        field = getattr(model, "model_fields", {}).get(loc[i])
        if field is None:
            return None
        model = _model_in(field.annotation)
        if model is None:
            return None
        if _is_container(field.annotation):  # skip the list index or dict key
            i += 1
        i += 1
    known = list(getattr(model, "model_fields", {}))
    close = difflib.get_close_matches(str(loc[-1]), known, n=1)
    allowed = ", ".join(k for k in known if k != "source")
    return (f"did you mean {close[0]!r}? " if close else "") + f"allowed: {allowed}"


def _absolute_model(data: dict, base: Path) -> dict:
    """``model: {python: FILE:Class}`` with FILE made absolute against the config's folder, before
    validation, so that the config validates the same wherever it is used from (a copy, an
    assignment that re-validates it, another working directory)."""
    ref = data.get("model")
    if isinstance(ref, dict) and isinstance(ref.get("python"), str) and ":" in ref["python"]:
        path, _, attr = ref["python"].rpartition(":")
        return {**data, "model": {**ref, "python": f"{_resolve(base, Path(path))}:{attr}"}}
    return data


def _validate(schema: type[BaseModel], data: dict, path: Path):
    data = _absolute_model(data, Path(path).resolve().parent)
    try:
        cfg = schema.model_validate(data, context={"base": Path(path).resolve().parent})
    except ValidationError as exc:
        where, msg = _validation_message(exc)
        raise ConfigError(
            msg, where=f"{path}: {where}" if where else str(path), hint=_suggest_key(exc, schema)
        ) from None
    return cfg


def _expand(p: Path) -> Path:
    """``p`` with a leading ``~`` or ``~user`` made the home folder, as a shell does."""
    if not str(p).startswith("~"):
        return p
    try:
        return p.expanduser()
    except RuntimeError:
        raise ConfigError(
            f"cannot expand {shown(str(p))}: no such user or no home folder",
            where=str(p),
            hint="give the path without ~",
        ) from None


def _resolve(base: Path, p: Path) -> Path:
    """A config's path: ``~`` expanded, then relative paths against the config's folder."""
    p = _expand(p)
    return p if p.is_absolute() else (base / p).resolve()


#: each config kind: the top-level key it cannot do without, and the commands that read it
CONFIG_KINDS = {
    "identify": ("experiments", "pamid identify, simulate or assess"),
    "control": ("scenarios", "pamid control or tune-controller"),
    "synth": ("logs", "pamid synth"),
}


def check_kind(data: Any, kind: str, path: str | Path) -> None:
    """Refuse, in one line that names the right command, a config of another kind: one without
    ``kind``'s own top-level key that has another kind's (a control config given to identify).

    Raises
    ------
    ConfigError
        When ``data`` is a config of another kind; nothing otherwise (validation reports the rest).
    """
    key, commands = CONFIG_KINDS[kind]
    if not isinstance(data, dict) or key in data:
        return
    for other, (other_key, other_commands) in CONFIG_KINDS.items():
        if other != kind and other_key in data:
            raise ConfigError(
                f"a config for {other_commands} (it has `{other_key}:` and no `{key}:`), not for {commands}",
                where=str(path),
                hint="docs/config.md shows the config of each command",
            )


def load_identify_config(path: str | Path, overrides: dict | None = None) -> IdentifyConfig:
    """Read and validate an identify config; relative paths resolve against its folder.

    ``overrides`` is a nested mapping merged over the file's content before validation
    (the CLI's ``--seed``, ``--population`` ...).
    """
    p = Path(path)
    raw = read_yaml(p)
    check_kind(raw, "identify", p)
    default = isinstance(raw, dict) and "ga" not in raw
    if default:  # the default search, which overrides then change
        raw = {**raw, "ga": default_search((overrides or {}).get("ga"))}
    data = _merge(raw, overrides or {})
    cfg = _validate(IdentifyConfig, data, p)
    cfg._default_ga = default
    base = p.resolve().parent
    for e in (*cfg.experiments, *cfg.validation):
        e.log = _resolve(base, e.log)
    cfg.output_dir = _resolve(base, cfg.output_dir)
    cfg.source = p.resolve()
    _log.info(
        "config %s: identify, model %s, %d experiment(s), %d validation log(s), output_dir %s",
        cfg.source,
        cfg.model_name,
        len(cfg.experiments),
        len(cfg.validation),
        cfg.output_dir,
    )
    return cfg


def load_synth_config(path: str | Path, overrides: dict | None = None) -> SynthConfig:
    """Read and validate a synth config; relative paths resolve against its folder."""
    p = Path(path)
    raw = read_yaml(p)
    check_kind(raw, "synth", p)
    data = _merge(raw, overrides or {})
    cfg = _validate(SynthConfig, data, p)
    base = p.resolve().parent
    cfg.output_dir = _resolve(base, cfg.output_dir)
    for lg in cfg.logs:
        lg.path = _expand(lg.path)  # relative paths are relative to the output folder
    if isinstance(cfg.parameters, Path):
        cfg.parameters = _resolve(base, cfg.parameters)
    cfg.source = p.resolve()
    _log.info("config %s: synth, %d log(s), output_dir %s", cfg.source, len(cfg.logs), cfg.output_dir)
    return cfg


def load_config(path: str | Path, overrides: dict | None = None) -> IdentifyConfig:
    """Alias of :func:`load_identify_config` (the main config kind)."""
    return load_identify_config(path, overrides)


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base`` recursively; None values in ``over`` mean "not given"."""
    out = dict(base)
    for k, v in over.items():
        if v is None:
            continue
        if isinstance(v, dict):
            if k in out and not isinstance(out[k], dict):
                continue  # the file's value is not a mapping (`ga: 5`, an empty `ga:`): validation refuses it
            out[k] = _merge(out.get(k, {}), v)
            if not out[k] and k not in base:
                del out[k]
        else:
            out[k] = v
    return out

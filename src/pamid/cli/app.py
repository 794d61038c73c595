"""The ``pamid`` commands (typer): each parses its options, calls one function of
:mod:`pamid.api` and prints through :mod:`pamid.cli.console`, inside
:func:`pamid.cli.errors._friendly_errors` (one line and exit code 1 for any error)."""

from __future__ import annotations

import contextlib
import inspect
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from pamid.cli.console import (
    _compile_notice,
    _control_doc,
    _emit,
    _ga_progress,
    _no_valid_candidate,
    _print_control,
    _print_examples,
    _print_summary,
    _quiet_streams,
    _result_doc,
    _set_files,
    _status,
    _usage_line,
    _warn_envelope,
    _warn_steps,
    _warn_unstable,
    err,
    out,
)
from pamid.cli.errors import _friendly_errors, _logging, _whole
from pamid.errors import OutputError, PamidError

app = typer.Typer(
    name="pamid",
    help="Identify the physics of a PAM-actuated robot arm from logged traces, and tune its "
    "controllers. Every command is driven by a YAML config; see docs/config.md.",
    add_completion=True,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # click's own help layout: a flag (--quiet, --force, --help) is listed without a type, an
    # option with a value with its metavar (typer's rich layout prints <bool> for flags)
    rich_markup_mode=None,
)


ConfigArg = typer.Argument(..., help="YAML experiment config (see docs/config.md).", show_default=False)


OutOpt = typer.Option(None, "--out", "-o", help="Output directory (default: the config's output_dir).")


ForceOpt = typer.Option(
    False,
    "--force",
    "-f",
    help="Replace pamid's earlier results in a non-empty output directory (files pamid did not write are left "
    "alone, and a run that would replace one is refused).",
)


DefaultsOpt = typer.Option(
    False,
    "--defaults",
    help="The --params file may leave parameters out: they take the model's defaults (without it, a missing "
    "parameter is an error).",
)


# whole numbers are read as text and converted in the command, so that a bad value is one error line
SeedOpt = typer.Option(
    None, "--seed", metavar="INTEGER", show_default=False, help="Override the config's seed (same seed, same result)."
)


PopulationOpt = typer.Option(
    None, "--population", metavar="INTEGER", show_default=False, help="Override ga.population."
)


GenerationsOpt = typer.Option(
    None, "--generations", metavar="INTEGER", show_default=False, help="Override ga.generations."
)


SchedulerOpt = typer.Option(
    None,
    "--scheduler",
    metavar="ADDRESS",
    show_default=False,
    help="Run the search on the Dask cluster of this scheduler (tcp://HOST:8786); "
    "replaces the config's compute section. Same result as in this process.",
)


WorkersOpt = typer.Option(
    None,
    "--workers",
    metavar="INTEGER",
    show_default=False,
    help="Run the search on a local Dask cluster of this many worker processes; replaces "
    "the config's compute section. Same result as in this process.",
)


ResumeOpt = typer.Option(
    None,
    "--resume",
    help="Continue an interrupted run from the checkpoint in its output "
    "directory DIR (same config); results go to DIR.",
)


QuietOpt = typer.Option(False, "--quiet", "-q", help="No progress display; print only the result line.")


JsonOpt = typer.Option(
    False,
    "--json",
    help="Print the result as one JSON object on stdout and nothing else (no "
    "progress, no tables); warnings stay on stderr; an error is also "
    '{"error": ...} on stdout.',
)


VerboseOpt = typer.Option(
    0,
    "--verbose",
    "-v",
    count=True,
    show_default=False,
    metavar="",
    help="Log what pamid does on stderr: -v for INFO, -vv for DEBUG.",
)


def _version(value: bool) -> None:
    if value:
        from pamid._version import __version__

        out.print(f"pamid {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(
    ctx: typer.Context,
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print pamid's version and exit."
    ),
    verbose: int = VerboseOpt,
) -> None:
    """Identify the physics of a PAM-actuated robot arm from logged traces, and tune its
    controllers. Every command is driven by a YAML config; see docs/config.md and
    docs/controllers.md."""
    if verbose:  # logging for the whole invocation, the command included
        ctx.with_resource(_logging(verbose))


def _read_first(config: Path) -> None:
    """Read the config's YAML with the bounded reader alone (it imports only yaml), so that a
    hostile or broken file is one line before the simulator and pandas are loaded."""
    from pamid.io.yamlfile import read_yaml

    read_yaml(config)


def _with_compute(cfg, scheduler: str | None, workers: str | None):
    """The config with its ``compute`` section's cluster replaced by ``--scheduler`` /
    ``--workers``; the section's other settings (timeouts, ``tls``, ``threads_per_worker``)
    are kept. The address is checked here, before a log is read."""
    if scheduler is None and workers is None:
        return cfg
    from pydantic import ValidationError

    from pamid.config import ComputeConfig

    if scheduler is not None and workers is not None:
        raise PamidError(
            "give --scheduler or --workers, not both",
            where="--scheduler",
            hint="--scheduler uses a running cluster, --workers starts a local one",
        )
    n = _whole(workers, "--workers")
    kept = cfg.compute.model_dump(exclude={"scheduler", "workers"}) if cfg.compute is not None else {}
    if scheduler is None:
        kept.pop("tls", None)  # certificates are for a tls:// scheduler, not a local cluster
    try:
        compute = ComputeConfig(**kept, scheduler=scheduler, workers=n)
    except ValidationError as exc:
        raise PamidError(
            exc.errors()[0]["msg"].removeprefix("Value error, "),
            where="--scheduler" if scheduler is not None else "--workers",
        ) from None
    return cfg.model_copy(update={"compute": compute})


def _searching(
    config: Path = ConfigArg,
    out_dir: Path | None = OutOpt,
    seed: str | None = SeedOpt,
    population: str | None = PopulationOpt,
    generations: str | None = GenerationsOpt,
    quiet: bool = QuietOpt,
    force: bool = ForceOpt,
    resume: Path | None = ResumeOpt,
    scheduler: str | None = SchedulerOpt,
    workers: str | None = WorkersOpt,
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """The options of a command that runs a search (identify, tune-controller)."""


def _search_command(name: str):
    """Register ``run(opts)`` as the command ``name`` with the options of :func:`_searching`
    (one option set for every command that runs a search); the command's help is ``run``'s
    docstring."""

    def register(run):
        def command(**kw) -> None:
            run(SearchOptions(**kw))

        command.__signature__ = inspect.signature(_searching, eval_str=True)  # type: ignore[attr-defined]  # typer reads it
        command.__doc__, command.__name__ = run.__doc__, run.__name__
        app.command(name)(command)
        return run

    return register


@contextlib.contextmanager
def _search_folder(command: str, o: SearchOptions, cfg):
    """The run folder of a search, checked before it (:func:`pamid.io.runs.run_folder`)."""
    from pamid.io.runs import config_inputs, planned_outputs, run_folder

    with run_folder(
        o.out_dir,
        cfg.output_dir,
        command=command,
        force=o.force,
        resume=o.resume,
        inputs=config_inputs(cfg),
        outputs=planned_outputs(command, cfg),
        fresh_state=True,
    ) as run:
        yield run


@dataclass(frozen=True)
class SearchOptions:
    """What the command line gave a command that runs a search."""

    config: Path
    out_dir: Path | None
    seed: str | None
    population: str | None
    generations: str | None
    quiet: bool
    force: bool
    resume: Path | None
    scheduler: str | None
    workers: str | None
    json_output: bool
    verbose: int

    def overrides(self) -> dict:
        """``--seed``, ``--population`` and ``--generations`` as config overrides."""
        return {
            "seed": _whole(self.seed, "--seed"),
            "ga": {
                "population": _whole(self.population, "--population"),
                "generations": _whole(self.generations, "--generations"),
            },
        }


@_search_command("identify")
def identify(o: SearchOptions) -> None:
    """Identify the model's parameters (the arm's, or the config's model) from its logs with the GA.

    Writes params.yaml, metrics.json, history.parquet, traces.parquet, fit_<log>.png,
    convergence.png and summary.md to the output directory.
    """
    quiet = o.quiet or o.json_output
    with _friendly_errors(json_output=o.json_output, verbose=o.verbose):
        _read_first(o.config)
        from pamid import api
        from pamid.config import load_identify_config
        from pamid.io.report import write_identification

        cfg = _with_compute(load_identify_config(o.config, o.overrides()), o.scheduler, o.workers)
        best = "best" if cfg.ga.objective == "fitness" else "best over noise"  # ga.objective: its units

        def describe(p):
            return f"{best} {p.best_fitness:.5g}, RMSE " + ", ".join(f"{k} {v:.4g}" for k, v in p.rmse.items())

        with _search_folder("identify", o, cfg) as run:
            with _ga_progress(cfg.ga.generations, quiet, describe, cfg.ga.max_time_s) as progress:
                result = api.identify(
                    cfg, progress=progress, checkpoint_dir=run.checkpoint, resume=run.checkpoint if o.resume else None
                )
            if not (result.fitness > 0 and math.isfinite(result.fitness)):
                raise _no_valid_candidate(result, str(o.config), "0")
            path = write_identification(result, run.path, force=True, config=cfg, inputs=run.inputs)
        if o.json_output:
            _emit(_result_doc("identify", result, path))
        else:
            if not quiet:
                _print_summary(result, f"identified in {result.elapsed_s:.1f} s ({result.message})")
            out.print(f"fitness {result.fitness:.6g}; results in {escape(str(path))}", highlight=False, soft_wrap=True)
        if not result.success:
            err.print(f"[yellow]warning:[/] the search did not succeed: {escape(result.message)}", soft_wrap=True)
        sc = result.step_check
        _warn_steps(sc)
        _warn_steps((result.validation or {}).get("step_check"))
        if sc and sc.get("relative_change", 0.0) > 0.01:
            err.print(
                f"[yellow]warning:[/] the fitness changes by {100 * sc['relative_change']:.3g} % with half the "
                f"RK4 step ({sc['fitness']:.6g} -> {sc['fitness_half_step']:.6g}): the identified parameters "
                f"make the model stiff for the chosen RK4 step ({sc['step_ms']:g} ms, the longest of the logs); "
                "lower simulator.tolerance or simulator.step_ms (or narrow the bounds) "
                "and rerun",
                highlight=False,
                soft_wrap=True,
            )


@app.command()
def simulate(
    config: Path = ConfigArg,
    params: Path | None = typer.Option(
        None,
        "--params",
        "-p",
        help="Parameter file (params.yaml from identify, or name: value); "
        "default: the model's defaults (the arm: Table 4).",
    ),
    defaults: bool = DefaultsOpt,
    log: list[Path] | None = typer.Option(
        None,
        "--log",
        "-l",
        help="Replay this log (read with the config's column mapping) instead "
        "of the config's experiments; repeat for several logs; for pam-joint "
        "and cascaded-tanks it may hold only the inputs (the arm needs its "
        "pressures).",
    ),
    out_dir: Path | None = typer.Option(
        None, "--out", "-o", help="Output directory (default: the config's output_dir + '-simulate')."
    ),
    force: bool = ForceOpt,
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only the result line (no tables)."),
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """Replay logs with a parameter set through the fitness's code path.

    Writes params.yaml, metrics.json, traces.parquet, simulated.csv (time and the simulated
    outputs in the log's columns and units), fit_<log>.png and summary.md. The default
    output directory is the command's own: a new run replaces the set a previous
    simulate wrote there.
    """
    with _friendly_errors(json_output=json_output, verbose=verbose):
        _read_first(config)
        from pamid import api
        from pamid.config import load_identify_config
        from pamid.io.report import write_simulation
        from pamid.io.runs import config_inputs, planned_outputs, run_folder

        cfg = load_identify_config(config)
        default = cfg.output_dir.with_name(cfg.output_dir.name + "-simulate")
        for one in log or []:
            if not one.exists():
                raise PamidError("log file not found", where=str(one), hint="check the --log path")
        inputs = config_inputs(cfg, params, *(log or []))
        with run_folder(
            out_dir,
            default,
            command="simulate",
            force=force,
            inputs=inputs,
            outputs=planned_outputs("simulate", cfg, log or []),
            replace_own=out_dir is None,
        ) as run:
            with _compile_notice(quiet or json_output):
                result = api.simulate(cfg, params, log=log or None, defaults=defaults)
            path = write_simulation(result, run.path, force=True, config=cfg, inputs=run.inputs)
        if json_output:
            _emit(_result_doc("simulate", result, path))
        else:
            if not quiet:
                _print_summary(result, "simulation")
            fit = (
                "n/a (no measured outputs in the log)" if result.fitness != result.fitness else f"{result.fitness:.6g}"
            )
            out.print(f"fitness {fit}; results in {escape(str(path))}", highlight=False, soft_wrap=True)
        _warn_envelope(result.excursions)
        _warn_steps(result.step_check)
        bad = {n: m["status"] for n, m in result.metrics["logs"].items() if m["status"] != "ok"}
        if bad:
            err.print(
                "[yellow]warning:[/] "
                + escape(", ".join(f"log {n}: the parameter set is {st}" for n, st in bad.items()))
                + " (it scores the worst fitness; check the parameter values)",
                highlight=False,
                soft_wrap=True,
            )


@app.command()
def assess(
    config: Path = ConfigArg,
    params: Path = typer.Option(..., "--params", "-p", help="Parameter file (params.yaml from identify)."),
    defaults: bool = DefaultsOpt,
    out_dir: Path | None = typer.Option(
        None, "--out", "-o", help="Output directory (default: the config's output_dir + '-assess')."
    ),
    no_profiles: bool = typer.Option(False, "--no-profiles", help="Only the covariance (no profile likelihoods)."),
    force: bool = ForceOpt,
    quiet: bool = QuietOpt,
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """How well the config's logs determine a parameter set: standard deviations, 95 % intervals
    (covariance and profile likelihood), correlations, undetermined directions, residual tests.

    Writes uncertainty.json, metrics.json (residual tests, validation), correlation.png,
    profiles.png and summary.md.
    """
    with _friendly_errors(json_output=json_output, verbose=verbose):
        _read_first(config)
        from pamid import api
        from pamid.config import load_identify_config
        from pamid.io.report import write_assessment
        from pamid.io.runs import config_inputs, run_folder

        cfg = load_identify_config(config)
        default = cfg.output_dir.with_name(cfg.output_dir.name + "-assess")
        if not params.exists():
            raise PamidError("parameter file not found", where=str(params), hint="check the --params path")
        inputs = config_inputs(cfg, params)
        with run_folder(
            out_dir, default, command="assess", force=force, inputs=inputs, replace_own=out_dir is None
        ) as run:
            with _status("assessing (Jacobian" + (")" if no_profiles else ", profiles)"), quiet or json_output):
                a, extra = api.assess(cfg, params, profiles=not no_profiles, defaults=defaults)
            path = write_assessment(a, extra, run.path, cfg, force=True, inputs=run.inputs)
        _warn_steps(extra.get("step_check"))
        if json_output:
            _emit(
                {
                    "command": "assess",
                    "fitness": extra.get("fitness"),
                    "step_check": extra.get("step_check"),
                    **a.document(),
                    "notes": a.notes(),
                    "residual_tests": extra.get("residual_tests"),
                    "evaluations": a.evaluations,
                    "elapsed_s": a.elapsed_s,
                    "results": str(path),
                    "files": _set_files(path),
                }
            )
            return
        if quiet:
            out.print(f"results in {escape(str(path))}", highlight=False, soft_wrap=True)
            return
        t = Table(title=f"assessment ({a.evaluations} candidates, {a.elapsed_s:.1f} s)", show_edge=False)
        for col in ("parameter", "value", "std", "95 % interval", "profile 95 %", "determined"):
            t.add_column(col, justify="left" if col == "parameter" else "right")
        doc = a.document()["parameters"]
        for i, n in enumerate(a.names):
            d = doc[n]
            pci = "-" if d["profile_ci95"] is None else f"[{d['profile_ci95'][0]:.5g}, {d['profile_ci95'][1]:.5g}]"
            t.add_row(
                escape(n),
                f"{d['value']:.6g}",
                "inf" if d["std"] is None else f"{d['std']:.3g}",
                f"[{d['ci95'][0]:.5g}, {d['ci95'][1]:.5g}]",
                pci,
                a.status(i),
            )
        out.print(t)
        for note in a.notes():
            out.print(f"- {escape(note)}", highlight=False)
        out.print(f"results in {escape(str(path))}", highlight=False, soft_wrap=True)


@app.command()
def synth(
    config: Path = ConfigArg,
    out_dir: Path | None = OutOpt,
    seed: str | None = SeedOpt,
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite existing log files."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display; print only the files written."),
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """Make synthetic logs from a parameter set and an excitation (see configs/synth-sample.yaml).

    Every log file is checked (exists, --force) before anything is simulated.
    """
    quiet = quiet or json_output
    with _friendly_errors(json_output=json_output, verbose=verbose):
        _read_first(config)
        from pamid import api
        from pamid.config import load_synth_config

        cfg = load_synth_config(config, {"seed": _whole(seed, "--seed")})
        folder = Path(out_dir) if out_dir is not None else cfg.output_dir
        if folder.exists() and not folder.is_dir():
            raise OutputError(
                "output path exists and is not a directory", where=str(folder), hint="give --out a folder for the logs"
            )
        from pamid.io.writers import lock_folder

        with lock_folder(folder, "pamid synth"):
            with _status(f"simulating {len(cfg.logs)} log(s)", quiet):
                paths = api.synth(cfg, out_dir=out_dir, force=force)
        if json_output:
            _emit({"command": "synth", "seed": cfg.seed, "results": str(folder), "files": [str(p) for p in paths]})
            return
        for p in paths:
            out.print(f"wrote {escape(str(p))}", highlight=False)


@app.command()
def control(
    config: Path = ConfigArg,
    gains: Path | None = typer.Option(
        None,
        "--gains",
        "-g",
        help="Gains file (gains.yaml from tune-controller, or name: value); default: the config's controller.gains.",
    ),
    out_dir: Path | None = OutOpt,
    force: bool = ForceOpt,
    quiet: bool = QuietOpt,
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """Run one controller in closed loop on the config's scenarios (the arm, or the config's model).

    Prints per scenario the tracked state's RMSE and max error (deg for an angle), the saturated samples,
    and what the plant adds (the arm: theta2 for two-axis runs, the contour error (mm) for
    circles); writes gains.yaml, metrics.json, traces.parquet, control_<scenario>.png and
    summary.md.
    """
    with _friendly_errors(json_output=json_output, verbose=verbose):
        _read_first(config)
        from pamid import api
        from pamid.config.control import load_control_config
        from pamid.io.report import write_control
        from pamid.io.runs import config_inputs, planned_outputs, run_folder

        cfg = load_control_config(config)
        inputs = config_inputs(cfg, gains if isinstance(gains, Path) else None)
        with run_folder(
            out_dir,
            cfg.output_dir,
            command="control",
            force=force,
            inputs=inputs,
            outputs=planned_outputs("control", cfg),
        ) as run:
            with _status(f"simulating {len(cfg.scenarios)} scenario(s)", quiet or json_output):
                result = api.control(cfg, gains)
            path = write_control(result, run.path, force=True, inputs=run.inputs, plots=cfg.plots)
        _report_control("control", result, path, json_output, quiet)


def _report_control(command: str, result, path: Path, json_output: bool, quiet: bool) -> None:
    """What control and tune-controller print: the ``--json`` object, or the table (unless
    quiet) and the result line; then the envelope and stability warnings."""
    if json_output:
        _emit(_control_doc(command, result, path))
    else:
        if not quiet:
            _print_control(result)
        out.print(
            f"fitness (weighted {result.tracked} RMSE) {result.cost:.6g} {result.unit}; results in {escape(str(path))}",
            highlight=False,
            soft_wrap=True,
        )
    _warn_envelope(result.excursions)
    _warn_unstable(result)


@_search_command("tune-controller")
def tune_controller(o: SearchOptions) -> None:
    """Tune the config's controller gains with the GA in closed-loop simulation.

    The fitness is the weighted sum of the scenarios' RMSEs of the tracked state (its report
    unit: deg for an angle; lower is better).
    Writes gains.yaml, metrics.json, history.parquet, traces.parquet, plots and summary.md.
    """
    quiet = o.quiet or o.json_output
    with _friendly_errors(json_output=o.json_output, verbose=o.verbose):
        _read_first(o.config)
        from pamid import api
        from pamid.config.control import load_control_config
        from pamid.io.report import write_control

        cfg = _with_compute(load_control_config(o.config, o.overrides()), o.scheduler, o.workers)
        with _search_folder("tune-controller", o, cfg) as run:
            with _ga_progress(
                cfg.ga.generations,
                quiet,
                lambda p, u=cfg.adapter.tracked_unit: f"best {p.best_fitness:.5g} {u}",
                cfg.ga.max_time_s,
            ) as progress:
                result = api.tune_controller(
                    cfg, progress=progress, checkpoint_dir=run.checkpoint, resume=run.checkpoint if o.resume else None
                )
            if not math.isfinite(result.cost):
                raise _no_valid_candidate(result, str(o.config), "an unstable or invalid closed loop")
            path = write_control(
                result, run.path, force=True, title="pamid tune-controller", inputs=run.inputs, plots=cfg.plots
            )
        _report_control("tune-controller", result, path, o.json_output, quiet)


@app.command()
def example(
    name: str | None = typer.Argument(None, metavar="NAME", show_default=False, help="The example (see --list)."),
    folder: Path | None = typer.Argument(
        None, metavar="[DIR]", show_default=False, help="A new or empty folder to write (default: NAME)."
    ),
    list_: bool = typer.Option(False, "--list", help="List the examples and exit."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only the command that runs it."),
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """Write a shipped example into a folder, ready to run: its config, the logs it reads and a
    README.md (e.g. `pamid example quickstart q && pamid identify q/quickstart.yaml`)."""
    with _friendly_errors(json_output=json_output, verbose=verbose):
        if list_ or name is None:
            if json_output:
                from pamid.examples import EXAMPLES, names

                _emit(
                    {
                        "command": "example",
                        "examples": [
                            {"name": n, "command": EXAMPLES[n].command, "summary": EXAMPLES[n].summary} for n in names()
                        ],
                    }
                )
            else:
                _print_examples()
            return
        from pamid import examples

        target = folder if folder is not None else Path(name)
        written = examples.write(name, target)
        e = examples.EXAMPLES[name]
        if json_output:
            _emit(
                {
                    "command": "example",
                    "name": name,
                    "results": str(target),
                    "files": [str(p) for p in written],
                    "config": str(written[0]),
                    "run": ["pamid", e.command, str(written[0])],
                }
            )
            return
        for p in [] if quiet else written:
            out.print(f"wrote {escape(str(p))}", highlight=False)
        out.print(f"run it: pamid {e.command} {escape(str(written[0]))}", highlight=False)


@app.command()
def reproduce(
    quick: bool = typer.Option(
        False, "--quick", help="Small GA budgets (about 15 s once compiled; the CI smoke test)."
    ),
    out_dir: Path = typer.Option(Path("reproduce"), "--out", "-o", help="Output directory."),
    force: bool = ForceOpt,
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only the report's path."),
    json_output: bool = JsonOpt,
    verbose: int = VerboseOpt,
) -> None:
    """Run the paper's experiments in simulation and write a report beside its tables.

    Writes report.md, report.html (self-contained), metrics.json (every number) and PNG
    figures; prints each trend of the paper and whether it holds on the nominal and the
    realistic plant.
    """
    with _friendly_errors(json_output=json_output, verbose=verbose):
        from pamid.reproduce import reproduce as run
        from pamid.reproduce.report import trends

        path = run(
            quick=quick,
            out_dir=out_dir,
            force=force,
            log=(lambda s: None) if quiet else (lambda s: err.print(s, highlight=False, markup=False, soft_wrap=True)),
        )
        m = json.loads((path / "metrics.json").read_text())
        if json_output:
            _emit(
                {
                    "command": "reproduce",
                    "quick": m["quick"],
                    "elapsed_s": m["elapsed_s"],
                    "results": str(path),
                    "report": str(path / "report.md"),
                    "files": sorted(p.name for p in path.iterdir() if p.is_file() and not p.name.startswith(".")),
                    "trends": m["trends"],
                    "values": m["values"],
                }
            )
            return
        for claim, _paper, nominal, _w1, realistic, _w2 in [] if quiet else trends(m):
            out.print(f"nominal: {nominal:>13}, realistic: {realistic:>13}  {claim}", highlight=False)
        out.print(
            f"report in {escape(str(path / 'report.md'))} ({m['elapsed_s']:.0f} s)", highlight=False, soft_wrap=True
        )


def main() -> None:  # pragma: no cover - console script entry
    """The ``pamid`` command. typer's usage errors are one ``error:`` line and exit code 2
    (typer would draw a box of several lines), like the commands' own errors."""
    from pamid.environment import prepare

    prepare()
    try:
        code = app(standalone_mode=False)
    except typer.Abort:  # end of input at a prompt
        err.print("[bold red]interrupted[/]", highlight=False, soft_wrap=True)
        code = 130
    except typer.TyperException as exc:  # typer's click exceptions: usage errors and bad values
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:  # `pamid` alone: its help
            out.print(ctx.get_help(), highlight=False, markup=False)
            code = 0
        else:
            err.print(escape(_usage_line(exc)), highlight=False, soft_wrap=True)
            code = getattr(exc, "exit_code", 2)
    except BrokenPipeError:  # --help or --version into a pipe whose reader has gone
        _quiet_streams()
        code = 1
    except OSError as exc:  # stdout or stderr cannot be written (a full disk): say it where it can be seen
        import os

        with contextlib.suppress(OSError):
            os.write(2, f"error: cannot write the output: {exc.strerror or exc}\n".encode(errors="replace"))
        _quiet_streams()
        code = 1
    sys.exit(code if isinstance(code, int) else 0)

"""The ``pamid`` command line: a thin typer layer over :mod:`pamid.api`.

Each command parses its options, calls one library function and prints. Any
:class:`~pamid.errors.PamidError` becomes one line on stderr and exit code 1.
"""

from __future__ import annotations

import math
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from pamid.errors import ConfigError, Interrupted, PamidError, shown

app = typer.Typer(
    name="pamid",
    help="Identify the physics of a PAM-actuated robot arm from logged traces, and tune its "
         "controllers. Every command is driven by a YAML config; see docs/config.md.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)

out = Console()
err = Console(stderr=True)

ConfigArg = typer.Argument(..., help="YAML experiment config (see docs/config.md).", show_default=False)
OutOpt = typer.Option(None, "--out", "-o", help="Output directory (default: the config's output_dir).")
ForceOpt = typer.Option(False, "--force", "-f", help="Write into an existing, non-empty output directory.")
# whole numbers are read as text and converted in the command, so that a bad value is one error line
SeedOpt = typer.Option(None, "--seed", metavar="INTEGER", show_default=False,
                       help="Override the config's seed (same seed, same result).")
PopulationOpt = typer.Option(None, "--population", metavar="INTEGER", show_default=False,
                             help="Override ga.population.")
GenerationsOpt = typer.Option(None, "--generations", metavar="INTEGER", show_default=False,
                              help="Override ga.generations.")
ResumeOpt = typer.Option(None, "--resume", help="Continue an interrupted run from the checkpoint in its output "
                                                "directory DIR (same config); results go to DIR.")
QuietOpt = typer.Option(False, "--quiet", "-q", help="No progress display; print only the result line.")


def _whole(value: Optional[str], option: str) -> Optional[int]:
    """An option's whole number: digits, or a whole number in scientific notation (1e6); else
    one error line. The config's validation then checks its range."""
    if value is None:
        return None
    text = value.strip()
    try:
        return int(text)
    except ValueError:
        pass
    try:
        number = float(text)
    except ValueError:
        number = math.nan
    if math.isfinite(number) and number.is_integer():
        return int(number)
    raise ConfigError(f"{shown(value)} is not a whole number", where=option, hint=f"e.g. {option} 500")


def _version(value: bool) -> None:
    if value:
        from pamid import __version__

        out.print(f"pamid {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print pamid's version and exit.")) -> None:
    """Identify the physics of a PAM-actuated robot arm from logged traces, and tune its
    controllers. Every command is driven by a YAML config; see docs/config.md and
    docs/controllers.md."""


@contextmanager
def _friendly_errors():
    try:
        yield
    except Interrupted as exc:
        err.print(f"[bold yellow]interrupted:[/] {escape(exc.one_line())}", highlight=False, soft_wrap=True)
        raise typer.Exit(130)
    except PamidError as exc:
        err.print(f"[bold red]error:[/] {escape(exc.one_line())}", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    except KeyboardInterrupt:
        err.print("[bold red]interrupted[/]")
        raise typer.Exit(130)
    except typer.Exit:
        raise
    except Exception as exc:  # a bug, not a user mistake: still one line
        err.print(f"[bold red]internal error:[/] {escape(f'{type(exc).__name__}: {exc}')} (please report this with your config)",
                  highlight=False, soft_wrap=True)
        raise typer.Exit(1)


@contextmanager
def _ga_progress(total: int, quiet: bool, describe):
    """A rich progress bar for a GA run (on stderr); yields the callback, None when quiet."""
    if quiet:
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(TextColumn("[bold]{task.fields[label]}"), BarColumn(),
                   TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TextColumn("ETA"),
                   TimeRemainingColumn(), console=err)
    with bar:
        task = bar.add_task("ga", total=total, info="", label=f"gen {0:>4}/{total}")
        polish_task = []

        def progress(p) -> bool:
            if getattr(p, "phase", "ga") == "polish":
                # a task of its own: the GA's is complete, its clock stopped
                if not polish_task:
                    polish_task.append(bar.add_task("polish", total=None, info="", label="polish"))
                bar.update(polish_task[0], info=f"{p.generation} evaluations, best {p.best_fitness:.5g}")
            else:
                bar.update(task, completed=p.generation, info=describe(p), label=f"gen {p.generation:>4}/{total}")
            return False

        yield progress


def _run_dirs(out_dir, default, resume, force):
    """Output and checkpoint folders of a GA command; refuses an existing output early."""
    from pamid.io.writers import prepare_output_dir

    if resume is not None:
        if out_dir is not None and Path(out_dir).resolve() != Path(resume).resolve():
            raise PamidError("--out and --resume name different folders", where="--resume",
                             hint="a resumed run writes into the folder it resumes")
        return Path(resume), Path(resume) / "checkpoint"
    target = Path(out_dir) if out_dir is not None else Path(default)
    if not force and (target / "checkpoint" / "checkpoint.json").exists():
        raise PamidError("the output directory holds an interrupted run", where=str(target),
                         hint=f"continue it with --resume {target}, or pass --force to start afresh")
    prepare_output_dir(target, force)  # refuse early, before the long run
    return target, target / "checkpoint"


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _print_summary(result, title: str) -> None:
    t = Table(title=title, show_edge=False)
    t.add_column("parameter")
    t.add_column("value", justify="right")
    t.add_column("unit")
    t.add_column(result.reference_label.split(" (")[0], justify="right")
    for p in result.spec:
        t.add_row(escape(p.name), f"{result.params[p.name]:.6g}", escape(p.unit), f"{p.default:g}")
    out.print(t)
    signals = result.signals
    m = Table(show_edge=False)
    m.add_column("log")
    for s in signals:
        m.add_column(escape(f"RMSE {s} [{result.units[s]}]"), justify="right")
    for s in signals:
        m.add_column(escape(f"fit {s} [%]"), justify="right")
    for name, lm in result.metrics["logs"].items():
        m.add_row(escape(name), *(_fmt(lm["rmse"][s]) for s in signals),
                  *(f"{lm['fit_percent'][s]:.2f}" for s in signals))
    out.print(m)


@app.command()
def identify(
    config: Path = ConfigArg,
    out_dir: Optional[Path] = OutOpt,
    seed: Optional[str] = SeedOpt,
    population: Optional[str] = PopulationOpt,
    generations: Optional[str] = GenerationsOpt,
    quiet: bool = QuietOpt,
    force: bool = ForceOpt,
    resume: Optional[Path] = ResumeOpt,
) -> None:
    """Identify the model's parameters (the arm's, or the config's model) from its logs with the GA.

    Writes params.yaml, metrics.json, history.parquet, traces.parquet, fit_<log>.png,
    convergence.png and summary.md to the output directory.
    """
    with _friendly_errors():
        from pamid import api
        from pamid.io.config import load_identify_config
        from pamid.io.report import write_identification

        overrides = {"seed": _whole(seed, "--seed"), "ga": {"population": _whole(population, "--population"),
                                                            "generations": _whole(generations, "--generations")}}
        cfg = load_identify_config(config, overrides)
        target, ckpt = _run_dirs(out_dir, cfg.output_dir, resume, force)
        def describe(p):
            return f"best {p.best_fitness:.5g}, RMSE " + ", ".join(f"{k} {v:.4g}" for k, v in p.rmse.items())

        with _ga_progress(cfg.ga.generations, quiet, describe) as progress:
            result = api.identify(cfg, progress=progress, checkpoint_dir=ckpt, resume=ckpt if resume else None)
        path = write_identification(result, target, force=True)
        if not quiet:
            _print_summary(result, f"identified in {result.elapsed_s:.1f} s ({result.message})")
        out.print(f"fitness {result.fitness:.6g}; results in {escape(str(path))}", highlight=False)
        if not result.success:
            err.print(f"[yellow]warning:[/] the search did not succeed: {escape(result.message)}", soft_wrap=True)
        sc = result.step_check
        if sc and sc["relative_change"] > 0.01:
            err.print(f"[yellow]warning:[/] the fitness changes by {100 * sc['relative_change']:.3g} % with half the "
                      f"RK4 step ({sc['fitness']:.6g} -> {sc['fitness_half_step']:.6g}): the identified parameters make "
                      f"the model stiff for simulator.step_ms {sc['step_ms']:g}; lower it (or narrow the bounds) and "
                      "rerun", highlight=False, soft_wrap=True)


@app.command()
def simulate(
    config: Path = ConfigArg,
    params: Optional[Path] = typer.Option(None, "--params", "-p",
                                          help="Parameter file (params.yaml from identify, or name: value); "
                                               "default: the model's defaults (the arm: Table 4)."),
    log: Optional[Path] = typer.Option(None, "--log", "-l",
                                       help="Replay this log (read with the config's column mapping) instead of "
                                            "the config's experiments; for pam-joint and cascaded-tanks it may hold "
                                            "only the inputs (the arm needs its pressures)."),
    out_dir: Optional[Path] = typer.Option(None, "--out", "-o",
                                           help="Output directory (default: the config's output_dir + '-simulate')."),
    force: bool = ForceOpt,
) -> None:
    """Replay logs with a parameter set through the fitness's code path.

    Writes params.yaml, metrics.json, traces.parquet, simulated.csv (time and the simulated
    outputs in the log's columns and units), fit_<log>.png and summary.md.
    """
    with _friendly_errors():
        from pamid import api
        from pamid.io.config import load_identify_config
        from pamid.io.report import write_simulation
        from pamid.io.writers import prepare_output_dir

        cfg = load_identify_config(config)
        target = out_dir if out_dir is not None else cfg.output_dir.with_name(cfg.output_dir.name + "-simulate")
        if log is not None and not log.exists():
            raise PamidError("log file not found", where=str(log), hint="check the --log path")
        prepare_output_dir(target, force)
        result = api.simulate(cfg, params, log=log)
        path = write_simulation(result, target, force=True, config=cfg)
        _print_summary(result, "simulation")
        fit = "n/a (no measured outputs in the log)" if result.fitness != result.fitness else f"{result.fitness:.6g}"
        out.print(f"fitness {fit}; results in {escape(str(path))}", highlight=False)
        bad = {n: m["status"] for n, m in result.metrics["logs"].items() if m["status"] != "ok"}
        if bad:
            err.print("[yellow]warning:[/] " + escape(", ".join(f"log {n}: the parameter set is {st}" for n, st in bad.items()))
                      + " (it scores the worst fitness; check the parameter values)", highlight=False, soft_wrap=True)


@app.command()
def synth(
    config: Path = ConfigArg,
    out_dir: Optional[Path] = OutOpt,
    seed: Optional[str] = SeedOpt,
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite existing log files."),
) -> None:
    """Make synthetic logs from a parameter set and an excitation (see configs/synth-sample.yaml)."""
    with _friendly_errors():
        from pamid import api
        from pamid.io.config import load_synth_config

        cfg = load_synth_config(config, {"seed": _whole(seed, "--seed")})
        paths = api.synth(cfg, out_dir=out_dir, force=force)
        for p in paths:
            out.print(f"wrote {escape(str(p))}", highlight=False)


def _print_control(result) -> None:
    from pamid.io.report import control_columns

    t = Table(title=f"{result.controller}: " + ", ".join(f"{k} {v:.5g}" for k, v in result.gains.items()),
              show_edge=False)
    header, rows = control_columns(result)
    for col in header:
        t.add_column(escape(col), justify="left" if col == "scenario" else "right")
    for row in rows:
        t.add_row(escape(row[0]), *row[1:])
    out.print(t)


def _warn_unstable(result) -> None:
    bad = [n for n, m in result.metrics["scenarios"].items() if not m.get("stable", True)]
    if bad:
        hint = getattr(result.adapter, "stability_hint", "") or "check the reference's amplitude and unit, and the gains"
        err.print(f"[yellow]warning:[/] unstable closed loop in scenario(s) {escape(', '.join(bad))}: the plant left its "
                  f"physical range ({escape(hint)})", highlight=False, soft_wrap=True)


@app.command()
def control(
    config: Path = ConfigArg,
    gains: Optional[Path] = typer.Option(None, "--gains", "-g",
                                         help="Gains file (gains.yaml from tune-controller, or name: value); "
                                              "default: the config's controller.gains."),
    out_dir: Optional[Path] = OutOpt,
    force: bool = ForceOpt,
) -> None:
    """Run one controller in closed loop on the config's scenarios (the arm, or the config's model).

    Prints per scenario the tracked angle's RMSE and max error (deg), the saturated samples,
    and what the plant adds (the arm: theta2 for two-axis runs, the contour error (mm) for
    circles); writes gains.yaml, metrics.json, traces.parquet, control_<scenario>.png and
    summary.md.
    """
    with _friendly_errors():
        from pamid import api
        from pamid.io.control_config import load_control_config
        from pamid.io.report import write_control
        from pamid.io.writers import prepare_output_dir

        cfg = load_control_config(config)
        target = out_dir if out_dir is not None else cfg.output_dir
        prepare_output_dir(target, force)
        result = api.control(cfg, gains)
        path = write_control(result, target, force=True)
        _print_control(result)
        out.print(f"fitness (weighted {result.tracked} RMSE) {result.cost:.6g} deg; results in {escape(str(path))}", highlight=False)
        _warn_unstable(result)


@app.command("tune-controller")
def tune_controller(
    config: Path = ConfigArg,
    out_dir: Optional[Path] = OutOpt,
    seed: Optional[str] = SeedOpt,
    population: Optional[str] = PopulationOpt,
    generations: Optional[str] = GenerationsOpt,
    quiet: bool = QuietOpt,
    force: bool = ForceOpt,
    resume: Optional[Path] = ResumeOpt,
) -> None:
    """Tune the config's controller gains with the GA in closed-loop simulation.

    The fitness is the weighted sum of the scenarios' RMSEs of the tracked angle (deg, lower
    is better).
    Writes gains.yaml, metrics.json, history.parquet, traces.parquet, plots and summary.md.
    """
    with _friendly_errors():
        from pamid import api
        from pamid.io.control_config import load_control_config
        from pamid.io.report import write_control

        cfg = load_control_config(config, {"seed": _whole(seed, "--seed"), "ga": {
            "population": _whole(population, "--population"), "generations": _whole(generations, "--generations")}})
        target, ckpt = _run_dirs(out_dir, cfg.output_dir, resume, force)
        with _ga_progress(cfg.ga.generations, quiet, lambda p: f"best {p.best_fitness:.5g} deg") as progress:
            result = api.tune_controller(cfg, progress=progress, checkpoint_dir=ckpt, resume=ckpt if resume else None)
        path = write_control(result, target, force=True, title="pamid tune-controller")
        if not quiet:
            _print_control(result)
        out.print(f"fitness (weighted {result.tracked} RMSE) {result.cost:.6g} deg; results in {escape(str(path))}", highlight=False)
        _warn_unstable(result)


@app.command()
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="Small GA budgets (a few minutes; the CI smoke test)."),
    out_dir: Path = typer.Option(Path("reproduce"), "--out", "-o", help="Output directory."),
    force: bool = ForceOpt,
) -> None:
    """Run the paper's experiments in simulation and write a report beside its tables.

    Writes report.md, report.html (self-contained), metrics.json (every number) and PNG
    figures; prints each trend of the paper and whether it holds on the nominal and the
    realistic plant.
    """
    with _friendly_errors():
        from pamid.reproduce import reproduce as run
        from pamid.reproduce.report import trends

        path = run(quick=quick, out_dir=out_dir, force=force, log=lambda s: err.print(s, highlight=False))
        import json

        m = json.loads((path / "metrics.json").read_text())
        for claim, _paper, nominal, _w1, realistic, _w2 in trends(m):
            out.print(f"nominal: {nominal:>13}, realistic: {realistic:>13}  {claim}", highlight=False)
        out.print(f"report in {escape(str(path / 'report.md'))} ({m['elapsed_s']:.0f} s)", highlight=False)


def main() -> None:  # pragma: no cover - console script entry
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

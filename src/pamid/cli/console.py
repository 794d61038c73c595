"""What the ``pamid`` commands print: the consoles, progress bars, result tables, ``--json``
objects and warnings (user text is never markup)."""

from __future__ import annotations

import json
import math
import sys
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from pamid.errors import OptimizerError

out = Console(emoji=False)  # user text is shown as typed: no markup, no :emoji: codes


err = Console(stderr=True, emoji=False)


def _emit(doc: dict) -> None:
    """One JSON object on stdout, on one line (non-finite numbers as null)."""
    from pamid.io.writers import to_builtin

    typer.echo(json.dumps(to_builtin(doc), allow_nan=False))


def _set_files(path: Path) -> list[str]:
    """The files of the result set in ``path``, as its record lists them."""
    from pamid.io.writers import read_set

    record = read_set(path) or {}
    return list(record.get("files", []))


def _quiet_streams() -> None:
    """Point stdout and stderr at the null device: a pipe whose reader has gone takes no more
    writes, and Python's flush at exit finds nothing to complain about."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
        except (AttributeError, OSError, ValueError):  # not a file (a test's capture)
            continue
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)
            os.close(null)
        except OSError:  # pragma: no cover - no null device
            pass


def _generation_label(p, total: int, max_time_s: float | None) -> str:
    """``gen N/TOTAL``, or ``gen N of a T s budget`` when a time budget ends the search first."""
    if max_time_s is not None and p.elapsed_s / max_time_s > p.generation / total:
        return f"gen {p.generation:>4} of a {max_time_s:g} s budget"
    return f"gen {p.generation:>4}/{total}"


def _done_fraction(p, total: int, max_time_s: float | None) -> float:
    """How much of the search's budget is used: of its generations or of its time, the larger."""
    f = p.generation / total
    return min(1.0, max(f, p.elapsed_s / max_time_s) if max_time_s is not None else f)


@contextmanager
def _compile_notice(quiet: bool):
    """While the block runs (unless quiet): one line on stderr before the first kernel that
    numba's cache does not hold is compiled (:data:`pamid.sim.layout.COMPILE_NOTICES`)."""
    if quiet:
        yield
        return
    from pamid.sim.layout import COMPILE_NOTICES

    said: list[bool] = []

    def notice(name: str) -> None:
        if not said:
            said.append(True)
            err.print(
                "compiling the simulator for this machine, once (tens of seconds; later runs load it from the cache)",
                highlight=False,
                soft_wrap=True,
            )

    COMPILE_NOTICES.append(notice)
    try:
        yield
    finally:
        COMPILE_NOTICES.remove(notice)


@contextmanager
def _ga_progress(total: int, quiet: bool, describe, max_time_s: float | None = None):
    """A rich progress bar for a GA run (on stderr); yields the callback, None when quiet.
    With ``max_time_s`` the bar fills with whichever budget, generations or time, ends the
    search first. Says once when a kernel is compiled (:func:`_compile_notice`)."""
    with _compile_notice(quiet):
        with _ga_bar(total, quiet, describe, max_time_s) as progress:
            yield progress


@contextmanager
def _ga_bar(total: int, quiet: bool, describe, max_time_s: float | None = None):
    if quiet:
        yield None
        return
    if not err.is_terminal:
        yield _progress_lines(total, describe, max_time_s=max_time_s)
        return
    from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("[bold]{task.fields[label]}"),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err,
    )
    with bar:
        task = bar.add_task("ga", total=1000, info="", label=f"gen {0:>4}")
        polish_task: list[TaskID] = []

        def progress(p) -> bool:
            if getattr(p, "phase", "ga") == "polish":
                # a task of its own: the GA's is complete, its clock stopped
                if not polish_task:
                    polish_task.append(bar.add_task("polish", total=None, info="", label="polish"))
                bar.update(polish_task[0], info=f"{p.generation} evaluations, best {p.best_fitness:.5g}")
            else:
                bar.update(
                    task,
                    completed=1000 * _done_fraction(p, total, max_time_s),
                    info=describe(p),
                    label=_generation_label(p, total, max_time_s),
                )
            return False

        yield progress


def _progress_lines(total: int, describe, every_s: float = 5.0, max_time_s: float | None = None):
    """The progress of a GA run outside a terminal (a log file, a pipe, CI): whole lines on
    stderr, never cut to a width: every tenth of the generations (and at least every
    ``6 every_s`` seconds, for a run that a time budget ends long before its generations),
    and the polish at most every ``every_s`` seconds."""
    import time

    step = max(1, total // 10)
    t0 = time.perf_counter()
    last_polish = [-math.inf]
    last_line = [t0]

    def progress(p) -> bool:
        now = time.perf_counter()
        if getattr(p, "phase", "ga") == "polish":
            if now - last_polish[0] >= every_s:
                last_polish[0] = now
                err.print(
                    f"polish: {p.generation} evaluations, best {p.best_fitness:.5g} ({now - t0:.0f} s)",
                    highlight=False,
                    soft_wrap=True,
                )
        elif p.generation % step == 0 or p.generation == total or now - last_line[0] >= 6 * every_s:
            last_line[0] = now
            label = " ".join(_generation_label(p, total, max_time_s).split())  # no padding in a line
            err.print(f"{label}: {describe(p)} ({now - t0:.0f} s)", highlight=False, soft_wrap=True)
        return False

    return progress


def _no_valid_candidate(result, where: str, what: str) -> OptimizerError:
    return OptimizerError(
        f"no candidate was valid: all {result.evaluations:,} evaluations in {result.generations} generations "
        f"scored the worst fitness ({what}); nothing was identified and no result files were written",
        where=where,
        hint="every parameter set was invalid or its simulation left the physical range: check the bounds, the "
        "logs' values and units, and the fitness weights",
    )


def _result_doc(command: str, result, path: Path) -> dict:
    """The ``--json`` object of identify and simulate: the numbers of the tables and of the
    result line (those of metrics.json and params.yaml), the results folder and its files."""
    doc = {
        "command": command,
        "fitness": result.fitness,
        "units": result.units,
        "rmse": result.rmse,
        "params": result.params,
        "logs": result.metrics["logs"],
    }
    doc["step_check"] = result.step_check
    if result.initial_state:
        doc["initial_state"] = result.initial_state
    if command == "identify":
        doc.update(_search_fields(result), polish=result.polish)
    return _finish_doc(doc, result, path)


def _search_fields(result) -> dict:
    """What the ``--json`` object of a GA command (identify, tune-controller) adds."""
    return {
        "success": result.success,
        "message": result.message,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "elapsed_s": result.elapsed_s,
        "seed": result.seed,
    }


def _finish_doc(doc: dict, result, path: Path) -> dict:
    """A ``--json`` object with the envelope's excursions (where any), the results folder and
    its files."""
    if getattr(result, "excursions", None):
        doc["envelope_excursions"] = result.excursions
    return {**doc, "results": str(path), "files": _set_files(path)}


def _control_doc(command: str, result, path: Path) -> dict:
    """The ``--json`` object of control and tune-controller (the numbers of metrics.json and
    gains.yaml, the results folder and its files)."""
    doc = {
        "command": command,
        "controller": result.controller,
        "fitness": result.cost,
        "tracked": result.tracked,
        "unit": result.unit,
        "gains": result.gains,
        "scenarios": result.metrics["scenarios"],
    }
    if command == "tune-controller":
        doc.update(_search_fields(result))
    return _finish_doc(doc, result, path)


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
    if result.initial_state:  # simulator.initial_state: estimate
        x = Table(title="estimated initial state", show_edge=False)
        for col in ("log", "signal", "value", "unit"):
            x.add_column(col, justify="right" if col == "value" else "left")
        for log, vals in result.initial_state.items():
            for sig, v in vals.items():
                x.add_row(escape(log), escape(sig), f"{v:.6g}", escape(result.units.get(sig, "")))
        out.print(x)
    signals = result.signals
    m = Table(show_edge=False)
    m.add_column("log")
    for s in signals:
        m.add_column(escape(f"RMSE {s} [{result.units[s]}]"), justify="right")
    for s in signals:
        m.add_column(escape(f"fit {s} [%]"), justify="right")
    for name, lm in result.metrics["logs"].items():
        m.add_row(
            escape(name), *(_fmt(lm["rmse"][s]) for s in signals), *(f"{lm['fit_percent'][s]:.2f}" for s in signals)
        )
    out.print(m)


def _warn_steps(sc) -> None:
    """One line per log whose RK4 error stays above the tolerance at the shortest step tried."""
    for name, lg in ((sc or {}).get("logs") or {}).items():
        if lg["within"]:
            continue
        tol = sc.get("tolerance", {})
        over = ", ".join(f"{s} {v:.3g} > {tol[s]:g}" for s, v in lg["error"].items() if not v <= tol[s])
        err.print(
            "[yellow]warning:[/] "
            + escape(
                f"log {name}: the RK4 error estimate stays above the tolerance ({over}, fitness units) "
                f"at {lg['step_ms']:.3g} ms, the shortest step tried; the parameters may make the model stiff "
                "or unstable: narrow the bounds, or raise simulator.tolerance"
            ),
            highlight=False,
            soft_wrap=True,
        )


def _warn_envelope(excursions) -> None:
    """One line when a log or scenario leaves the training data's envelope; nothing inside."""
    if excursions:
        from pamid.identification.diagnostics import excursion_text

        err.print(
            "[yellow]warning:[/] outside the training envelope (extrapolation): "
            + escape("; ".join(excursion_text(x) for x in excursions)),
            highlight=False,
            soft_wrap=True,
        )


@contextmanager
def _status(text: str, quiet: bool):
    """A spinner with ``text`` on stderr while a block runs, in a terminal and unless quiet;
    says once when a kernel is compiled (:func:`_compile_notice`)."""
    with _compile_notice(quiet):
        if quiet or not err.is_terminal:
            yield
            return
        with err.status(escape(text) + " ..."):
            yield


def _print_control(result) -> None:
    from pamid.io.report import control_columns

    t = Table(
        title=f"{result.controller}: " + ", ".join(f"{k} {v:.5g}" for k, v in result.gains.items()), show_edge=False
    )
    header, rows = control_columns(result)
    for col in header:
        t.add_column(escape(col), justify="left" if col == "scenario" else "right")
    for row in rows:
        t.add_row(escape(row[0]), *row[1:])
    out.print(t)


def _warn_unstable(result) -> None:
    bad = [n for n, m in result.metrics["scenarios"].items() if not m.get("stable", True)]
    if bad:
        hint = (
            getattr(result.adapter, "stability_hint", "") or "check the reference's amplitude and unit, and the gains"
        )
        err.print(
            f"[yellow]warning:[/] unstable closed loop in scenario(s) {escape(', '.join(bad))}: "
            f"the plant left its physical range ({escape(hint)})",
            highlight=False,
            soft_wrap=True,
        )


def _print_examples() -> None:
    from pamid.examples import EXAMPLES, names

    for n in names():
        e = EXAMPLES[n]
        out.print(f"{n:<12} pamid {e.command}: {e.summary}", highlight=False, soft_wrap=True)


def _usage_line(exc: Exception) -> str:
    """A usage error of typer (an unknown option, a missing argument, a bad value) as one
    ``error:`` line that names the command's ``--help``."""
    from pamid.errors import one_line_text

    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    ctx = getattr(exc, "ctx", None)
    path = getattr(ctx, "command_path", None) or "pamid"
    return f"error: {one_line_text(message)} (see {one_line_text(path)} --help)"

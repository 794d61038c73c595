"""Write the results of identify and simulate: YAML, JSON, Parquet, PNG and Markdown.

A command's files are one set (:func:`pamid.io.writers.publish_set`): written into a staging
folder inside the output folder and moved into place under a journal, so that the output
folder holds the old set or the new one, and only pamid's own files are ever replaced
(:mod:`pamid.io.runs`); ``inputs`` are the run's input files, which are never overwritten.
Units: parameters in the paper's units, errors in
the fitness units of the config, time in seconds. A config's ``plots: false`` leaves the
figures (and their links in ``summary.md``) out of the set.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import pandas as pd

from pamid._version import __version__
from pamid.io.writers import prepare_output_dir, publish_set, write_json, write_parquet, write_text, write_yaml

__all__ = ["write_assessment", "write_simulation", "write_identification", "write_control", "params_document"]


def params_document(result) -> dict:
    """The ``params.yaml`` content: the model, parameters (user units), their units, the fitness,
    and for an identification the envelope of its training data (report units)."""
    doc = {
        "model": result.model,
        "fitness": float(result.fitness),
        "parameters": {k: float(v) for k, v in result.params.items()},
        "units": {p.name: p.unit for p in result.spec},
    }
    if getattr(result, "initial_state", None):
        doc["initial_state"] = result.initial_state
    if getattr(result, "envelope", None):
        doc["envelope"] = result.envelope
    return doc


def _metrics_document(result) -> dict:
    doc = {
        "fitness": float(result.fitness),
        "units": dict(result.units),
        "rmse": dict(result.rmse),
        "logs": result.metrics["logs"],
    }
    if getattr(result, "step_check", None):
        doc["step_check"] = result.step_check
    if getattr(result, "initial_state", None):
        doc["initial_state"] = result.initial_state
    if getattr(result, "residual_tests", None) is not None:
        doc["residual_tests"] = result.residual_tests
    val = getattr(result, "validation", None)
    if val:
        doc["validation"] = {k: v for k, v in val.items() if k != "traces"}
    if getattr(result, "excursions", None) is not None:
        doc["envelope_excursions"] = result.excursions
    return doc


def _residual_pass(tests, name) -> str:
    if not tests or name not in tests:
        return "-"
    return "pass" if tests[name]["pass"] else "fail"


def _split_table(result) -> str:
    """The train / validation table: per log its split, RMSEs, fit and residual tests."""
    S = result.signals  # noqa: N806
    u = result.units
    lines = [
        "| split | log | "
        + " | ".join(f"RMSE {s} [{u[s]}]" for s in S)
        + " | "
        + " | ".join(f"fit {s} [%]" for s in S)
        + " | residual tests |",
        "|---" * (3 + 2 * len(S)) + "|",
    ]
    parts = [("train", result.metrics["logs"], getattr(result, "residual_tests", None))]
    if getattr(result, "validation", None):
        parts.append(("validation", result.validation["logs"], result.validation.get("residual_tests")))
    for split, logs, tests in parts:
        for name, m in logs.items():
            lines.append(
                f"| {split} | {name} | "
                + " | ".join(f"{m['rmse'][s]:.4g}" for s in S)
                + " | "
                + " | ".join(f"{m['fit_percent'][s]:.2f}" for s in S)
                + f" | {_residual_pass(tests, name)} |"
            )
    return "\n".join(lines)


def _plots_on(config) -> bool:
    """False where the config says ``plots: false`` (no config: the figures are written)."""
    return bool(getattr(config, "plots", True))


def _uncertainty_section(result, out: Path, plots: bool = True) -> list[str]:
    """Write ``uncertainty.json`` and its plots (``plots``); the summary's lines."""
    a = getattr(result, "uncertainty", None)
    if a is None:
        return []
    write_json(out / "uncertainty.json", a.document())
    lines = [
        "## Uncertainty",
        "",
        "Noise level from the residuals: "
        + ", ".join(f"{k} {v:.3g} {result.units.get(k, '')}".rstrip() for k, v in a.sigma.items())
        + f". Assessment: {a.evaluations} candidates, {a.elapsed_s:.2f} s"
        + (f" ({100 * a.elapsed_s / a.search_s:.1f} % of the search)." if a.search_s else "."),
        "",
        "| parameter | unit | value | std | 95 % interval | profile 95 % interval | determined | at bound |",
        "|---|---|---|---|---|---|---|---|",
    ]
    doc = a.document()["parameters"]
    for i, n in enumerate(a.names):
        d = doc[n]
        std = "inf" if d["std"] is None else f"{d['std']:.3g}"
        pci = "-" if d["profile_ci95"] is None else f"[{d['profile_ci95'][0]:.5g}, {d['profile_ci95'][1]:.5g}]"
        det = a.status(i)
        lines.append(
            f"| {n} | {a.units[i]} | {d['value']:.6g} | {std} | [{d['ci95'][0]:.5g}, {d['ci95'][1]:.5g}] | "
            f"{pci} | {det} | {'yes' if d['at_bound'] else ''} |"
        )
    lines.append("")
    notes = a.notes()
    if getattr(result, "uncertainty_note", ""):
        notes.append(result.uncertainty_note)
    lines += [f"- {t}" for t in notes] + ([""] if notes else [])
    if plots:
        from pamid.io.plots import plot_correlation, plot_profiles

        plot_correlation(a.correlation, list(a.names), out / "correlation.png")
        lines += ["![correlation](correlation.png)", ""]
        if a.profiles:
            plot_profiles(a, out / "profiles.png")
            lines += ["![profiles](profiles.png)", ""]
    return lines


def _log_formats(config) -> tuple[dict, object, float]:
    """Each log's column mapping by name (experiments and validation logs), the default one
    (the first experiment's, for a log given with ``--log``) and p_atm (Pa) of ``config``."""
    if config is None:
        return {}, None, 101_300.0
    formats = {
        e.name or e.log.stem: e.format or config.log_format
        for e in (*config.experiments, *getattr(config, "validation", ()))
    }
    default = config.experiments[0].format or config.log_format
    return formats, default, getattr(config.constants, "p_atm_kPa", 101.3) * 1e3


def plotted_pressures(result, df: pd.DataFrame, name: str, config=None) -> tuple[pd.DataFrame, dict[str, str]]:
    """The traces of log ``name`` and their units as a fit plot shows them: the pressures of a
    log that records gauge pressure as gauge (``kPa gauge``), other pressures as absolute
    (``kPa absolute``, what the model computes); every other signal as it is."""
    from pamid.io import units as U

    formats, default, p_atm = _log_formats(config)
    fmt = formats.get(name, default)
    units = dict(result.units)
    shown_df = df
    for s in result.signals:
        u = units.get(s, "")
        if not (U.is_unit(u) and U.quantity_of(u) == "pressure"):
            continue
        sc = fmt.signals.get(s) if fmt is not None else None
        if sc is not None and sc.reference == "gauge":
            if shown_df is df:
                shown_df = df.copy()
            offset = p_atm / U.factor(u)
            for col in (f"{s}_measured", f"{s}_simulated"):
                if col in shown_df:
                    shown_df[col] = shown_df[col] - offset
            units[s] = f"{u} gauge"
        else:
            units[s] = f"{u} absolute"
    return shown_df, units


def _plots(result, out: Path, config=None) -> list[Path]:
    paths: list[Path] = []
    if not _plots_on(config):
        return paths
    from pamid.io.plots import plot_traces

    for name, df in result.traces.groupby("log", sort=False):
        shown_df, units = plotted_pressures(result, df, name, config)
        paths.append(
            plot_traces(
                shown_df, list(result.signals), units, out / f"fit_{name}.png", title=f"{name}: measured vs simulated"
            )
        )
    return paths


def _metrics_table(result) -> str:
    u = result.units
    SIGNALS = result.signals  # noqa: N806 - the report's signal order
    lines = [
        "| log | "
        + " | ".join(f"RMSE {s} [{u[s]}]" for s in SIGNALS)
        + " | "
        + " | ".join(f"fit {s} [%]" for s in SIGNALS)
        + " |",
        "|---" * (1 + 2 * len(SIGNALS)) + "|",
    ]
    for name, m in result.metrics["logs"].items():
        lines.append(
            f"| {name} | "
            + " | ".join(f"{m['rmse'][s]:.4g}" for s in SIGNALS)
            + " | "
            + " | ".join(f"{m['fit_percent'][s]:.2f}" for s in SIGNALS)
            + " |"
        )
    lines.append(
        "| all (pooled) | " + " | ".join(f"{result.rmse[s]:.4g}" for s in SIGNALS) + " |" + " |" * len(SIGNALS)
    )
    return "\n".join(lines)


def _params_table(result) -> str:
    ref = result.reference_label
    bounds = getattr(result, "bounds", {}) or {}
    fixed = getattr(result, "fixed", {}) or {}
    if bounds:  # an identification: the searched range
        lines = [f"| parameter | unit | identified | lower | upper | {ref} |", "|---|---|---|---|---|---|"]
    else:  # a replay of given values
        lines = [f"| parameter | unit | value | {ref} |", "|---|---|---|---|"]
    for p in result.spec:
        if bounds:
            lo, hi = bounds[p.name]
            note = " (fixed)" if p.name in fixed else ""
            lines.append(
                f"| {p.name} | {p.unit} | {result.params[p.name]:.6g}{note} | {lo:g} | {hi:g} | {p.default:g} |"
            )
        else:
            lines.append(f"| {p.name} | {p.unit} | {result.params[p.name]:.6g} | {p.default:g} |")
    return "\n".join(lines)


def _initial_table(result) -> list[str]:
    """summary.md lines of the estimated first-sample values (``simulator.initial_state:
    estimate``), beside each log's measured first sample; none when nothing was estimated."""
    est = getattr(result, "initial_state", None) or {}
    if not est:
        return []
    first = result.traces.groupby("log", sort=False).head(1).set_index("log")
    lines = [
        "## Estimated initial state",
        "",
        "| log | signal | unit | estimated | measured first sample |",
        "|---|---|---|---|---|",
    ]
    for log, vals in est.items():
        for sig, v in vals.items():
            col = f"{sig}_measured"
            m = float(first.loc[log, col]) if log in first.index and col in first.columns else float("nan")
            lines.append(f"| {log} | {sig} | {result.units.get(sig, '')} | {v:.6g} | {m:.6g} |")
    return [*lines, ""]


def _fitness_text(f: float) -> str:
    return "n/a (no measured outputs)" if f != f else f"{f:.6g}"


def simulated_tables(result, config=None) -> dict[str, pd.DataFrame]:
    """The simulated outputs of each log as a table the config can read back.

    With a config, each log's columns are its own column mapping's (the experiment's
    ``format``, else the config's; a log replayed with ``--log`` uses the first
    experiment's): the time column, then each output's column in its own unit and pressure
    reference (e.g. ``time_s, y_V`` or ``time_s, theta1_deg, p_left_kPa, p_right_kPa``
    gauge). Without a config: ``time_s`` and the signal names in the report units.
    Returns ``{log name: DataFrame}``.
    """
    from pamid.io import units as U

    formats = {}
    default = None
    p_atm = 101_300.0
    if config is not None:
        for e in config.experiments:
            formats[e.name or e.log.stem] = e.format or config.log_format
        default = config.experiments[0].format or config.log_format
        p_atm = getattr(config.constants, "p_atm_kPa", 101.3) * 1e3
    tables = {}
    for name, df in result.traces.groupby("log", sort=False):
        fmt = formats.get(name, default)
        t = df["time_s"].to_numpy()
        cols = {fmt.time.column: U.from_si(t, fmt.time.unit)} if fmt is not None else {"time_s": t}
        for s in result.signals:
            y = df[f"{s}_simulated"].to_numpy()
            sc = fmt.signals.get(s) if fmt is not None else None
            if sc is None or sc.normalised:
                cols[s] = y  # report units
                continue
            si = U.to_si(y, result.units[s])  # pressures: absolute
            cols[sc.column] = U.from_si(si, sc.unit, reference=sc.reference, p_atm=p_atm)
        tables[name] = pd.DataFrame(cols)
    return tables


def write_simulation(
    result, out_dir, force: bool = False, title: str = "pamid simulate", config=None, inputs=()
) -> Path:
    """Write ``params.yaml``, ``metrics.json``, ``traces.parquet``, ``simulated.csv`` (one log) or
    ``simulated_<log>.csv`` (several), fit PNGs and ``summary.md``, as one set."""
    tables = simulated_tables(result, config)
    return publish_set(
        prepare_output_dir(out_dir, force),
        lambda out: _simulation_files(result, out, tables, title, config),
        command="simulate",
        inputs=inputs,
    )


def _simulation_files(result, out: Path, tables: dict, title: str, config=None) -> None:
    for name, table in tables.items():
        fname = "simulated.csv" if len(tables) == 1 else f"simulated_{name}.csv"
        write_text(out / fname, table.to_csv(index=False, float_format="%.9g"))
    write_yaml(out / "params.yaml", params_document(result))
    write_json(out / "metrics.json", _metrics_document(result))
    write_parquet(out / "traces.parquet", result.traces)
    _plots(result, out, config)
    text = [
        f"# {title}",
        "",
        f"pamid {__version__}, {_dt.datetime.now().isoformat(timespec='seconds')}",
        "",
        f"Fitness (eq. 20): **{_fitness_text(result.fitness)}**",
        "",
        *(_step_line(result.step_check) if getattr(result, "step_check", None) else []),
        "## Parameters",
        "",
        _params_table(result),
        "",
        *_initial_table(result),
        "## Fit per log",
        "",
        _metrics_table(result),
        "",
    ]
    if _plots_on(config):
        text += [f"![{n}](fit_{n}.png)" for n in result.metrics["logs"]]
    write_text(out / "summary.md", "\n".join(text) + "\n")


def _step_line(sc: dict) -> list[str]:
    """summary.md lines of a step check: each log's RK4 step and estimated error, and the
    half-step comparison (identify)."""
    lines = []
    logs = sc.get("logs")
    if logs:
        tol = sc.get("tolerance", {})
        units = sc.get("units", {})

        def amount(s, v, fmt):
            return f"{s} {v:{fmt}} {units.get(s, '')}".rstrip()

        parts = []
        for name, lg in logs.items():
            worst = ", ".join(amount(s, v, ".2g") for s, v in lg["error"].items())
            flag = "" if lg["within"] else " (over the tolerance)"
            parts.append(f"{name} {lg['step_ms']:.4g} ms [{worst}]{flag}")
        how = " The result was re-optimised locally at these steps." if sc.get("refined") else ""
        lines += [
            "RK4 step per log, chosen by step doubling (estimated error; tolerance "
            + ", ".join(amount(s, v, "g") for s, v in tol.items())
            + "): "
            + "; ".join(parts)
            + "."
            + how,
            "",
        ]
    if "fitness_half_step" in sc:
        lines += [
            f"Step check: with half the RK4 step (at most {sc['step_ms'] / 2:g} ms) the fitness is "
            f"{sc['fitness_half_step']:.6g} ({100 * sc['relative_change']:.3g} % change).",
            "",
        ]
    return lines


def write_identification(result, out_dir, force: bool = False, config=None, inputs=()) -> Path:
    """Everything of :func:`write_simulation` plus ``history.parquet`` and ``convergence.png``,
    as one set. With the identify ``config``, the fit plots show a gauge log's pressures as gauge."""
    return publish_set(
        prepare_output_dir(out_dir, force),
        lambda out: _identification_files(result, out, config),
        command="identify",
        inputs=inputs,
    )


def _identification_files(result, out: Path, config=None) -> None:
    plots = _plots_on(config)
    write_yaml(out / "params.yaml", params_document(result))
    write_json(out / "metrics.json", _metrics_document(result))
    hist = pd.DataFrame(result.history)
    write_parquet(out / "history.parquet", hist)
    write_parquet(out / "traces.parquet", result.traces)
    _plots(result, out, config)
    val = getattr(result, "validation", None)
    if plots:
        from pamid.io.plots import plot_convergence, plot_traces

        noise = getattr(getattr(config, "ga", None), "objective", "fitness") == "noise"
        ylabel = "fitness over the noise levels (ga.objective: noise)" if noise else "fitness"
        plot_convergence(hist, out / "convergence.png", title="GA convergence", ylabel=ylabel)
        for name, df in val["traces"].groupby("log", sort=False) if val else ():
            shown_df, units = plotted_pressures(result, df, name, config)
            plot_traces(
                shown_df,
                list(result.signals),
                units,
                out / f"fit_{name}.png",
                title=f"{name} (validation, not fitted): measured vs simulated",
            )
    trust = _uncertainty_section(result, out, plots)
    pol = ""
    if result.polish:
        on = (
            (f" on {result.polish['windows']} windows", " on the whole logs")
            if result.polish.get("windows")
            else ("", "")
        )
        pol = (
            f"Polish ({result.polish['method']}): fitness {result.polish['fitness_before']:.6g}{on[0]} -> "
            f"{result.polish['fitness_after']:.6g}{on[1]} in {result.polish['nfev']} evaluations."
        )
    text = [
        "# pamid identify",
        "",
        f"pamid {__version__}, {_dt.datetime.now().isoformat(timespec='seconds')}, seed {result.seed}",
        "",
        f"Fitness (eq. 20): **{result.fitness:.6g}** after {result.generations} generations, "
        f"{result.evaluations} evaluations, {result.elapsed_s:.1f} s. Stopped: {result.message}. {pol}",
        "",
        *(_step_line(result.step_check) if getattr(result, "step_check", None) else []),
        "## Parameters",
        "",
        _params_table(result),
        "",
        *_initial_table(result),
        "## Fit per log",
        "",
        _metrics_table(result),
        "",
        "## Train / validation",
        "",
        _split_table(result),
        "",
        *trust,
    ]
    if plots:
        text += ["![convergence](convergence.png)", ""]
        text += [f"![{n}](fit_{n}.png)" for n in [*result.metrics["logs"], *(val["logs"] if val else ())]]
    write_text(out / "summary.md", "\n".join(text) + "\n")


def control_columns(result) -> tuple[list[str], list[list[str]]]:
    """The per-scenario table of a control result: header and rows of text (the tracked
    angle's RMSE and max, the plant adapter's columns, the saturated percentage)."""
    tracked = getattr(result, "tracked", "theta1")
    unit = getattr(result, "unit", "deg")
    extra = getattr(getattr(result, "adapter", None), "summary_columns", ())
    header = [
        "scenario",
        f"{tracked} RMSE [{unit}]",
        f"{tracked} max [{unit}]",
        *(h for h, _, _ in extra),
        "saturated [%]",
    ]

    def fmt(v):
        return "-" if v is None else f"{v:.4g}"

    rows = []
    for name, m in result.metrics["scenarios"].items():
        cells = [fmt(m.get(key) if sub is None else m.get(key, {}).get(sub)) for _, key, sub in extra]
        rows.append(
            [
                name,
                fmt(m[tracked][f"rmse_{unit}"]),
                fmt(m[tracked][f"max_{unit}"]),
                *cells,
                f"{100 * m['saturation_fraction']:.1f}",
            ]
        )
    return header, rows


def _control_table(result) -> str:
    header, rows = control_columns(result)
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    lines += ["| " + " | ".join("" if c == "-" else c for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_control(
    result, out_dir, force: bool = False, title: str = "pamid control", inputs=(), plots: bool = True
) -> Path:
    """Write ``gains.yaml``, ``metrics.json``, ``traces.parquet``, one PNG per scenario and
    ``summary.md`` (plus ``history.parquet`` and ``convergence.png`` for a tuning result), as
    one set; ``plots=False`` (the config's ``plots: false``) leaves the PNGs out."""
    return publish_set(
        prepare_output_dir(out_dir, force),
        lambda out: _control_files(result, out, title, plots),
        command=title.removeprefix("pamid "),
        inputs=inputs,
    )


def _control_files(result, out: Path, title: str, plots: bool = True) -> None:
    if plots:
        from pamid.io.plots import plot_control, plot_convergence

    write_yaml(
        out / "gains.yaml",
        {
            "controller": result.controller,
            "fitness": float(result.cost),
            "gains": {k: float(v) for k, v in result.gains.items()},
        },
    )
    write_json(out / "metrics.json", result.metrics)
    write_parquet(out / "traces.parquet", result.traces)
    ad = getattr(result, "adapter", None)
    tracked = getattr(result, "tracked", "theta1")
    unit = getattr(result, "unit", "deg")
    for name, df in result.traces.groupby("scenario", sort=False) if plots else ():
        panels = ad.plot_panels(df) if ad is not None and ad.plot_panels is not None else []
        plot_control(
            df,
            out / f"control_{name}.png",
            title=f"{result.controller}: {name}",
            tracked=tracked,
            unit=unit,
            command=getattr(ad, "command", "u_cmd"),
            command_label=getattr(ad, "command_label", "u_cmd [-]"),
            panels=panels,
        )
    text = [
        f"# {title}",
        "",
        f"pamid {__version__}, {_dt.datetime.now().isoformat(timespec='seconds')}",
        "",
        f"Controller **{result.controller}**, gains: "
        + ", ".join(f"{k} = {v:.6g}" for k, v in result.gains.items())
        + ".",
        "",
        f"Fitness (weighted sum of {tracked} RMSEs, lower is better): **{result.cost:.6g} {unit}**",
        "",
    ]
    history = getattr(result, "history", None)
    if history is not None and len(history):
        hist = pd.DataFrame(history)
        write_parquet(out / "history.parquet", hist)
        if plots:
            plot_convergence(hist, out / "convergence.png", title=f"GA convergence (weighted {tracked} RMSE, {unit})")
        text += [
            f"GA: {result.generations} generations, {result.evaluations} evaluations, "
            f"{result.elapsed_s:.1f} s; stopped: {result.message}.",
            "",
            *(["![convergence](convergence.png)", ""] if plots else []),
        ]
    text += ["## Scenarios", "", _control_table(result), ""]
    if plots:
        text += [f"![{n}](control_{n}.png)" for n in result.metrics["scenarios"]]
    write_text(out / "summary.md", "\n".join(text) + "\n")


def write_assessment(assessment, extra: dict, out_dir, config=None, force: bool = False, inputs=()) -> Path:
    """Write what ``pamid assess`` finds: ``uncertainty.json``, ``metrics.json`` (fitness, residual
    tests, validation scores), ``correlation.png``, ``profiles.png`` and ``summary.md``, as one set."""
    return publish_set(
        prepare_output_dir(out_dir, force),
        lambda out: _assessment_files(assessment, extra, out, config),
        command="assess",
        inputs=inputs,
    )


def _assessment_files(assessment, extra: dict, out: Path, config) -> None:
    from types import SimpleNamespace

    units = {}
    if config is not None:
        fit = config.fitness_resolved()
        units = dict(fit.units)
    shim = SimpleNamespace(uncertainty=assessment, units=units, uncertainty_note="")
    lines = _uncertainty_section(shim, out, _plots_on(config))
    doc = {"fitness": extra.get("fitness"), "residual_tests": extra.get("residual_tests")}
    if extra.get("step_check"):
        doc["step_check"] = extra["step_check"]
    if extra.get("validation"):
        doc["validation"] = {k: v for k, v in extra["validation"].items() if k != "traces"}
    write_json(out / "metrics.json", doc)
    tests = extra.get("residual_tests") or {}
    text = [
        "# pamid assess",
        "",
        f"pamid {__version__}, {_dt.datetime.now().isoformat(timespec='seconds')}",
        "",
        f"Fitness (eq. 20): **{_fitness_text(float(extra.get('fitness', float('nan'))))}**",
        "",
        *(_step_line(extra["step_check"]) if extra.get("step_check") else []),
        *lines,
        "## Residual tests",
        "",
        "| log | residual tests |",
        "|---|---|",
    ]
    text += [f"| {n} | {'pass' if t['pass'] else 'fail'} |" for n, t in tests.items()]
    write_text(out / "summary.md", "\n".join(text) + "\n")

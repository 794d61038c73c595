"""Report figures: measured vs simulated traces, and GA convergence.

The figures are built with :class:`matplotlib.figure.Figure` directly (the Agg
renderer, no pyplot), so nothing is ever shown, no global figure is left open and
the process-wide matplotlib backend is not touched. Files are written atomically
with :func:`pamid.io.writers.save_figure`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pamid.io.writers import save_figure

__all__ = ["plot_traces", "plot_convergence", "plot_correlation", "plot_profiles", "rmse"]

_MEASURED = dict(color="black", lw=1.0, label="measured")
_SIMULATED = dict(color="tab:red", lw=1.0, ls="--", label="simulated")


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def rmse(measured: Any, simulated: Any) -> float:
    """Root-mean-square of ``simulated - measured`` over the samples where both are
    finite; NaN if there are none."""
    m = np.asarray(measured, dtype=float)
    s = np.asarray(simulated, dtype=float)
    ok = np.isfinite(m) & np.isfinite(s)
    if not ok.any():
        return float("nan")
    r = s[ok] - m[ok]
    return float(np.sqrt(np.mean(r * r)))


def _unit_of(units: Mapping[str, str] | Sequence[str] | None, i: int, signal: str) -> str:
    if units is None:
        return ""
    if isinstance(units, Mapping):
        return str(units.get(signal, ""))
    if isinstance(units, str):
        return units
    return str(units[i]) if i < len(units) else ""


def plot_traces(
    df: pd.DataFrame | Mapping[str, Any],
    signals: Sequence[str],
    units: Mapping[str, str] | Sequence[str] | None,
    path: str | os.PathLike[str],
    title: str | None = None,
) -> Path:
    """Plot measured vs simulated traces, one axes per signal, and save the figure.

    Parameters
    ----------
    df : DataFrame or mapping of columns
        Columns ``time_s`` and, for every signal ``s``, ``s_measured`` and
        ``s_simulated`` (in the user's units).
    signals : sequence of str
        The signals to plot, top to bottom.
    units : mapping signal -> unit, or sequence aligned with ``signals``
        Used in the y labels ``"{s} [{unit}]"`` and the RMSE in the titles.
    path : path
        The image file (``.png``; ``.pdf``/``.svg`` also work).
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        ``path``.
    """
    if isinstance(df, str) or not hasattr(df, "__getitem__"):
        raise TypeError("df must be a DataFrame or a mapping of columns")
    signals = [signals] if isinstance(signals, str) else list(signals)
    if not signals:
        raise ValueError("plot_traces needs at least one signal")
    cols = set(df.columns) if isinstance(df, pd.DataFrame) else set(df)
    needed = ["time_s"] + [f"{s}_{k}" for s in signals for k in ("measured", "simulated")]
    missing = [c for c in needed if c not in cols]
    if missing:
        raise ValueError(f"plot_traces: missing column(s) {missing}; have {sorted(cols)}")

    t = np.asarray(df["time_s"], dtype=float)
    n = len(signals)
    fig = _new_figure(9.0, 1.0 + 3.1 * n)
    grid = fig.subplots(2 * n, 1, sharex=True, squeeze=False, gridspec_kw={"height_ratios": [3, 1] * n})[:, 0]
    axes = grid[0::2]
    for ax, s in zip(grid[1::2], signals, strict=True):  # the residual panel under each signal
        r = np.asarray(df[f"{s}_simulated"], dtype=float) - np.asarray(df[f"{s}_measured"], dtype=float)
        ax.plot(t, r, color="tab:blue", lw=0.6)
        ax.axhline(0.0, color="black", lw=0.5)
        ax.set_ylabel("residual", fontsize="small")
        ax.grid(True, alpha=0.3)
    for i, (ax, s) in enumerate(zip(axes, signals, strict=True)):
        unit = _unit_of(units, i, s)
        m = np.asarray(df[f"{s}_measured"], dtype=float)
        y = np.asarray(df[f"{s}_simulated"], dtype=float)
        ax.plot(t, m, **_MEASURED)
        ax.plot(t, y, **_SIMULATED)
        e = rmse(m, y)
        rms = "n/a" if not np.isfinite(e) else f"{e:.4g}" + (f" {unit}" if unit else "")
        ax.set_title(f"{s}: RMSE {rms}", fontsize="medium", loc="left")
        ax.set_ylabel(f"{s} [{unit}]" if unit else s)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", frameon=False)
    grid[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def plot_correlation(matrix, names: Sequence[str], path: str | os.PathLike[str], title: str | None = None) -> Path:
    """The correlation matrix of the parameter estimate as a colour map (-1 blue to +1 red)."""
    c = np.asarray(matrix, dtype=float)
    n = len(names)
    fig = _new_figure(1.5 + 0.55 * n, 1.0 + 0.5 * n)
    ax = fig.subplots()
    im = ax.imshow(c, cmap="RdBu_r", vmin=-1, vmax=1)
    ax.set_xticks(range(n), names, rotation=60, fontsize="small")
    ax.set_yticks(range(n), names, fontsize="small")
    for i in range(n):
        for j in range(n):
            if np.isfinite(c[i, j]):
                ax.text(j, i, f"{c[i, j]:.2f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title(title or "correlation of the estimate", fontsize="medium")
    return save_figure(fig, path)


def plot_profiles(assessment, path: str | os.PathLike[str]) -> Path:
    """The profile of each free parameter (rise above the minimum, chi-square units) with the
    95 % threshold and the value."""
    CHI2_95 = assessment.threshold
    names = list(assessment.profiles)
    cols = min(3, max(1, len(names)))
    rows = (len(names) + cols - 1) // cols
    fig = _new_figure(3.3 * cols, 2.5 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for ax, name in zip(axes, names, strict=False):
        pr = assessment.profiles[name]
        x = np.asarray(pr["values"], dtype=float)
        y = np.asarray([np.nan if v is None else v for v in pr["delta"]], dtype=float)
        ax.plot(x, y, "o-", color="tab:blue", ms=3, lw=1)
        ax.axhline(CHI2_95, color="tab:red", lw=0.8, ls="--")
        i = assessment.names.index(name)
        ax.axvline(assessment.values[i], color="black", lw=0.6)
        finite = y[np.isfinite(y)]
        if finite.size:
            ax.set_ylim(0, max(2 * CHI2_95, min(float(finite.max()), 10 * CHI2_95)) * 1.05)
        ax.set_title(f"{name} [{assessment.units[i]}]", fontsize="small", loc="left")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    fig.suptitle("profile likelihoods (rise above the minimum; dashed: 95 %)", fontsize="medium")
    return save_figure(fig, path)


def _history_columns(history: pd.DataFrame | Mapping[str, Sequence[float]]) -> dict[str, np.ndarray]:
    if isinstance(history, pd.DataFrame):
        data = {str(c): history[c].to_numpy(dtype=float, na_value=np.nan) for c in history.columns}
    elif isinstance(history, Mapping):
        data = {str(k): np.asarray(v, dtype=float).ravel() for k, v in history.items()}
    else:
        raise TypeError("history must be a DataFrame or a mapping of lists")
    if "best" not in data:
        raise ValueError(f"plot_convergence: history needs a 'best' column; have {sorted(data)}")
    n = len(data["best"])
    for k, v in data.items():
        if len(v) != n:
            raise ValueError(f"plot_convergence: column {k!r} has {len(v)} values, 'best' has {n}")
    if "generation" not in data:
        data["generation"] = np.arange(n, dtype=float)
    return data


def plot_convergence(
    history: pd.DataFrame | Mapping[str, Sequence[float]],
    path: str | os.PathLike[str],
    title: str | None = None,
    ylabel: str = "fitness",
) -> Path:
    """Plot the best and mean fitness (with a +-std band) against the generation; ``ylabel``
    names what the search ranked by.

    ``history`` has the columns ``generation``, ``best``, ``mean`` and ``std``
    (``mean``/``std``/``generation`` are optional). Non-finite values (failed
    generations) are left out. The y axis is logarithmic if every plotted value is
    positive. Returns ``path``.
    """
    h = _history_columns(history)
    g = h["generation"]
    best = h["best"]
    mean = h.get("mean")
    std = h.get("std")

    shown = [best[np.isfinite(best)]]
    if mean is not None:
        shown.append(mean[np.isfinite(mean)])
    values = np.concatenate(shown) if shown else np.array([])
    log_y = values.size > 0 and bool(np.all(values > 0))

    fig = _new_figure(7.0, 4.0)
    ax = fig.subplots()
    ok = np.isfinite(g) & np.isfinite(best)
    ax.plot(g[ok], best[ok], color="tab:blue", lw=1.5, label="best")
    if mean is not None:
        okm = np.isfinite(g) & np.isfinite(mean)
        ax.plot(g[okm], mean[okm], color="tab:orange", lw=1.0, label="mean")
        if std is not None:
            oks = okm & np.isfinite(std)
            lo = mean[oks] - np.abs(std[oks])
            hi = mean[oks] + np.abs(std[oks])
            if log_y:
                lo = np.maximum(lo, 0.5 * float(values.min()))
            ax.fill_between(g[oks], lo, hi, color="tab:orange", alpha=0.2, lw=0, label="mean ± std")
    if log_y:
        ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    if values.size:
        ax.legend(loc="upper right", fontsize="small", frameon=False)
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def plot_control(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    title: str | None = None,
    *,
    tracked: str = "theta1",
    unit: str = "deg",
    command: str = "u_cmd",
    command_label: str = "u_cmd [-]",
    panels: Sequence[tuple[str, Sequence[tuple[str, str]]]] = (),
) -> Path:
    """Closed-loop traces of one scenario: the tracked angle vs its reference, the error, the
    command, the plant's extra panels (the arm: theta2 when it moves; the joint: the pressures),
    and the end-effector path against a desired circle when the frame has one.

    ``df`` holds the columns written by ``pamid control``: ``time_s``, ``{tracked}_ref_{unit}``,
    ``{tracked}_{unit}`` (``unit``: the tracked state's report unit, deg for an angle),
    ``command``, each panel's columns, and for a path ``x_ref_mm``,
    ``y_ref_mm``, ``x_mm``, ``y_mm``. ``panels`` is ``[(ylabel, [(column, label), ...]), ...]``
    (the first line of a panel black, the others coloured and dashed). Returns ``path``.
    """
    t = np.asarray(df["time_s"], dtype=float)
    path_columns = ("x_ref_mm", "y_ref_mm", "x_mm", "y_mm")
    circle = all(c in df.columns for c in path_columns) and f"{tracked}_{unit}" not in path_columns
    panels = list(panels)
    rows = 3 + len(panels)
    fig = _new_figure(12 if circle else 9, 2.2 * rows)
    fig.set_layout_engine("constrained")
    gs = fig.add_gridspec(rows, 2 if circle else 1, width_ratios=[2, 1] if circle else None)
    axes = [fig.add_subplot(gs[i, 0]) for i in range(rows)]
    ref, ang = f"{tracked}_ref_{unit}", f"{tracked}_{unit}"
    e = np.asarray(df[ang]) - np.asarray(df[ref])
    axes[0].plot(t, df[ref], color="black", lw=1.0, label="reference")
    axes[0].plot(t, df[ang], color="tab:red", lw=1.0, ls="--", label=tracked)
    axes[0].set_ylabel(f"{tracked} [{unit}]")
    axes[0].legend(loc="upper right", fontsize=8, frameon=False)
    axes[1].plot(t, e, color="tab:blue", lw=0.8)
    axes[1].set_ylabel(f"error [{unit}]")
    axes[1].set_title(
        f"{tracked} RMSE {np.sqrt(np.nanmean(e**2)):.4g} {unit}, max {np.nanmax(np.abs(e)):.4g} {unit}",
        fontsize=9,
        loc="left",
    )
    axes[2].plot(t, df[command], color="tab:green", lw=0.8)
    axes[2].set_ylabel(command_label)
    colours = ("tab:red", "tab:blue", "tab:orange", "tab:purple", "tab:green")
    for ax, (ylabel, lines) in zip(axes[3:], panels, strict=True):
        for j, (column, label) in enumerate(lines):
            style: dict[str, Any] = (
                dict(color="black", lw=1.0) if j == 0 else dict(color=colours[(j - 1) % len(colours)], lw=1.0, ls="--")
            )
            ax.plot(t, df[column], label=label, **style)
        ax.set_ylabel(ylabel)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=8, frameon=False)
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    if circle:
        ax = fig.add_subplot(gs[:, 1])
        ax.plot(df["x_ref_mm"], df["y_ref_mm"], color="black", lw=1.0, label="desired")
        ax.plot(df["x_mm"], df["y_mm"], color="tab:red", lw=1.0, ls="--", label="actual")
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.legend(fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)

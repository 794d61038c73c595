"""Validation on real measurements (../shared/data, not part of the repository).

    python benchmarks/validation.py [--out benchmarks/validation.json] [--plots docs/img]
    python benchmarks/validation.py --params RUN/params.yaml   # score another elbow fit

1. The LAAS elbow: pamid's pressure-regulated joint with configs/laas-elbow.params.yaml,
   simulated from the commands alone on every shared run (window: 2 s before the first
   non-zero command to 5 s after the last change), against the authors' linear model
   H(s) = 207.1 / (s^3 + 10.73 s^2 + 84.23 s + 366) from the differential pressure
   command (bar) to the angle (rad), with its constant offset fitted by least squares on
   the same window. Runs used for fitting are marked.
2. The cascaded tanks: estimation-record RMSE of configs/cascaded-tanks.params.yaml; a
   cross-validation (the GA of configs/cascaded-tanks.yaml on the first half of the
   estimation record only, scored on the second half of the simulation from t = 0); and
   the simulated output on test_input.csv (the test output is withheld by the benchmark).

Prints a Markdown table for docs/validation.md and writes the numbers to a JSON file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import signal

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
ELBOW_CFG = ROOT / "configs" / "laas-elbow.yaml"
TANKS_CFG = ROOT / "configs" / "cascaded-tanks.yaml"

H_NUM = [207.1]
H_DEN = [1.0, 10.73, 84.23, 366.0]


def activity_window(path: Path, before: float = 2.0, after: float = 5.0) -> tuple[float, float]:
    """[start, end] (s) around the commanded excitation of one elbow run."""
    d = pd.read_csv(path)
    t = d["time_s"].to_numpy()
    cmd = d[["p1_cmd_bar", "p2_cmd_bar"]].to_numpy()
    active = np.flatnonzero(np.any(cmd != 0, axis=1))
    changes = np.flatnonzero(np.any(np.diff(cmd, axis=0) != 0, axis=1)) + 1
    start = max(t[0], t[active[0]] - before)
    end = min(t[-1], t[changes[-1]] + after)
    return float(start), float(end)


def linear_model_rmse(time: np.ndarray, dp_bar: np.ndarray, theta: np.ndarray) -> tuple[float, np.ndarray]:
    """RMSE (rad) of the authors' H(s) on one window, zero initial state, offset fitted."""
    t = np.arange(len(time)) * float(np.median(np.diff(time)))  # the loader's uniform grid
    _, y, _ = signal.lsim((H_NUM, H_DEN), dp_bar, t, interp=False)
    offset = float(np.mean(theta - y))
    sim = y + offset
    return float(np.sqrt(np.mean((sim - theta) ** 2))), sim


def elbow(plots: Path | None, params: Path | None = None) -> list[dict]:
    from pamid import api
    from pamid.config import load_identify_config

    cfg = load_identify_config(ELBOW_CFG)
    params = params or ROOT / "configs" / "laas-elbow.params.yaml"
    fitted = {e.log.name: e for e in cfg.experiments}
    rows = []
    for path in sorted((DATA / "laas-elbow").glob("*.csv")):
        win = activity_window(path)
        used = path.name in fitted
        exp = cfg.experiments[0].model_copy(update={"log": path, "name": path.stem, "window": win})
        one = cfg.model_copy(update={"experiments": [exp]})
        res = api.simulate(one, params)
        tr = res.traces
        theta = tr["theta_measured"].to_numpy()
        d = pd.read_csv(path)
        t = tr["time_s"].to_numpy()
        # the differential command on the (resampled) window, zero-order hold as logged
        idx = np.clip(np.searchsorted(d["time_s"].to_numpy(), t, side="right") - 1, 0, len(d) - 1)
        dp = (d["p1_cmd_bar"] - d["p2_cmd_bar"]).to_numpy()[idx]
        lin, lin_sim = linear_model_rmse(t, dp, theta)
        rows.append(
            {
                "run": path.stem,
                "used_for_fit": used,
                "window_s": [round(win[0], 2), round(win[1], 2)],
                "duration_s": round(win[1] - win[0], 1),
                "pamid_rmse_rad": res.rmse["theta"],
                "linear_rmse_rad": lin,
                "status": res.metrics["logs"][path.stem]["status"],
            }
        )
        if plots is not None:
            _plot_elbow(
                plots / f"elbow_{path.stem}.png",
                t,
                theta,
                tr["theta_simulated"].to_numpy(),
                lin_sim,
                path.stem,
                res.rmse["theta"],
                lin,
            )
    return rows


def _plot_elbow(path, t, meas, sim, lin, name, e_pamid, e_lin):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.2), constrained_layout=True)
    ax.plot(t, meas, "k-", lw=1.0, label="measured")
    ax.plot(t, sim, "C3--", lw=1.0, label=f"pamid joint model ({e_pamid:.4f} rad)")
    ax.plot(t, lin, "C0:", lw=1.0, label=f"authors' H(s) ({e_lin:.3f} rad)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("theta [rad]")
    ax.set_title(name, loc="left", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", frameon=False, loc="best")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tanks(plots: Path | None) -> dict:
    from pamid import api
    from pamid.config import load_identify_config

    cfg = load_identify_config(TANKS_CFG)
    params = ROOT / "configs" / "cascaded-tanks.params.yaml"
    est = api.simulate(cfg, params)
    out = {"estimation_rmse_V": est.rmse["y"]}
    # cross-validation: fit on the first half only, score the second half of the simulation
    t0 = time.perf_counter()
    exp = cfg.experiments[0].model_copy(update={"window": (0.0, 2044.0)})
    half = cfg.model_copy(update={"experiments": [exp]})
    fit = api.identify(half)
    full = api.simulate(cfg, fit.params)
    tr = full.traces
    second = tr["time_s"].to_numpy() > 2044.0
    e2 = tr["y_measured"].to_numpy()[second] - tr["y_simulated"].to_numpy()[second]
    out.update(
        {
            "cv_fit_half_rmse_V": fit.rmse["y"],
            "cv_second_half_rmse_V": float(np.sqrt(np.mean(e2**2))),
            "cv_time_s": time.perf_counter() - t0,
        }
    )
    test = api.simulate(cfg, params, log=DATA / "cascaded-tanks" / "test_input.csv")
    ts = test.traces
    out["test_output_range_V"] = [float(ts["y_simulated"].min()), float(ts["y_simulated"].max())]
    if plots is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), constrained_layout=True)
        et = est.traces
        axes[0].plot(et["time_s"], et["y_measured"], "k-", lw=1.0, label="measured")
        axes[0].plot(et["time_s"], et["y_simulated"], "C3--", lw=1.0, label=f"simulated ({est.rmse['y']:.3f} V)")
        axes[0].plot(
            tr["time_s"],
            tr["y_simulated"],
            "C2:",
            lw=1.0,
            label=f"fitted on the first half ({out['cv_second_half_rmse_V']:.3f} V on the second)",
        )
        axes[0].axvline(2044.0, color="0.6", lw=0.8)
        axes[0].set_title("estimation record", loc="left", fontsize="medium")
        axes[1].plot(ts["time_s"], ts["y_simulated"], "C3-", lw=1.0, label="simulated from test_input.csv")
        axes[1].set_title("test record (output withheld by the benchmark)", loc="left", fontsize="medium")
        for ax in axes:
            ax.set_ylabel("y [V]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small", frameon=False, loc="upper left")
        axes[1].set_xlabel("time [s]")
        plots.mkdir(parents=True, exist_ok=True)
        fig.savefig(plots / "tanks.png", dpi=110)
        plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="default benchmarks/validation.json (not with --params)")
    ap.add_argument(
        "--params",
        type=Path,
        default=None,
        help="score this params.yaml of the elbow (e.g. a fit from scratch) instead of the committed one; "
        "implies --only elbow, and writes no JSON unless --out is given",
    )
    ap.add_argument("--plots", type=Path, default=None, help="folder for the figures (e.g. docs/img)")
    ap.add_argument("--only", choices=("elbow", "tanks"), default=None, help="validate one of the two (default: both)")
    args = ap.parse_args(argv)
    if args.params is not None:
        args.only = "elbow"
    if args.out is None and args.params is None:
        args.out = ROOT / "benchmarks" / "validation.json"
    if not DATA.is_dir():
        print(f"shared data not found at {DATA}: nothing to validate", file=sys.stderr)
        return 2
    # a part not rerun keeps its figures from the file
    doc = json.loads(args.out.read_text()) if args.out is not None and args.out.is_file() else {}
    if args.only in (None, "elbow"):
        rows = elbow(args.plots, args.params)
        held = [r for r in rows if not r["used_for_fit"]]
        print("| run | fit? | window [s] | pamid RMSE [rad] | H(s) RMSE [rad] |")
        print("|---|---|---|---|---|")
        for r in rows:
            print(
                f"| {r['run']} | {'fit' if r['used_for_fit'] else 'held out'} | {r['window_s'][0]:.1f}-"
                f"{r['window_s'][1]:.1f} | {r['pamid_rmse_rad']:.4f} | {r['linear_rmse_rad']:.3f} |"
            )
        errs = np.array([r["pamid_rmse_rad"] for r in held])
        med = float(np.median(errs))
        worst = max(held, key=lambda r: r["pamid_rmse_rad"])
        print(
            f"\nheld-out runs: {len(held)}; pamid median {med:.4f} rad, mean {errs.mean():.4f}, "
            f"{int((errs <= 0.03).sum())} of {len(held)} at or below 0.03 rad, worst {worst['pamid_rmse_rad']:.4f} "
            f"({worst['run']}); H(s) median {np.median([r['linear_rmse_rad'] for r in held]):.3f} rad"
        )
        doc.update({"elbow": rows, "elbow_held_out_median_rad": med, "elbow_held_out_mean_rad": float(errs.mean())})
    if args.only in (None, "tanks"):
        tk = tanks(args.plots)
        print(
            f"\ncascaded tanks: estimation RMSE {tk['estimation_rmse_V']:.4f} V; cross-validation: fit on the "
            f"first half {tk['cv_fit_half_rmse_V']:.4f} V, second half {tk['cv_second_half_rmse_V']:.4f} V "
            f"({tk['cv_time_s']:.0f} s)"
        )
        doc["tanks"] = tk
    if args.out is not None:
        args.out.write_text(json.dumps(doc, indent=1))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

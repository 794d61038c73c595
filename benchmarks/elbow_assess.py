"""How well the LAAS elbow's committed fit is determined (../shared/data, not part of the repository).

    python benchmarks/elbow_assess.py [--out FILE] [--no-profiles]

``pamid assess configs/laas-elbow.yaml --params configs/laas-elbow.params.yaml`` with the
shared runs not used for fitting as validation logs (each on the window of
benchmarks/validation.py: 2 s before the first command to 5 s after the last change): the
parameters' standard deviations, covariance and profile 95 % intervals, the strongest
correlations, the undetermined directions, and the residual tests (whiteness, independence
from the commands) on the four training runs and on the held-out ones. Prints Markdown
tables for docs/uncertainty.md and writes the numbers to a JSON file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from validation import DATA, ELBOW_CFG, activity_window  # noqa: E402

PARAMS = ROOT / "configs" / "laas-elbow.params.yaml"


def run(profiles: bool = True) -> dict:
    from pamid import api
    from pamid.config import load_identify_config

    cfg = load_identify_config(ELBOW_CFG)
    fitted = {e.log.name for e in cfg.experiments}
    held = [
        cfg.experiments[0].model_copy(update={"log": p, "name": p.stem, "window": activity_window(p)})
        for p in sorted((DATA / "laas-elbow").glob("*.csv"))
        if p.name not in fitted
    ]
    cfg = cfg.model_copy(update={"validation": held})
    t0 = time.perf_counter()
    a, extra = api.assess(cfg, PARAMS, profiles=profiles)
    doc = a.document()
    names = list(a.names)
    pairs = sorted(
        (
            (abs(a.correlation[i, k]), names[i], names[k], float(a.correlation[i, k]))
            for i in range(len(names))
            for k in range(i + 1, len(names))
        ),
        reverse=True,
    )
    return {
        "elapsed_s": time.perf_counter() - t0,
        "evaluations": a.evaluations,
        "fitness": extra["fitness"],
        "sigma": a.sigma,
        "uncertainty": doc,
        "weak": [n for n, w in zip(names, a.weak, strict=True) if w],
        "notes": a.notes(),
        "strongest_correlations": [{"pair": [p, q], "r": r} for _, p, q, r in pairs[:8]],
        "residual_tests": {
            "train": _tests(extra["residual_tests"]),
            "held_out": _tests(extra["validation"]["residual_tests"]),
        },
        "held_out_rmse_rad": {n: m["rmse"]["theta"] for n, m in extra["validation"]["logs"].items()},
    }


def _tests(tests: dict) -> dict:
    """Per log: the whiteness and independence verdicts, the lag-1 autocorrelation and the
    largest cross-correlation with a command."""
    out = {}
    for name, t in tests.items():
        s = t["signals"]["theta"]
        cross = [abs(v) for c in s["cross_correlation"].values() for v in c]
        out[name] = {
            "whiteness_pass": s["whiteness_pass"],
            "independence_pass": s["independence_pass"],
            "rho1": s["autocorrelation"][0] if s["autocorrelation"] else None,
            "max_cross": max(cross) if cross else None,
            "band": t["band"],
        }
    return out


def markdown(res: dict) -> str:
    u = res["uncertainty"]
    lines = ["| parameter | value | std | 95 % interval | profile 95 % | determined |", "|---|---|---|---|---|---|"]
    for n, d in u["parameters"].items():
        std = "inf" if d["std"] is None else f"{d['std']:.3g}"
        ci = f"[{d['ci95'][0]:.4g}, {d['ci95'][1]:.4g}]"
        pci = "-" if d["profile_ci95"] is None else f"[{d['profile_ci95'][0]:.4g}, {d['profile_ci95'][1]:.4g}]"
        det = ("weakly" if n in res["weak"] else "yes") if d["determined"] else "no"
        lines.append(f"| {n} | {d['value']:.5g} | {std} | {ci} | {pci} | {det} |")
    lines += ["", "| pair | correlation |", "|---|---|"]
    lines += [f"| {c['pair'][0]} - {c['pair'][1]} | {c['r']:+.3f} |" for c in res["strongest_correlations"]]
    lines += [
        "",
        "| split | run | whiteness | independence | lag-1 autocorrelation | largest cross-correlation |",
        "|---|---|---|---|---|---|",
    ]
    for split in ("train", "held_out"):
        for n, t in res["residual_tests"][split].items():
            lines.append(
                f"| {split.replace('_', '-')} | {n} | {'pass' if t['whiteness_pass'] else 'fail'} | "
                f"{'pass' if t['independence_pass'] else 'fail'} | {t['rho1']:.3f} | {t['max_cross']:.3f} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-profiles", action="store_true")
    args = ap.parse_args()
    if not (DATA / "laas-elbow").is_dir():
        sys.exit(f"shared measurements not found at {DATA}")
    res = run(profiles=not args.no_profiles)
    print(markdown(res))
    print()
    for note in res["notes"]:
        print(f"- {note}")
    print(f"\n{res['evaluations']} candidates, {res['elapsed_s']:.0f} s")
    if args.out:
        args.out.write_text(json.dumps(res, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()

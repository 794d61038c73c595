"""Every shipped config's result at full precision, as one JSON object.

    python benchmarks/shipped.py [--out FILE] [--skip laas-elbow,...]

Runs each config of configs/ through the library API (no files written) and prints the
numbers a refactor must keep bit for bit: fitness, parameters and cost with ``repr``
precision, the paper GA's first 100 generations, and a SHA-256 of the synthetic logs that
``pamid synth`` makes. Compare two runs (two commits) with ``diff``. The real-data configs
(laas-elbow, cascaded-tanks) read ../shared/data and are skipped where it is absent.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def _identify(name, **overrides):
    import pamid

    r = pamid.identify(CONFIGS / f"{name}.yaml", overrides=overrides or None)
    return {
        "fitness": repr(float(r.fitness)),
        "params": {k: repr(v) for k, v in r.params.items()},
        "generations": int(r.generations),
        "evaluations": int(r.evaluations),
    }


def _control(name):
    from pamid.api import control

    r = control(CONFIGS / f"{name}.yaml")
    return {"cost": repr(float(r.cost))}


def _tune(name):
    from pamid.api import tune_controller

    r = tune_controller(CONFIGS / f"{name}.yaml")
    return {"cost": repr(float(r.cost)), "gains": {k: repr(v) for k, v in r.gains.items()}}


def _synth(name):
    from pamid.api import synth

    with tempfile.TemporaryDirectory() as d:
        paths = synth(CONFIGS / f"{name}.yaml", out_dir=d)
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


JOBS = {
    "quickstart": lambda: _identify("quickstart"),
    "fast": lambda: _identify("fast"),
    "paper-100": lambda: _identify("paper", ga={"generations": 100}),
    "tune-quick": lambda: _tune("tune-quick"),
    "tune-pid": lambda: _tune("tune-pid"),
    "hosmc-paper": lambda: _control("hosmc-paper"),
    "circle": lambda: _control("circle"),
    "synth-sample": lambda: _synth("synth-sample"),
    "cascaded-tanks": lambda: _identify("cascaded-tanks"),
    "laas-elbow": lambda: _identify("laas-elbow"),
}

NEEDS_SHARED = {"cascaded-tanks", "laas-elbow"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write the JSON here too")
    ap.add_argument("--skip", default="", help="comma-separated job names to leave out")
    ap.add_argument("--only", default="", help="comma-separated job names to run")
    args = ap.parse_args()
    skip = {s for s in args.skip.split(",") if s}
    only = {s for s in args.only.split(",") if s}
    shared = (ROOT.parent / "shared" / "data").is_dir()
    out = {}
    for name, job in JOBS.items():
        if name in skip or (only and name not in only):
            continue
        if name in NEEDS_SHARED and not shared:
            out[name] = {"skipped": "../shared/data is absent"}
            continue
        t0 = time.perf_counter()
        out[name] = job()
        out[name]["seconds"] = round(time.perf_counter() - t0, 1)
        print(f"{name}: {json.dumps(out[name])}", file=sys.stderr, flush=True)
    text = json.dumps(out, indent=1, sort_keys=True)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

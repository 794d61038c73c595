"""Peak memory and time of ``pamid identify`` on oversized logs: refused early, or within a budget.

    python benchmarks/bounded_logs.py [--rows 10000000] [--header-mb 300] [--fit-rows 100000]

Writes into a temporary folder (removed afterwards):

* a CSV of ``--rows`` rows in the shipped sample's columns (the short sample repeated, time
  increasing at 10 ms), which a default install refuses (``MAX_ROWS``);
* a CSV whose header row is ``--header-mb`` MB of column names (refused, ``MAX_HEADER_BYTES``);
* the same long CSV as Parquet;
* a CSV of ``--fit-rows`` rows that is identified (a GA of 4 x 1, no polish), to measure the
  memory a long log takes per row.

Each case runs ``pamid identify`` in a child process and prints its exit code, wall time and
peak RSS (the child's own, from ``wait4``), with the first line of its error output.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _long_frame(rows: int) -> pd.DataFrame:
    base = pd.read_csv(ROOT / "data" / "sample_short.csv")
    reps = -(-rows // len(base))
    df = pd.concat([base] * reps, ignore_index=True).iloc[:rows].copy()
    df["time_s"] = np.arange(rows) * 0.01
    return df


def _config(d: Path, log: Path, name: str) -> Path:
    cfg = yaml.safe_load((ROOT / "configs" / "quickstart.yaml").read_text())
    cfg["experiments"] = [{"name": "long", "log": str(log), "configuration": "short"}]
    cfg["ga"] = {"population": 4, "generations": 1, "polish": {"enabled": False}}
    cfg.setdefault("simulator", {})["step_check"] = "check"  # no re-optimisation: the memory, not a fit
    cfg["output_dir"] = str(d / f"out-{name}")
    p = d / f"{name}.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def _run(cfg: Path) -> tuple[int, float, float, str]:
    """Exit code, wall time (s), the child's own peak RSS (MiB, ``wait4``) and its first
    stderr line."""
    err = cfg.with_suffix(".err")
    t0 = time.perf_counter()
    with open(err, "w") as fh:
        proc = subprocess.Popen(
            [sys.executable, "-m", "pamid", "identify", str(cfg), "--quiet"], stdout=subprocess.DEVNULL, stderr=fh
        )
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    line = (err.read_text().strip().splitlines() or ["(no output)"])[0][:160]
    return proc.returncode, wall, usage.ru_maxrss / 1024, line


def _make(d: Path, rows: int, header_mb: int, fit_rows: int) -> None:
    """Write the cases' files into ``d`` (run in a child process, so that the measuring
    process stays small: a child starts with its parent's pages counted)."""
    _long_frame(fit_rows).to_csv(d / "fit.csv", index=False, float_format="%.6f")
    with open(d / "header.csv", "w") as fh:
        n = 0
        while fh.tell() < header_mb * 1_000_000:
            fh.write(",".join(f"c{i}" for i in range(n, n + 100_000)) + ",")
            n += 100_000
        fh.write("time_s\n0,1\n")
    frame = _long_frame(rows)
    frame.to_csv(d / "long.csv", index=False, float_format="%.6f")
    frame.to_parquet(d / "long.parquet")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=10_000_000)
    ap.add_argument("--header-mb", type=int, default=300)
    ap.add_argument("--fit-rows", type=int, default=100_000)
    ap.add_argument("--make", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.make is not None:
        _make(args.make, args.rows, args.header_mb, args.fit_rows)
        return
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        subprocess.run(
            [sys.executable, __file__, "--make", tmp, "--rows", str(args.rows), "--header-mb", str(args.header_mb)]
            + ["--fit-rows", str(args.fit_rows)],
            check=True,
        )
        cases = [
            (f"{args.fit_rows:,}-row CSV, identified", "fit", d / "fit.csv"),
            (f"{args.header_mb} MB header row", "header", d / "header.csv"),
            (f"{args.rows:,}-row Parquet", "pq", d / "long.parquet"),
            (f"{args.rows:,}-row CSV", "csv", d / "long.csv"),
        ]
        print(f"{'case':34} {'file MB':>8} {'exit':>4} {'wall s':>7} {'peak MiB':>9}  first line")
        for label, name, path in cases:
            code, wall, peak, line = _run(_config(d, path, name))
            size = path.stat().st_size / 1e6
            print(f"{label:34} {size:8.0f} {code:4d} {wall:7.1f} {peak:9.0f}  {line}", flush=True)


if __name__ == "__main__":
    main()

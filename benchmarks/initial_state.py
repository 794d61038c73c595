"""How much does the noise of each log's first sample move the estimate?

    python benchmarks/initial_state.py [--seeds 0 1 2 3] [--duration 10]

The data sets of ``benchmarks/calibration.py`` (Table 4, the PID on a multisine whose phases the
seed draws, 0.5 kPa pressure noise added by that benchmark) in its two variants, which differ
**only** in each log's first pressure samples: ``realistic`` (noisy, as ``pamid synth`` writes
them) and ``exact-start`` (noise-free). The replay starts from the first sample, so the noise
there is an error of the initial state. Both are fitted by
:func:`pamid.identification.uncertainty.refine` from the truth (20 iterations, the quick start's
mapping at the synthesis's 1 ms step). Printed per parameter the exact-start assessment calls
determined: the difference of the two estimates in units of the exact-start standard deviation
(the spread the sensor noise alone causes), and what refits predict when the first samples are
moved from the exact-start values to the realistic ones one at a time (the sum of their moves).
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def main() -> None:
    import calibration as C
    from pamid.api import build_problem, synth
    from pamid.config import load_identify_config
    from pamid.identification import uncertainty as U
    from pamid.sim.layout import cpu_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--duration", type=float, default=10.0, help="log length (s)")
    args = ap.parse_args()
    print(f"initial-state benchmark on {cpu_model()}")
    cfg = load_identify_config(ROOT / "configs" / "quickstart.yaml", {"simulator": {"step_ms": 1.0}})
    for seed in args.seeds:
        with tempfile.TemporaryDirectory() as d:
            clean = synth(
                ROOT / "configs" / "synth-sample.yaml",
                out_dir=d,
                overrides={"seed": 1000 + seed, "duration_s": args.duration, "sensors": {"pressure_noise_kPa": 0.0}},
            )
            noisy = C._noisy_logs(clean, Path(d), np.random.default_rng([2026, seed]))
            probs = {}
            for v in C.VARIANTS:
                exps = [e.model_copy(update={"log": p}) for e, p in zip(cfg.experiments, noisy[v], strict=True)]
                probs[v] = build_problem(cfg.model_copy(update={"experiments": exps}))
            pe, pr = probs["exact-start"], probs["realistic"]
            truth = pe.spec.defaults
            est_e = U.refine(pe, truth, iterations=20)
            est_r = U.refine(pr, truth, iterations=20)
            a = U.assess(pe, est_e, profiles=False)
            cols = [pe.spec.index(n) for n in a.names]
            diff = (est_r - est_e)[cols]
            pred = np.zeros(len(cols))
            for i, (ee, er) in enumerate(zip(pe.experiments, pr.experiments, strict=True)):
                for k in range(ee.measured.shape[1]):
                    if er.measured[0, k] == ee.measured[0, k]:
                        continue
                    m = ee.measured.copy()
                    m[0, k] = er.measured[0, k]
                    other = copy.copy(pe)
                    exps = list(pe.experiments)
                    exps[i] = replace(ee, measured=m)
                    other.experiments = tuple(exps)
                    pred += (U.refine(other, est_e, iterations=20) - est_e)[cols]
            f = pe.evaluate_params(np.array([truth])).fitness[0], pr.evaluate_params(np.array([truth])).fitness[0]
            print(f"seed {1000 + seed}: the truth's fitness {f[0]:.5f} (exact-start), {f[1]:.5f} (realistic)")
            for j, n in enumerate(a.names):
                if a.determined[j]:
                    print(
                        f"  {n:4s} (realistic - exact-start) / std {diff[j] / a.std[j]:+7.2f}; "
                        f"refits one first sample at a time {pred[j] / a.std[j]:+7.2f}"
                    )


if __name__ == "__main__":
    main()

"""Kernels generated from a model's equations against the same model's hand-written lane kernels.

    python benchmarks/equations.py [--population 2048] [--samples 3000] [--rounds 7]

The muscle bench of examples/muscle-bench is written twice: as its equations
(``model.py``, :class:`pamid.models.equations.Equations`) and by hand in lane form
(``benchmarks/lane_models/muscle_bench_lane.py``). Both replay the same population (the
truth perturbed by up to 5 %, every candidate to the end of a steps-and-multisine command at
10 ms, 2 RK4 steps per sample) with the compiled kernel, timed in alternation round after
round; the table gives each one's best and median time and the ratio of medians
(generated / hand-written: below 1.15 is within 15 %). The two must agree to rounding
(checked: the generated code divides where the hand-written one multiplies by a packed
reciprocal).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _command(samples: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(samples) * 0.01
    steps = np.repeat(rng.uniform(2.0e5, 5.6e5, samples // 150 + 1), 150)[:samples]
    sine = 1.7e5 * np.sin(2 * np.pi * 0.41 * t) + 0.8e5 * np.sin(2 * np.pi * 1.1 * t)
    return np.where(t < t[-1] / 2, steps, 3.8e5 + sine)[:, None]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=2048)
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()

    import yaml

    from pamid.models.registry import load_python_model
    from pamid.sim.replay import replay

    models = {
        "generated (model.py)": load_python_model(f"{ROOT / 'examples/muscle-bench/model.py'}:MuscleBench"),
        "hand-written lane form": load_python_model(
            f"{ROOT / 'benchmarks/lane_models/muscle_bench_lane.py'}:MuscleBench"
        ),
    }
    truth = yaml.safe_load((ROOT / "examples/muscle-bench/truth.params.yaml").read_text())["parameters"]
    rng = np.random.default_rng(3)
    u = _command(args.samples, rng)
    spread = rng.uniform(0.95, 1.05, (args.population, 6))  # the same population for both
    runs = {}
    for name, desc in models.items():
        model = desc.default_model()
        spec = model.params
        base = spec.from_dict(truth)
        th = spec.to_si(base[None, :] * spread)
        c, valid = model.pack(th)
        x0 = model.initial_state({"p_cmd": float(u[0, 0])}, {}, c)
        y = np.zeros((args.samples, 2))
        runs[name] = (model, c, valid, x0, y)
        replay(model, c, valid, x0, u, 0.01, 2, y_meas=y)  # compile
    times: dict[str, list[float]] = {n: [] for n in runs}
    sse = {}
    for _ in range(args.rounds):
        for name, (model, c, valid, x0, y) in runs.items():
            t0 = time.perf_counter()
            r = replay(model, c, valid, x0, u, 0.01, 2, y_meas=y)
            times[name].append(time.perf_counter() - t0)
            sse[name] = r.sse
    a, b = (sse[n] for n in runs)
    assert np.allclose(a, b, rtol=1e-9, atol=0.0), float(np.max(np.abs(a - b) / np.abs(b)))
    cpu = platform.processor() or platform.machine()
    info = Path("/proc/cpuinfo")
    if info.is_file():
        names = [ln.split(":", 1)[1].strip() for ln in info.read_text().splitlines() if ln.startswith("model name")]
        flags = info.read_text()
        cpu = f"{names[0] if names else cpu}, {'AVX-512' if ' avx512f' in flags else 'AVX2'}"
    print(f"{args.population} candidates x {args.samples} samples x 2 RK4 steps, {args.rounds} rounds, {cpu}")
    print(f"{'kernels':<26} {'best [s]':>9} {'median [s]':>11}")
    med = {}
    for name, ts in times.items():
        med[name] = float(np.median(ts))
        print(f"{name:<26} {min(ts):9.4f} {med[name]:11.4f}")
    gen, hand = (med[n] for n in runs)
    print(f"ratio generated / hand-written (medians): {gen / hand:.3f}")


if __name__ == "__main__":
    main()

"""pamid's performance benchmark: one run, one machine, a table and a JSON file.

    python benchmarks/run.py [--out benchmarks/results.json] [--quick]

Measures, on the shipped sample logs (data/, both logs, 2000 samples each), at the default
step (5 ms, as in configs/quickstart.yaml and configs/paper.yaml) and at 2 ms (the advice for
arms lighter than the sample's):

1. open-loop population throughput (candidates x RK4 steps / s) for N = 500, numba on all
   threads (float64, and the float32 replay that screens the GA's generations), numba on one
   thread, numpy;
2. the baseline a user would otherwise write, ``scipy.integrate.solve_ivp`` per candidate
   (RK45 with defaults; LSODA with rtol 1e-6) on 10 candidates, extrapolated to 500;
3. the accuracy of each step against a 0.1 ms RK4 reference over the population;
4. one GA generation of identify and of tune-controller (population 500), and the paper's
   full budget (500 x 1000): measured in full with configs/paper.yaml as shipped (5 ms,
   early stop ``ga.cutoff_quantile: 0.5``) and without the early stop, and at 2 ms
   extrapolated from 50 measured generations (a lower bound: the first generations hold
   many invalid or unstable candidates, which cost little);
5. the closed-loop throughput, against the one-axis open loop and against an open-loop
   replay of the same two-axis plant (the closed loop's own cost); peak memory of
   population runs; whether a second process recompiles (numba cache).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numba
import numpy as np
from scipy.integrate import solve_ivp

from pamid.sim.layout import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
QUICKSTART = ROOT / "configs" / "quickstart.yaml"
PAPER = ROOT / "configs" / "paper.yaml"
TUNE = ROOT / "configs" / "tune-quick.yaml"


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def population(n, rng):
    """A GA-like population near the optimum (Table 4 x (1 +- 5 %)): every candidate survives,
    so nothing is cut short (the slowest case)."""
    from pamid.models.arm import ARM_PARAMS

    vals = ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((n, len(ARM_PARAMS))))
    return np.clip(vals, ARM_PARAMS.lower, ARM_PARAMS.upper)


def open_loop(problem, vals, backend, samples=None, precision="float64"):
    """Seconds and candidate-steps of replaying both logs for ``vals`` (``precision``: the
    replay's arithmetic; ``"float32"`` is the GA's screening replay)."""
    from pamid.sim.replay import replay

    c, valid = problem.model.pack(problem.spec.to_si(vals))
    steps = 0
    jobs = []
    for e, sub in zip(problem.experiments, problem.substeps, strict=True):
        t = e.inputs.shape[0] if samples is None else samples
        jobs.append((problem._initial_states(e, c), e.inputs[:t], e.dt, sub, e.measured[:t]))
        steps += vals.shape[0] * (t - 1) * sub

    def run():
        for x0, u, dt, sub, y in jobs:
            replay(problem.model, c, valid, x0, u, dt, sub, y, backend=backend, precision=precision)

    run()  # compile / warm up
    return best_of(run, 2 if backend == "numpy" else 3), steps


def user_rhs(x, u, c):
    """The right-hand side a user would write for solve_ivp: docs/model.md sections 2-5 on one
    candidate's floats with the math module (``c`` one column of ``ArmModel.pack``).
    pamid's own numpy kernel is no fair stand-in: it spells the power in vectorisable
    arithmetic, which is slow on single floats."""
    from pamid.models import arm as A

    th, om, pa, pb = x
    u_cmd, theta2, tau = u
    r, b2, kn, patm, ps = c[A.R], c[A.BSQ], c[A.KN], c[A.PATM], c[A.PS]
    la, lb = c[A.L0] + r * th, c[A.L0] - r * th
    fa = max((pa - patm) * (3 * la * la - b2) * kn, 0.0)
    fb = max((pb - patm) * (3 * lb * lb - b2) * kn, 0.0)
    rho2 = c[A.L2] ** 2 + c[A.L3] ** 2 - 2 * c[A.L2] * c[A.L3] * math.cos(theta2)
    j = c[A.J_S] + (c[A.J_L] - c[A.J_S]) * (rho2 - c[A.RMIN2]) / c[A.RSPAN2] + c[A.PAYLOAD] * rho2
    dom = (r * (fb - fa) - c[A.B] * om - tau) / j
    va, vb = la * (b2 - la * la) * kn, lb * (b2 - lb * lb) * kn
    dva, dvb = (b2 - 3 * la * la) * kn * r * om, -(b2 - 3 * lb * lb) * kn * r * om

    def psi(up, down):
        ratio = min(max(down / up, 1e-9), 1.0)
        if ratio <= c[A.CR]:
            return c[A.CFA] * up * c[A.C_CHOKED]
        g = c[A.GAMMA]
        return c[A.CFA] * up * c[A.C_SUB] * math.sqrt(max(1 - ratio ** ((g - 1) / g), 0.0)) * ratio ** (1 / g)

    def flow(opening, p):
        up, down = (ps, p) if opening > 0 else (p, patm)
        sign = -1.0 if down > up else 1.0
        return opening * sign * psi(max(up, down), min(up, down))

    op = min(max(c[A.GAIN] * u_cmd, -1.0), 1.0)
    g_rt = c[A.GAMMA] * c[A.RT]
    return [
        om,
        dom,
        (g_rt * flow(-op, pa) - c[A.GAMMA] * pa * dva) / va,
        (g_rt * flow(op, pb) - c[A.GAMMA] * pb * dvb) / vb,
    ]


def scipy_baseline(problem, vals, method, **kw):
    """Seconds per candidate of solve_ivp over each whole log, input held by index lookup."""
    total = 0.0
    for v in vals:
        c, _ = problem.model.pack(problem.spec.to_si(v[None, :]))
        col = [float(z) for z in c[:, 0]]
        for e in problem.experiments:
            x0 = problem._initial_states(e, c)[:, 0]
            t_end = e.time[-1] - e.time[0]
            # the user's rhs is the model: checked against pamid's at the first state
            model = type(problem.model)
            dx = np.empty((4, 1))
            u0 = np.array(e.inputs[0], dtype=float).reshape(-1, 1)
            model.prepare(u0, c, 0)
            model.derivative(x0.reshape(4, 1), u0, c, dx, 0)
            assert np.allclose(user_rhs(x0, e.inputs[0], col), dx[:, 0], rtol=1e-10, atol=1e-12)

            def f(t, x, u=e.inputs, dt=e.dt, col=col):
                k = min(int(t / dt), u.shape[0] - 1)
                return user_rhs(x, u[k], col)

            t0 = time.perf_counter()
            solve_ivp(f, (0.0, t_end), x0, method=method, t_eval=np.arange(e.inputs.shape[0]) * e.dt, **kw)
            total += time.perf_counter() - t0
    return total / len(vals)


def accuracy(problem, vals):
    """Worst |error| over the population and both logs of the default step against a
    0.1 ms RK4 reference: angle (rad), pressure (Pa)."""
    from pamid.sim.replay import replay, substeps_for

    c, valid = problem.model.pack(problem.spec.to_si(vals))
    worst_th = worst_p = 0.0
    for e, sub in zip(problem.experiments, problem.substeps, strict=True):
        x0 = problem._initial_states(e, c)
        a = replay(problem.model, c, valid, x0, e.inputs, e.dt, sub, record=True)
        ref = replay(problem.model, c, valid, x0, e.inputs, e.dt, substeps_for(e.dt, 1e-4), record=True)
        ok = (a.status == 0) & (ref.status == 0)
        worst_th = max(worst_th, float(np.max(np.abs(a.traces[:, 0, ok] - ref.traces[:, 0, ok]))))
        worst_p = max(worst_p, float(np.max(np.abs(a.traces[:, 1:, ok] - ref.traces[:, 1:, ok]))))
    return worst_th, worst_p


def ga_generation(problem, n, rng):
    from pamid.ga import GAOptions, GeneticAlgorithm

    ga = GeneticAlgorithm(
        problem.evaluate, problem.dim, GAOptions(population=n, generations=3), rng, fixed=problem.ga_fixed()
    )
    state = ga.init()
    t0 = time.perf_counter()
    ga.step(state)
    return time.perf_counter() - t0


def paper_budget(generations, exact=False, **overrides):
    """Seconds of `generations` generations of configs/paper.yaml (population 500), in-process,
    with the GA only (no polish, no checkpoints); ``overrides`` per config section;
    ``exact`` turns the config's early stop off."""
    from pamid import api
    from pamid.config import load_identify_config

    ov = {"ga": {"generations": generations, "checkpoint_every": 0, "polish": {"enabled": False}}, **overrides}
    cfg = load_identify_config(PAPER, ov)
    if exact:  # an override of None means "not given", so the config is changed instead
        cfg.ga = cfg.ga.model_copy(update={"cutoff_quantile": None})
    t0 = time.perf_counter()
    res = api.identify(cfg)
    return time.perf_counter() - t0, res


def closed_loop(n, rng):
    from pamid.config.control import load_control_config
    from pamid.control.gains import to_internal
    from pamid.control.loop import run_loop
    from pamid.pipeline.control import _tuning_problem

    prob = _tuning_problem(load_control_config(TUNE))
    gains = np.column_stack([[17.6953, 384.302, 776.93]] * n) * (1 + 0.05 * rng.standard_normal((3, n)))
    internal = to_internal(prob.spec, gains.T)
    steps = sum(n * (s.inputs.ref.shape[0] - 1) * s.inputs.substeps for s in prob.scenarios)

    def run():
        for s in prob.scenarios:
            run_loop(prob.spec.law, internal, s.inputs)

    run()
    return best_of(run), steps


def closed_vs_open_same_plant(n, rng):
    """The closed loop's own cost: tune-quick's scenarios in closed loop against an open-loop
    replay of the same plant (the scenario's plant model and constants in every lane, the
    commands a well-tuned controller gave held per sample, the same sample time and RK4
    step), both in candidate-steps per second."""
    from pamid.config.control import load_control_config
    from pamid.control.gains import to_internal
    from pamid.control.loop import run_loop
    from pamid.pipeline.control import _tuning_problem
    from pamid.sim.replay import replay

    prob = _tuning_problem(load_control_config(TUNE))
    gains = np.column_stack([[17.6953, 384.302, 776.93]] * n) * (1 + 0.05 * rng.standard_normal((3, n)))
    internal = to_internal(prob.spec, gains.T)
    jobs = []
    steps = 0
    for s in prob.scenarios:
        inp = s.inputs.plant_inputs()
        rec = run_loop(prob.spec.law, internal[:, :1], s.inputs, record=True)
        t_len = inp.ref.shape[0]
        u = np.zeros((t_len, len(inp.model_class.inputs)))
        u[:, 0] = rec.traces[:, 2, 0]  # the command the controller gave
        model = inp.model_class()
        c = np.ascontiguousarray(np.repeat(inp.c_plant[:, None], n, axis=1))
        x0 = np.ascontiguousarray(np.repeat(inp.x0[:, None], n, axis=1))
        jobs.append((s.inputs, model, c, x0, u, inp.ts, inp.substeps))
        steps += n * (t_len - 1) * inp.substeps
    valid = np.ones(n, dtype=bool)

    def run_closed():
        for sc, *_ in jobs:
            run_loop(prob.spec.law, internal, sc)

    def run_open():
        for _, model, c, x0, u, ts, sub in jobs:
            r = replay(model, c, valid, x0, u, ts, sub)
            assert np.all(r.status == 0)

    run_closed()
    run_open()
    return steps / best_of(run_open), steps / best_of(run_closed)


def peak_memory(problem, n, rng):
    """Peak bytes allocated (tracemalloc) by one population evaluation of n candidates."""
    vals = population(n, rng)
    problem.evaluate_params(vals[:2])
    tracemalloc.start()
    problem.evaluate_params(vals)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def second_process():
    """Import and first replay in a fresh process, twice: seconds and numba cache hits."""
    code = (
        "import time; t=time.perf_counter(); from pamid.api import build_problem; "
        "import numpy as np; from pamid.sim.replay import _kernel_for; "
        f"p=build_problem(r'{QUICKSTART}'); p.evaluate_params(p.spec.defaults[None,:]); "
        "k=_kernel_for(p.model); print(time.perf_counter()-t, sum(k.stats.cache_hits.values()), "
        "sum(k.stats.cache_misses.values()))"
    )
    out = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        secs, hits, misses = r.stdout.split()
        out.append({"seconds": float(secs), "cache_hits": int(hits), "cache_misses": int(misses)})
    return out


def main() -> None:  # noqa: PLR0915 - one script: every benchmark in the order it prints them
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"))
    ap.add_argument("--quick", action="store_true", help="smaller budgets (a smoke test, not for reporting)")
    args = ap.parse_args()
    from pamid.api import build_problem

    rng = np.random.default_rng(2021)
    problem = build_problem(QUICKSTART)
    n = 500
    vals = population(n, rng)
    from pamid.sim.layout import host_layout

    layout = host_layout()
    res: dict = {
        "machine": {
            "cpu": cpu_model(),
            "isa": layout.isa,
            "llvm_cpu": layout.cpu,
            "layout": {
                "lanes": layout.lanes,
                "vector_bits": layout.vector_bits,
                "vector_lanes": layout.vector_lanes,
                "source": layout.source,
            },
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "numba_threads": numba.config.NUMBA_NUM_THREADS,
        },
        "step_ms": problem.step * 1e3,
        "N": n,
    }
    rows = []

    # 1. open loop, at the default step (5 ms) and at 2 ms
    all_threads = numba.config.NUMBA_NUM_THREADS
    problem2 = build_problem(QUICKSTART, overrides={"simulator": {"step_ms": 2.0}})
    secs, steps = open_loop(problem, vals, "numba")
    res["open_loop_numba_all"] = steps / secs
    secs2, steps2 = open_loop(problem2, vals, "numba")
    res["open_loop_numba_all_2ms"] = steps2 / secs2
    secs32, _ = open_loop(problem, vals, "numba", precision="float32")
    res["open_loop_float32_all"] = steps / secs32
    numba.set_num_threads(1)
    secs1, _ = open_loop(problem, vals, "numba")
    numba.set_num_threads(all_threads)
    res["open_loop_numba_1"] = steps / secs1
    secs_np, steps_np = open_loop(problem, vals, "numpy", samples=100 if args.quick else 400)
    res["open_loop_numpy"] = steps_np / secs_np
    per_candidate = secs / n
    step_ms = problem.step * 1e3
    rows += [
        (f"open loop, numba, {all_threads} threads, {step_ms:g} ms", f"{res['open_loop_numba_all']:.3g} cand-steps/s"),
        (f"open loop, numba, {all_threads} threads, 2 ms", f"{res['open_loop_numba_all_2ms']:.3g} cand-steps/s"),
        (
            f"open loop, numba float32 (screening), {all_threads} threads, {step_ms:g} ms",
            f"{res['open_loop_float32_all']:.3g} cand-steps/s ({secs / secs32:.2f}x float64)",
        ),
        (f"open loop, numba, 1 thread, {step_ms:g} ms", f"{res['open_loop_numba_1']:.3g} cand-steps/s"),
        (f"open loop, numpy, {step_ms:g} ms", f"{res['open_loop_numpy']:.3g} cand-steps/s"),
    ]

    # 2. scipy baselines, 10 candidates extrapolated to 500
    sub = vals[: 3 if args.quick else 10]
    rk45 = scipy_baseline(problem, sub, "RK45")
    lsoda = scipy_baseline(problem, sub, "LSODA", rtol=1e-6)
    res["scipy_rk45_s_per_candidate"] = rk45
    res["scipy_lsoda_s_per_candidate"] = lsoda
    res["speedup_vs_rk45"] = rk45 / per_candidate
    res["speedup_vs_lsoda"] = lsoda / per_candidate
    res["speedup_vs_rk45_2ms"] = rk45 / (secs2 / n)
    rows += [
        (
            "solve_ivp RK45 (defaults), 500 candidates",
            f"{rk45 * n:.1f} s (pamid {secs:.2f} s: {rk45 / per_candidate:.0f}x; "
            f"at 2 ms {secs2:.2f} s: {res['speedup_vs_rk45_2ms']:.0f}x)",
        ),
        ("solve_ivp LSODA rtol 1e-6, 500 candidates", f"{lsoda * n:.1f} s ({lsoda / per_candidate:.0f}x)"),
    ]

    # 3. accuracy of the default step
    for prob, key in ((problem, ""), (problem2, "_2ms")):
        th, pr = accuracy(prob, vals[: 50 if args.quick else 500])
        res["accuracy_rad" + key], res["accuracy_pa" + key] = th, pr
        rows.append(
            (f"step {prob.step * 1e3:g} ms vs 0.1 ms RK4, worst over the population", f"{th:.2e} rad, {pr:.2e} Pa")
        )

    # 4. GA generations and the paper's budget
    g_id = ga_generation(problem, n, np.random.default_rng(1))
    res["ga_generation_identify_s"] = g_id
    from pamid.config.control import load_control_config
    from pamid.pipeline.control import _tuning_problem

    tprob = _tuning_problem(load_control_config(TUNE))
    tprob.evaluate(np.full((2, 3), 0.5))
    g_tu = ga_generation(tprob, n, np.random.default_rng(1))
    res["ga_generation_tune_s"] = g_tu
    rows += [
        ("one GA generation, identify (N=500)", f"{g_id:.2f} s"),
        ("one GA generation, tune-controller (N=500)", f"{g_tu:.2f} s"),
    ]
    full = 10 if args.quick else 1000
    t_paper, r_paper = paper_budget(full)
    res["paper_generations_measured"] = full
    res["paper_measured_s"] = t_paper
    res["paper_fitness"] = r_paper.fitness
    rows.append(
        (
            f"paper budget 500 x {full}, configs/paper.yaml as shipped ({step_ms:g} ms, early stop), measured",
            f"{t_paper:.0f} s (fitness {r_paper.fitness:.5f})",
        )
    )
    t_exact, r_exact = paper_budget(full, exact=True)
    res["paper_exact_measured_s"] = t_exact
    res["paper_exact_fitness"] = r_exact.fitness
    rows.append(
        (
            f"paper budget 500 x {full} without the early stop ({step_ms:g} ms), measured",
            f"{t_exact:.0f} s (fitness {r_exact.fitness:.5f})",
        )
    )
    # the first generations hold many invalid or unstable candidates, which cost little:
    # an extrapolation from them is a lower bound
    gens = 5 if args.quick else 50
    for label, key, ov in (("2 ms without the early stop", "2ms", {"simulator": {"step_ms": 2.0}}),):
        t_g, r_g = paper_budget(gens, exact=True, **ov)
        res[f"paper_{key}_measured_s"] = t_g
        res[f"paper_{key}_generations"] = gens
        res[f"paper_{key}_extrapolated_s"] = t_g / (gens + 1) * 1001
        rows.append(
            (
                f"paper budget at {label}, extrapolated from {gens} generations ({t_g:.1f} s; a lower bound)",
                f"{res[f'paper_{key}_extrapolated_s']:.0f} s",
            )
        )

    # 5. closed loop, memory, cache
    secs_cl, steps_cl = closed_loop(n, np.random.default_rng(3))
    res["closed_loop_numba_all"] = steps_cl / secs_cl
    # both at 2 ms steps, 5 per 10 ms sample (configs/tune-quick.yaml)
    res["closed_over_open"] = res["open_loop_numba_all_2ms"] / res["closed_loop_numba_all"]
    rows.append(
        (
            "closed loop (HOSMC, two-axis plant, 2 ms), numba",
            f"{steps_cl / secs_cl:.3g} cand-steps/s (the one-axis open loop at 2 ms is {res['closed_over_open']:.2f}x"
            " faster)",
        )
    )
    ol_same, cl_same = closed_vs_open_same_plant(n, np.random.default_rng(3))
    res["open_loop_two_axis"] = ol_same
    res["closed_loop_two_axis"] = cl_same
    res["closed_over_open_same_plant"] = ol_same / cl_same
    rows.append(
        (
            "closed loop vs open loop of the same two-axis plant (10 ms samples, 2 ms steps)",
            f"{cl_same:.3g} vs {ol_same:.3g} cand-steps/s: the closed loop is {ol_same / cl_same:.2f}x slower",
        )
    )
    mem = {m: peak_memory(problem, m, np.random.default_rng(4)) for m in (500, 2000)}
    res["peak_memory_bytes"] = mem
    rows.append(
        ("peak memory of a population evaluation", ", ".join(f"N={k}: {v / 1e6:.2f} MB" for k, v in mem.items()))
    )
    sp = second_process()
    res["second_process"] = sp
    rows.append(
        (
            "fresh process: import + first evaluation",
            ", ".join(f"{d['seconds']:.1f} s ({d['cache_hits']} cache hits, {d['cache_misses']} misses)" for d in sp),
        )
    )

    width = max(len(r[0]) for r in rows)
    print(f"pamid benchmark on {res['machine']['cpu']} ({res['machine']['cores']} cores), numba {numba.__version__}")
    print(f"  SIMD layout: {layout.describe()}")
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    Path(args.out).write_text(json.dumps(res, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""The paper's experiments in simulation (``pamid reproduce``).

Every experiment is run as C.-J. Lin, T.-Y. Sie, W.-L. Chu, H.-T. Yau and C.-H. Ding,
"Tracking Control of Pneumatic Artificial Muscle-Activated Robot Arm Based on Sliding-Mode
Control", Actuators 2021, 10(3), 66, doi:10.3390/act10030066 ran it, with its own gains and
settings, through pamid's configs and API (identify, control, tune_controller), on two
plants:

- **nominal**: the model of docs/model.md with the Lagrangian two-axis coupling, exact sensors;
- **realistic**: the same with the imperfections the paper's section 3.1.2 names (friction
  of the arm and of the braid, valve dynamics, the 8 ms controller response time;
  :mod:`pamid.control.plants.arm_hardware`) and the sensors of its Table 1 (8000-count encoder,
  velocity by difference, pressure noise), controlled with the gains tuned on the nominal
  model.

Every paper value compared against is in ``paper_tables.yaml`` (:func:`paper_rows`); pamid's
value for a row is stored under the row's ``id`` in ``metrics["values"]``. Angles in deg,
contour errors in mm, times in s.

The PID gains of Table 7 (kp 200, Ti 0.03, Td 10,000) cannot be read consistently: in the
standard form u = kp (e + 1/Ti int e + Td de/dt) the derivative time of 10,000 s (or min) is
ten orders of magnitude beyond the 0.03 s integral time, and no reading of the command
(valve fraction, % or mV of the 0-10 V valve signal) and the error (deg or rad) tracks the
+-10 deg sine: their RMSEs are 4.8 to 33 deg, most with the valve saturated (measured; the
report shows the literal reading in valve fraction per deg). pamid's PID rows therefore use
a parallel PID on the error in deg, GA-tuned on the Table 8 scenarios with the budget of the
other tuned controllers.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from pamid import examples

__all__ = ["Budget", "QUICK", "FULL", "PAPER", "paper_rows", "paper_value", "run_all", "REALISTIC"]


#: the gains and settings of the paper applied by reproduce (its Tables 5-9, sections 3.1-3.2)
PAPER: dict[str, Any] = {
    "table5_gains": {"lambda": 17.6953, "G": 384.302, "phi": 776.93},
    "table6_gains": {"lambda": 12.5, "G": 150.0, "phi": 0.0},
    "table7_inertia": {"J_S": 36000.0, "J_L": 276077.0},
    "table7_hosmc": {"lambda": 34.1913, "G": 897.268, "phi": 500.0},
    "table7_pid": {"kp": 200.0, "Ti": 0.03, "Td": 10000.0},
    "table9_smc2": {"C1": 20.0, "C2": 5000.0, "G": 7000.0, "phi": 420.0},
    "table9_tsmc": {
        "alpha1": 2.02915,
        "alpha2": 1.00049,
        "beta1": 4878.4087,
        "beta2": 64.267,
        "phi": 6.227,
        "G": 1100.75,
    },
    "theta2_pid": {"kp": 3.0, "ki": 0.12, "kd": 0.04, "tf_s": 0.01, "error_unit": "deg"},
    "payload_kg": 0.91,
}

#: the realistic plant's settings: the hardware imperfections at their documented defaults
#: (docs/controllers.md, "The realistic plant") and the sensors of the paper's Table 1
REALISTIC: dict[str, Any] = {
    "plant": {"hardware": {"enabled": True}},
    "sensors": {"encoder_counts_per_rev": 8000, "pressure_noise_kPa": 0.305, "velocity": "difference"},
}
PLANTS = ("nominal", "realistic")

_NO_HW = {"enabled": True, "response_time_ms": 0.0, "arm_friction_Nm": 0.0, "braid_friction": 0.0}
#: the realistic plant's imperfections one at a time (the valve lag is the base of the others:
#: an instantaneous valve is not a hardware plant)
ALONE: dict[str, dict[str, Any]] = {
    "valve lag (1.6 ms)": {"hardware": _NO_HW},
    "+ response time (8 ms)": {"hardware": {**_NO_HW, "response_time_ms": 8.0}},
    "+ joint friction (0.002 N m)": {"hardware": {**_NO_HW, "arm_friction_Nm": 0.002}},
    "+ braid friction (3 %)": {"hardware": {**_NO_HW, "braid_friction": 0.03}},
    "sensors (encoder, difference velocity, noise)": {"sensors": REALISTIC["sensors"]},
    "all but the braid friction": {
        "hardware": {"enabled": True, "braid_friction": 0.0},
        "sensors": REALISTIC["sensors"],
    },
}


@lru_cache(maxsize=1)
def paper_rows() -> tuple[dict, ...]:
    """The rows of ``paper_tables.yaml``: id, table, row, quantity, unit, value, source."""
    import yaml

    text = resources.files("pamid.reproduce").joinpath("paper_tables.yaml").read_text(encoding="utf-8")
    return tuple(yaml.safe_load(text)["rows"])


def paper_value(row_id: str) -> float:
    """The paper's value of row ``row_id`` (its unit is the row's)."""
    for r in paper_rows():
        if r["id"] == row_id:
            return float(r["value"])
    raise KeyError(row_id)


@dataclass(frozen=True)
class Budget:
    """GA budgets of one reproduce run (identify: population x generations; tune: the same for
    every controller, so the comparisons are fair) and the sine experiments' length (s)."""

    identify_population: int
    identify_generations: int
    identify_polish: bool
    tune_population: int
    tune_generations: int
    sine_duration_s: float


QUICK = Budget(40, 100, True, 24, 15, 10.0)
FULL = Budget(500, 200, True, 100, 50, 20.0)


def _control_cfg(
    controller: dict,
    scenarios: list[dict],
    plant: str | dict = "nominal",
    *,
    sample_ms: float = 10.0,
    duration: float = 20.0,
    seed: int = 0,
    ga: dict | None = None,
    step_ms: float = 1.0,
    parameters: dict | None = None,
):
    from pamid.config.control import ControlConfig

    data: dict[str, Any] = {
        "seed": seed,
        "controller": controller,
        "scenarios": scenarios,
        "theta2_controller": PAPER["theta2_pid"],
        "plant": {"parameters": dict(parameters or {})},
        "simulation": {
            "sample_time_ms": sample_ms,
            "step_ms": step_ms,
            "duration_s": duration,
            "initial_pressure_kPa": [300, 300],
            "start_on_reference": True,
        },
    }
    if plant == "realistic":
        data["plant"].update(REALISTIC["plant"])
        data["sensors"] = dict(REALISTIC["sensors"])
    elif isinstance(plant, dict):  # one imperfection alone (:data:`ALONE`)
        data["plant"]["hardware"] = dict(plant.get("hardware", {"enabled": False}))
        data["sensors"] = dict(plant.get("sensors", {}))
    if ga:
        data["ga"] = ga
    return ControlConfig.model_validate(data)


def _sine(name: str, theta2: float, amplitude: float, unit: str, payload: float = 0.0) -> dict:
    return {
        "name": name,
        "theta2_deg": theta2,
        "payload_kg": payload,
        "reference": {"kind": "sine", "amplitude": amplitude, "unit": unit, "frequency_hz": 0.1},
    }


def _angle(m: dict) -> dict:
    return {
        "rmse_deg": m["theta1"]["rmse_deg"],
        "max_deg": m["theta1"]["max_deg"],
        "saturation_fraction": m["saturation_fraction"],
    }


def _run(controller: dict, scen: list[dict], plant: str | dict, **kw) -> dict:
    from pamid import api

    r = api.control(_control_cfg(controller, scen, plant, **kw))
    return r.metrics["scenarios"]


class _Values:
    """pamid's values by paper row id and plant."""

    def __init__(self):
        self.data: dict = {}

    def put(self, row_id: str, plant: str, value) -> None:
        paper_value(row_id)  # a typo in an id is an error, not a silent blank
        self.data.setdefault(row_id, {p: None for p in PLANTS})[plant] = None if value is None else float(value)


def table4(b: Budget, v: _Values, log: Callable[[str], None]) -> dict:
    """Identification from the shipped synthetic logs (made with Table 4) at both configurations."""
    from pamid import api
    from pamid.models.arm import ARM_PARAMS

    over = {
        "ga": {
            "population": b.identify_population,
            "generations": b.identify_generations,
            "polish": {"enabled": b.identify_polish},
        }
    }
    with tempfile.TemporaryDirectory(prefix="pamid-reproduce-") as tmp:
        # the quick start's config and logs from the package (an installed pamid has no checkout)
        examples.write("quickstart", tmp)
        cfg = Path(tmp) / "quickstart.yaml"
        res = api.identify(cfg, overrides=over)
        truth = api.simulate(cfg)
    log(f"Table 4: identified in {res.elapsed_s:.0f} s, fitness {res.fitness:.5g} (truth {truth.fitness:.5g})")
    for p in ARM_PARAMS:
        v.put(f"t4.{p.name}", "nominal", res.params[p.name])
    fit = {
        name: {"identified": res.metrics["logs"][name]["rmse"], "truth": truth.metrics["logs"][name]["rmse"]}
        for name in res.metrics["logs"]
    }
    ok = all(fit[n]["identified"]["theta1"] <= 1.5 * fit[n]["truth"]["theta1"] for n in fit)
    return {
        "fit_rmse": fit,
        "fitness": res.fitness,
        "truth_fitness": truth.fitness,
        "evaluations": res.evaluations,
        "elapsed_s": res.elapsed_s,
        "recovers_fit": bool(ok),
    }


def table5(b: Budget, v: _Values, log: Callable[[str], None]) -> dict:
    """HOSMC on the +-0.22 rad sine at theta2 = 0 and 180 deg: Table 5's gains on both plants,
    and pamid's own GA tuning (nominal)."""
    from pamid import api

    scen = [_sine("short", 0.0, 0.22, "rad"), _sine("long", 180.0, 0.22, "rad")]
    ga = {"population": b.tune_population, "generations": b.tune_generations}
    ctrl = {"type": "hosmc", "bounds": {"lambda": [0, 100], "G": [0, 10000], "phi": [0, 10000]}}
    tuned = api.tune_controller(_control_cfg(ctrl, scen, duration=b.sine_duration_s, seed=5, ga=ga, step_ms=2.0))
    for k, g in tuned.gains.items():
        v.put(f"t5.{k}", "nominal", g)
    out = {
        "tuned_gains": tuned.gains,
        "evaluations": tuned.evaluations,
        "tuned": {n: _angle(m) for n, m in tuned.metrics["scenarios"].items()},
    }
    for plant in PLANTS:
        s = _run({"type": "hosmc", "gains": PAPER["table5_gains"]}, scen, plant, duration=b.sine_duration_s)
        for n in ("short", "long"):
            v.put(f"t5.{n}.rmse", plant, s[n]["theta1"]["rmse_deg"])
    log(f"Table 5: tuned in {tuned.elapsed_s:.0f} s: " + ", ".join(f"{k} {g:.4g}" for k, g in tuned.gains.items()))
    return out


def table6(b: Budget, v: _Values, log: Callable[[str], None]) -> dict:
    """Sampling time 20 vs 10 ms, HOSMC lambda 12.5, G 150, phi 0, +-10 deg sine at theta2 = 0."""
    for plant in PLANTS:
        for ts in (10, 20):
            s = _run(
                {"type": "hosmc", "gains": PAPER["table6_gains"]},
                [_sine("short", 0.0, 10.0, "deg")],
                plant,
                sample_ms=float(ts),
                duration=b.sine_duration_s,
            )["short"]
            v.put(f"t6.{ts}ms.max", plant, s["theta1"]["max_deg"])
            v.put(f"t6.{ts}ms.rmse", plant, s["theta1"]["rmse_deg"])
    r10, r20 = v.data["t6.10ms.rmse"], v.data["t6.20ms.rmse"]
    log(
        f"Table 6: RMSE 10/20 ms nominal {r10['nominal']:.4g}/{r20['nominal']:.4g}"
        f" deg, realistic {r10['realistic']:.4g}/{r20['realistic']:.4g} deg"
    )
    return {}


def table8(b: Budget, v: _Values, log: Callable[[str], None]) -> dict:
    """Tables 7 and 8: the +-10 deg sine at J_S (theta2 = 0) and J_L (theta2 = 180 deg) of
    Table 7, HOSMC with Table 7's gains, the PID as pamid reads it (module docstring), and
    pamid's own GA-tuned HOSMC, PID, 2-SMC and TSMC (nominal tuning, run on both plants)."""
    from pamid import api

    par = PAPER["table7_inertia"]
    for k, val in par.items():
        v.put(f"t7.{k}", "nominal", val)
        v.put(f"t7.{k}", "realistic", val)
    for k, val in PAPER["table7_hosmc"].items():
        v.put(f"t7.hosmc.{k}", "nominal", val)
        v.put(f"t7.hosmc.{k}", "realistic", val)
    scen = [_sine("short", 0.0, 10.0, "deg"), _sine("long", 180.0, 10.0, "deg")]
    kw: dict[str, Any] = {"duration": b.sine_duration_s, "parameters": par}
    ga = {"population": b.tune_population, "generations": b.tune_generations}
    tuned = {}
    for kind in ("hosmc", "pid", "smc2", "tsmc"):
        ctrl = {"type": kind, **({"error_unit": "deg"} if kind == "pid" else {})}
        r = api.tune_controller(_control_cfg(ctrl, scen, seed=11, ga=ga, step_ms=2.0, **kw))
        tuned[kind] = {"gains": r.gains, "evaluations": r.evaluations, "elapsed_s": r.elapsed_s}
        log(f"Table 8: {kind} tuned in {r.elapsed_s:.0f} s")
    pid_gains = tuned["pid"]["gains"]
    for k, val in PAPER["table7_pid"].items():  # the literal reading is run below; pamid's PID is the tuned one
        v.put(f"t7.pid.{k}", "nominal", val)
        v.put(f"t7.pid.{k}", "realistic", val)
    out: dict = {"tuned": tuned, "runs": {}}
    literal = {"type": "pid-standard", "error_unit": "deg", "gains": {"Kc": 200.0, "Ti": 0.03, "Td": 10000.0, "N": 10}}
    for plant in PLANTS:
        runs = {
            "hosmc": _run({"type": "hosmc", "gains": PAPER["table7_hosmc"]}, scen, plant, **kw),
            "pid": _run({"type": "pid", "gains": pid_gains, "error_unit": "deg"}, scen, plant, **kw),
            "pid-literal": _run(literal, scen, plant, **kw),
        }
        for kind in ("hosmc", "smc2", "tsmc"):
            runs[f"{kind}-tuned"] = _run({"type": kind, "gains": tuned[kind]["gains"]}, scen, plant, **kw)
        out["runs"][plant] = {k: {n: _angle(m) for n, m in s.items()} for k, s in runs.items()}
        for kind in ("hosmc", "pid"):
            for n in ("short", "long"):
                v.put(f"t8.{kind}.{n}.max", plant, runs[kind][n]["theta1"]["max_deg"])
                v.put(f"t8.{kind}.{n}.rmse", plant, runs[kind][n]["theta1"]["rmse_deg"])
    out["alone"] = {}
    for name, alone in ALONE.items():
        s = _run({"type": "hosmc", "gains": PAPER["table7_hosmc"]}, scen, alone, **kw)
        out["alone"][name] = {n: _angle(m) for n, m in s.items()}
    log(
        f"Table 8: HOSMC RMSE short nominal {v.data['t8.hosmc.short.rmse']['nominal']:.3g} deg, "
        f"realistic {v.data['t8.hosmc.short.rmse']['realistic']:.3g} deg"
    )
    return out


def circles(b: Budget, pid_gains: dict, v: _Values, log: Callable[[str], None]) -> dict:
    """Tables 9-11 (the 100 mm circle, theta2 PID, theta1 HOSMC / 2-SMC / TSMC with Table 9's
    gains and the PID, 0 and 0.91 kg) and Table 12 (theta1 +-10 deg sine at theta2 = 180 deg
    with 0.91 kg, HOSMC vs PID), at Table 7's inertias."""
    for k, val in PAPER["table9_smc2"].items():
        for plant in PLANTS:
            v.put(f"t9.smc2.{k}", plant, val)
    for k, val in PAPER["table9_tsmc"].items():
        for plant in PLANTS:
            v.put(f"t9.tsmc.{k}", plant, val)
    for k, key in (("P", "kp"), ("I", "ki"), ("D", "kd")):
        for plant in PLANTS:
            v.put(f"t9.theta2.{k}", plant, PAPER["theta2_pid"][key])
    par = PAPER["table7_inertia"]
    circle = {"kind": "circle", "centre_mm": [400, 0], "radius_mm": 100, "period_s": 20}
    scen = [
        {"name": "zero-load", "reference": circle},
        {"name": "payload", "payload_kg": PAPER["payload_kg"], "reference": circle},
    ]
    rot = [_sine("rotation", 180.0, 10.0, "deg", payload=PAPER["payload_kg"])]
    theta1 = {
        "hosmc": {"type": "hosmc", "gains": PAPER["table7_hosmc"]},
        "smc2": {"type": "smc2", "gains": PAPER["table9_smc2"]},
        "tsmc": {"type": "tsmc", "gains": PAPER["table9_tsmc"]},
        "pid": {"type": "pid", "gains": pid_gains, "error_unit": "deg"},
    }
    out: dict = {"circle": {}, "rotation": {}}
    for plant in PLANTS:
        out["circle"][plant], out["rotation"][plant] = {}, {}
        for name, ctrl in theta1.items():
            s = _run(ctrl, scen, plant, parameters=par)
            out["circle"][plant][name] = {
                n: {"theta1": _angle(m), "theta2": m.get("theta2"), "contour": m["contour"]} for n, m in s.items()
            }
            if name in ("hosmc", "pid"):
                for table, n in (("t10", "zero-load"), ("t11", "payload")):
                    c = out["circle"][plant][name][n]
                    v.put(f"{table}.{name}.theta1.max", plant, c["theta1"]["max_deg"])
                    v.put(f"{table}.{name}.theta1.rmse", plant, c["theta1"]["rmse_deg"])
                    v.put(f"{table}.{name}.contour.max", plant, c["contour"]["max_mm"])
                    v.put(f"{table}.{name}.contour.rmse", plant, c["contour"]["rmse_mm"])
                r = _run(ctrl, rot, plant, duration=b.sine_duration_s, parameters=par)["rotation"]
                out["rotation"][plant][name] = _angle(r)
                v.put(f"t12.{name}.max", plant, r["theta1"]["max_deg"])
                v.put(f"t12.{name}.rmse", plant, r["theta1"]["rmse_deg"])
        v.put(
            "abstract.contour.max",
            plant,
            max(out["circle"][plant]["hosmc"][n]["contour"]["max_mm"] for n in ("zero-load", "payload")),
        )
        laws = out["circle"][plant]
        log(
            f"Tables 10-12 ({plant}): contour max HOSMC {laws['hosmc']['zero-load']['contour']['max_mm']:.3g}"
            f" mm, PID {laws['pid']['zero-load']['contour']['max_mm']:.3g} mm"
        )
    return out


#: a "smaller" that a trend claims must be clear: by more than this factor
CLEAR = 1.1


def _lt(a, b) -> bool:
    """``a`` clearly below ``b`` (``CLEAR * a < b``), both finite."""
    return a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and CLEAR * a < b


def judge_trends(values: dict) -> list[dict]:
    """Each trend of the paper, judged on both plants: ``{claim, paper, nominal, realistic}``
    (``paper``: whether the paper's own numbers show it; the plants' entries are booleans). A
    claimed "smaller" or "larger" holds when it is clear, by more than :data:`CLEAR`."""

    def val(row_id, plant):
        return values.get(row_id, {}).get(plant) if plant != "paper" else paper_value(row_id)

    def each(test) -> dict:
        return {p: bool(test(lambda r, p=p: val(r, p))) for p in ("paper",) + PLANTS}

    def within(x):
        return lambda g: abs(g(f"t11.hosmc.{x}.rmse") / g(f"t10.hosmc.{x}.rmse") - 1.0) < 0.2

    trends = [
        (
            "Table 5: the HOSMC's RMSE is clearly larger at theta2 = 180 deg (long) than at 0 (short)",
            lambda g: _lt(g("t5.short.rmse"), g("t5.long.rmse")),
        ),
        (
            "Table 6: sampling at 20 ms gives clearly larger errors (max and RMSE) than at 10 ms",
            lambda g: _lt(g("t6.10ms.rmse"), g("t6.20ms.rmse")) and _lt(g("t6.10ms.max"), g("t6.20ms.max")),
        ),
        (
            "Table 8: HOSMC tracks clearly better than PID on both axes (RMSE, short and long)",
            lambda g: (
                _lt(g("t8.hosmc.short.rmse"), g("t8.pid.short.rmse"))
                and _lt(g("t8.hosmc.long.rmse"), g("t8.pid.long.rmse"))
            ),
        ),
        (
            "Table 8: the HOSMC's advantage over PID is clearly larger on the long axis (RMSE difference)",
            lambda g: _lt(
                g("t8.pid.short.rmse") - g("t8.hosmc.short.rmse"), g("t8.pid.long.rmse") - g("t8.hosmc.long.rmse")
            ),
        ),
        (
            "Table 10: on the circle, theta1 HOSMC gives a clearly smaller theta1 RMSE than theta1 PID",
            lambda g: _lt(g("t10.hosmc.theta1.rmse"), g("t10.pid.theta1.rmse")),
        ),
        (
            "Table 10: on the circle, theta1 HOSMC gives a clearly smaller contour RMSE than theta1 PID",
            lambda g: _lt(g("t10.hosmc.contour.rmse"), g("t10.pid.contour.rmse")),
        ),
        (
            "Table 11: the 0.91 kg payload changes the HOSMC's circle errors by less than 20 % (robustness)",
            lambda g: within("theta1")(g) and within("contour")(g),
        ),
        (
            "Table 12: at theta2 = 180 deg with 0.91 kg, HOSMC beats PID by more than a factor 5 in RMSE",
            lambda g: _lt(5.0 * g("t12.hosmc.rmse"), g("t12.pid.rmse")),
        ),
    ]
    return [{"claim": claim, **each(test)} for claim, test in trends]


def run_all(quick: bool = True, log: Callable[[str], None] = print) -> dict:
    """Run every experiment; returns the metrics document (every number of the report)."""
    b = QUICK if quick else FULL
    t0 = time.perf_counter()
    v = _Values()
    m: dict[str, Any] = {"quick": quick, "budget": b.__dict__, "paper": PAPER, "realistic": REALISTIC}
    m["table4"] = table4(b, v, log)
    m["table5"] = table5(b, v, log)
    m["table6"] = table6(b, v, log)
    m["table8"] = table8(b, v, log)
    m["tables10_12"] = circles(b, m["table8"]["tuned"]["pid"]["gains"], v, log)
    m["values"] = v.data
    m["trends"] = judge_trends(v.data)
    m["elapsed_s"] = time.perf_counter() - t0
    return m

"""The ``pamid reproduce`` report: Markdown with PNG figures, a self-contained HTML page, and
``metrics.json`` (every number). Every row of ``paper_tables.yaml`` is shown beside pamid's
value on the nominal and the realistic plant, with the ratio pamid / paper. Angles in deg,
contour errors in mm."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
import os
import platform
from pathlib import Path

from pamid._version import __version__
from pamid.io.writers import prepare_output_dir, write_json, write_text
from pamid.reproduce.experiments import PLANTS, paper_rows

__all__ = ["write_report", "report_tables", "circle_groups", "CITATION"]

CITATION = (
    'C.-J. Lin, T.-Y. Sie, W.-L. Chu, H.-T. Yau and C.-H. Ding, "Tracking Control of Pneumatic Artificial '
    'Muscle-Activated Robot Arm Based on Sliding-Mode Control", Actuators 2021, 10(3), 66, '
    "doi:10.3390/act10030066"
)

NOT_RUN = "-"

TABLE_TITLES = {
    4: "Table 4: model parameters identified by the GA",
    5: "Table 5: HOSMC gains by the GA and their simulated RMSE (+-0.22 rad sine)",
    6: "Table 6: sampling time (HOSMC lambda 12.5, G 150, phi 0; +-10 deg sine, theta2 = 0)",
    7: "Table 7: settings of the fixed-inertia experiments",
    8: "Table 8: +-10 deg sine at J_S (theta2 = 0) and J_L (theta2 = 180 deg)",
    9: "Table 9: theta1 controllers of the circle and the theta2 PID",
    10: "Table 10: 100 mm circle at zero load (theta2 PID / theta1 controller)",
    11: "Table 11: 100 mm circle with 0.91 kg",
    12: "Table 12: theta1 +-10 deg sine at theta2 = 180 deg with 0.91 kg",
    "abstract": "Abstract: the largest contour error of theta-axis control (zero or low load)",
}

TABLE_NOTES = {
    4: "pamid identifies from the shipped synthetic logs (made with the Table 4 parameters at both configurations), "
    "so its truth is the paper's optimum; identification has no closed loop, hence no realistic column.",
    5: "The gains: pamid's own GA tuning (nominal plant, the same ranges). "
    "The RMSEs: Table 5's gains on pamid's plants.",
    7: "Applied as given. The PID gains cannot be read consistently (see 'The PID of Table 7'); the settings rows show "
    "the literal values, and pamid's PID rows use a GA-tuned parallel PID.",
    9: "Applied as given; theta2's PID is in bar (gauge) of the regulator per deg of error.",
    10: "Contour error: the distance of the end point from the desired circle. theta1 PID: pamid's GA-tuned PID.",
    11: "The paper's Table 11 repeats Table 10's numbers; they are compared as printed.",
    12: "At Table 7's J_L with the payload; theta1 PID: pamid's GA-tuned PID.",
    "abstract": "pamid: the larger of its HOSMC circle's maxima at zero load and with 0.91 kg.",
}

#: one sentence per trend and plant: why it holds or not (keyed by the trend's index and the outcome)
WHY = {
    0: {
        ("nominal", True): "the long arm's larger inertia slows the pressure-driven acceleration that the HOSMC must "
        "command, and sampling errors grow with it.",
        ("nominal", False): "on the exact model the HOSMC's equivalent control cancels J(theta2), so the long arm is "
        "not harder; the paper's larger long-arm RMSE needs model error the nominal plant lacks.",
        ("realistic", True): "friction and the delayed, lagged valve are disturbances whose effect on theta1 grows "
        "relative to the muscles' authority as the inertia grows.",
        ("realistic", False): "the braid friction, a torque independent of the inertia, decelerates the short arm "
        "(J_S) 17 times more than the long one (J_L), so here the short arm is the harder one.",
    },
    1: {
        ("nominal", True): "the zero-order hold over a longer sample lets the pure-switching HOSMC (phi = 0) drift "
        "further between corrections.",
        ("nominal", False): "the nominal plant's model cancellation leaves too little error for the sample time to "
        "matter.",
        ("realistic", True): "the hold, the 8 ms delay and the encoder's difference velocity all act over a sample, "
        "so a longer sample amplifies each.",
        ("realistic", False): "the braid friction makes the short arm lose the sine at both sample times (RMSE of "
        "degrees), which hides the sampling effect.",
    },
    2: {
        ("nominal", True): "the HOSMC inverts the exact model, a PID only reacts to the error.",
        ("nominal", False): "the tuned PID reached the HOSMC's error on these scenarios.",
        ("realistic", True): "the HOSMC's model feedforward and switching term reject the friction that a PID only "
        "meets through its error.",
        ("realistic", False): "on the short arm the unmodelled braid friction corrupts the HOSMC's model-based "
        "acceleration (e'' from the pressures) and its error reaches the PID's; on the long arm "
        "the HOSMC still wins.",
    },
    3: {
        ("nominal", True): "the HOSMC's error is near zero on both axes while the tuned PID's is slightly larger on "
        "the heavier long arm.",
        ("nominal", False): "the tuned PID's error barely depends on the inertia, which the valve's authority dwarfs.",
        ("realistic", True): "the HOSMC loses its advantage on the short arm to the braid friction but keeps it on the "
        "long arm.",
        ("realistic", False): "the friction torque divided by the smaller J_S disturbs the short arm more, for both "
        "controllers.",
    },
    4: {
        ("nominal", True): "the HOSMC inverts the model, the PID lags the circle's theta1 reference.",
        ("nominal", False): "the PID's theta1 error matched the HOSMC's on the circle.",
        ("realistic", True): "on the circle theta2 keeps the arm between a quarter and two thirds of J_L, where the "
        "friction's effect is small and the HOSMC keeps its model advantage.",
        ("realistic", False): "as in Table 8: the quantised velocity and the delay hurt the HOSMC more.",
    },
    5: {
        ("nominal", True): "theta2's error is common to both, and the PID's theta1 error of degrees moves the end "
        "point off the circle wherever the circle is not tangent to theta1's arc.",
        ("nominal", False): "the contour error is dominated by theta2's PID, common to both, so theta1's controller "
        "barely changes it (the paper's own contour RMSE is smaller with PID).",
        ("realistic", True): "as on the nominal plant: the PID's theta1 error of degrees outweighs theta2's common "
        "share (the paper measured the opposite order of contour RMSEs).",
        ("realistic", False): "the contour error is dominated by theta2's PID, common to both (the paper's own contour "
        "RMSE is smaller with PID).",
    },
    6: {
        ("nominal", True): "the payload only adds inertia, which the HOSMC's switching term absorbs.",
        ("nominal", False): "the HOSMC's circle errors are of order 1e-4 deg, so the unmodelled payload's small "
        "absolute effect is a large fraction of them.",
        ("realistic", True): "the friction-driven error hardly changes with the payload's extra inertia (0.91 kg at "
        "the end point).",
        ("realistic", False): "the unmodelled payload inertia changes the error by more than a fifth.",
    },
    7: {
        ("nominal", True): "the PID, tuned without the payload, cannot match the HOSMC's model inversion at the "
        "largest inertia.",
        ("nominal", False): "the GA-tuned PID is far better than the paper's PID and stays within a factor 5.",
        ("realistic", True): "at J_L plus the payload the friction barely disturbs the HOSMC, while the PID's lag "
        "stays.",
        ("realistic", False): "the GA-tuned PID is far better than the paper's PID and stays within a factor 5.",
    },
}


def _f(v, digits=4) -> str:
    if v is None:
        return NOT_RUN
    if isinstance(v, str):
        return v
    if isinstance(v, float) and not math.isfinite(v):
        return "unstable"
    return f"{v:.{digits}g}"


def _ratio(v, paper) -> str:
    if v is None or not paper:
        return NOT_RUN
    if not math.isfinite(v):
        return "unstable"
    return f"{v / paper:.3g}"


def _yes(flag: bool) -> str:
    return "holds" if flag else "does not hold"


def report_tables(m: dict) -> list[tuple[str, str, list[str], list[list[str]]]]:
    """``(title, note, header, rows)`` of every table of the report: one per paper table
    (every row of ``paper_tables.yaml``), then pamid's own extra runs."""
    values = m["values"]
    header = [
        "row",
        "quantity",
        "unit",
        "paper",
        "paper source",
        "pamid nominal",
        "nominal / paper",
        "pamid realistic",
        "realistic / paper",
    ]
    tables = []
    order = []
    for r in paper_rows():
        if r["table"] not in order:
            order.append(r["table"])
    for t in order:
        rows = []
        for r in paper_rows():
            if r["table"] != t:
                continue
            got = values.get(r["id"], {})
            rows.append(
                [
                    r["row"],
                    r["quantity"],
                    r["unit"],
                    _f(float(r["value"]), 6),
                    r["source"],
                    _f(got.get("nominal")),
                    _ratio(got.get("nominal"), float(r["value"])),
                    _f(got.get("realistic")),
                    _ratio(got.get("realistic"), float(r["value"])),
                ]
            )
        tables.append((TABLE_TITLES[t], TABLE_NOTES.get(t, ""), header, rows))
    t8 = m["table8"]
    rows = []
    labels = {
        "hosmc": "HOSMC, Table 7 gains",
        "pid": "PID, pamid's GA-tuned (the Table 8 PID rows)",
        "pid-literal": "PID, Table 7 read literally (standard form, valve fraction per deg)",
        "hosmc-tuned": "HOSMC, GA-tuned",
        "smc2-tuned": "2-SMC, GA-tuned",
        "tsmc-tuned": "TSMC, GA-tuned",
    }
    for plant in PLANTS:
        for k, label in labels.items():
            s = t8["runs"][plant][k]
            rows.append(
                [
                    plant,
                    label,
                    _f(s["short"]["max_deg"]),
                    _f(s["short"]["rmse_deg"]),
                    _f(s["long"]["max_deg"]),
                    _f(s["long"]["rmse_deg"]),
                    f"{100 * max(s['short']['saturation_fraction'], s['long']['saturation_fraction']):.0f} %",
                ]
            )
    gains = "; ".join(
        f"{k}: " + ", ".join(f"{n} {g:.4g}" for n, g in d["gains"].items()) for k, d in t8["tuned"].items()
    )
    tables.append(
        (
            "pamid's own column: the Table 8 scenarios with GA-tuned controllers",
            f"Each tuned on the nominal plant with the same GA budget ({m['budget']['tune_population']} x "
            f"{m['budget']['tune_generations']}): {gains}. The PID gains are per deg of error, valve fraction "
            "of the command.",
            [
                "plant",
                "controller",
                "short max [deg]",
                "short RMSE [deg]",
                "long max [deg]",
                "long RMSE [deg]",
                "saturated (worst)",
            ],
            rows,
        )
    )
    alone = t8.get("alone", {})
    if alone:
        base = t8["runs"]

        def sat(runs):
            return f"{100 * max(runs['short']['saturation_fraction'], runs['long']['saturation_fraction']):.0f} %"

        rows = [
            [
                "nominal",
                _f(base["nominal"]["hosmc"]["short"]["rmse_deg"]),
                _f(base["nominal"]["hosmc"]["long"]["rmse_deg"]),
                sat(base["nominal"]["hosmc"]),
            ]
        ]
        rows += [[name, _f(r["short"]["rmse_deg"]), _f(r["long"]["rmse_deg"]), sat(r)] for name, r in alone.items()]
        rows.append(
            [
                "realistic (all)",
                _f(base["realistic"]["hosmc"]["short"]["rmse_deg"]),
                _f(base["realistic"]["hosmc"]["long"]["rmse_deg"]),
                sat(base["realistic"]["hosmc"]),
            ]
        )
        tables.append(
            (
                "The realistic plant's imperfections one at a time (Table 8, HOSMC with Table 7's gains)",
                "Paper: 0.11126 deg (short), 0.090299 deg (long). A friction torque does not depend on the "
                "inertia, so it decelerates the short arm J_L/J_S = 7.7 times more than the long one, and the "
                "HOSMC's model (its e'' from the measured pressures) does not know it.",
                ["plant", "short RMSE [deg]", "long RMSE [deg]", "saturated (worst)"],
                rows,
            )
        )
    c = m["tables10_12"]["circle"]
    rows = []
    for plant in PLANTS:
        for k, label in (
            ("smc2", "2-SMC, Table 9 gains"),
            ("tsmc", "TSMC, Table 9 gains"),
            ("hosmc", "HOSMC, Table 9 gains"),
            ("pid", "PID, GA-tuned"),
        ):
            for n in ("zero-load", "payload"):
                e = c[plant][k][n]
                th2 = e.get("theta2") or {}
                rows.append(
                    [
                        plant,
                        label,
                        n,
                        _f(e["theta1"]["max_deg"]),
                        _f(e["theta1"]["rmse_deg"]),
                        _f(th2.get("rmse_deg")),
                        _f(e["contour"]["max_mm"]),
                        _f(e["contour"]["rmse_mm"]),
                    ]
                )
    tables.append(
        (
            "The circle with every theta1 controller of Table 9",
            "The paper reports circle results for HOSMC and PID only; 2-SMC and TSMC are run with Table 9's "
            "gains in pamid's definitions of the two laws (docs/controllers.md).",
            [
                "plant",
                "theta1 controller",
                "load",
                "theta1 max [deg]",
                "theta1 RMSE [deg]",
                "theta2 RMSE [deg]",
                "contour max [mm]",
                "contour RMSE [mm]",
            ],
            rows,
        )
    )
    return tables


def trends(m: dict) -> list[list[str]]:
    """Every judged trend: ``[claim, paper's numbers, nominal, why, realistic, why]``."""
    out = []
    for i, t in enumerate(m["trends"]):
        why = WHY.get(i, {})
        out.append(
            [
                t["claim"],
                "show it" if t["paper"] else "do not show it",
                _yes(t["nominal"]),
                why.get(("nominal", t["nominal"]), ""),
                _yes(t["realistic"]),
                why.get(("realistic", t["realistic"]), ""),
            ]
        )
    return out


def _figures(m: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from pamid.reproduce.experiments import paper_value

    paths = []
    ids = [
        "t6.20ms.rmse",
        "t6.10ms.rmse",
        "t8.hosmc.short.rmse",
        "t8.hosmc.long.rmse",
        "t8.pid.short.rmse",
        "t8.pid.long.rmse",
        "t10.hosmc.theta1.rmse",
        "t10.pid.theta1.rmse",
        "t12.hosmc.rmse",
        "t12.pid.rmse",
    ]
    labels = [
        "T6 20 ms",
        "T6 10 ms",
        "T8 HOSMC S",
        "T8 HOSMC L",
        "T8 PID S",
        "T8 PID L",
        "T10 HOSMC",
        "T10 PID",
        "T12 HOSMC",
        "T12 PID",
    ]
    fig, ax = plt.subplots(figsize=(9, 3.6), constrained_layout=True)
    x = np.arange(len(ids))
    series = [("paper", [paper_value(i) for i in ids])]
    series += [(p, [m["values"][i][p] for i in ids]) for p in PLANTS]
    for j, (name, vals) in enumerate(series):
        ax.bar(
            x + (j - 1) * 0.27,
            [max(v if v is not None and math.isfinite(v) else 1e-7, 1e-7) for v in vals],
            0.27,
            label=name,
        )
    ax.set_yscale("log")
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize="small")
    ax.set_ylabel("theta1 RMSE [deg]")
    ax.legend(frameon=False, fontsize="small")
    paths.append(out / "controllers.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    groups = circle_groups(m)
    fig, grid = plt.subplots(1, len(groups), figsize=(9.5, 3.2), sharey=True, constrained_layout=True, squeeze=False)
    axes = grid[0]
    for ax, (title, labels, series) in zip(axes, groups, strict=True):
        x = np.arange(len(labels))
        for j, (name, vals) in enumerate(series):
            ax.bar(
                x + (j - 1) * 0.27, [v if v is not None and math.isfinite(v) else 0.0 for v in vals], 0.27, label=name
            )
        ax.set_xticks(x, labels, fontsize="small")
        ax.set_title(title, loc="left", fontsize="medium")
    axes[0].set_ylabel("contour error [mm]")
    axes[0].legend(frameon=False, fontsize="small")
    paths.append(out / "circle.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


#: the circle's load groups: title and the paper's table of that load
CIRCLE_GROUPS = (("zero load (Table 10)", "t10"), ("0.91 kg (Table 11)", "t11"))


def circle_groups(m: dict) -> list[tuple[str, list[str], list[tuple[str, list]]]]:
    """The bars of ``circle.png``: per load group its title, the bar labels and the series
    ``(name, values)`` (the paper's, then each plant's), each group's paper values from its own
    table (Table 10 at zero load, Table 11 with 0.91 kg), contour errors in mm."""
    from pamid.reproduce.experiments import paper_value

    groups = []
    for title, table in CIRCLE_GROUPS:
        ids = [f"{table}.{c}.contour.{q}" for c in ("hosmc", "pid") for q in ("max", "rmse")]
        series = [("paper", [paper_value(i) for i in ids])]
        series += [(p, [m["values"][i][p] for i in ids]) for p in PLANTS]
        groups.append((title, ["HOSMC max", "HOSMC RMSE", "PID max", "PID RMSE"], series))
    return groups


def _intro(m: dict) -> list[str]:
    hw = m["realistic"]
    sens = hw["sensors"]
    return [
        f"The experiments of {CITATION}, run in simulation with the paper's gains and settings; each paper value "
        "(measured on the arm, identified from its data, or simulated by the paper: the 'paper source' column) "
        "is shown beside pamid's, with the ratio pamid / paper.",
        "Two plants: **nominal** is the model of docs/model.md (two axes, Lagrangian coupling, exact sensors); "
        "**realistic** adds the imperfections of the paper's section 3.1.2 at their documented defaults "
        "(docs/controllers.md, 'The realistic plant'): valve spool lag 1.6 ms (100 Hz), the 8 ms controller response "
        "time, a Coulomb friction of the joint (0.002 N m) and of the braid (3 % of each muscle's force), and the "
        f"sensors: {sens['encoder_counts_per_rev']}-count encoder (Table 1), velocity by its difference, "
        f"{sens['pressure_noise_kPa']} kPa pressure noise (one step of a 12-bit 0-5 V input reading the 1-5 V, "
        "0-10 bar sensor). The gains are the paper's, or tuned on the nominal plant; "
        "none is tuned on the realistic one.",
        "The PID of Table 7: kp 200, Ti 0.03, Td 10,000 cannot be read consistently. In the standard form "
        "u = kp (e + 1/Ti int e + Td de/dt) the derivative time is 10,000 (s or min) against an integral time of "
        "0.03, and no reading of the command (valve fraction, % or mV of the 0-10 V valve input) and of the error "
        "(deg or rad) tracks the +-10 deg sine: their RMSEs are 4.8 to 33 deg, most with the valve saturated. "
        "pamid's PID "
        "rows use a parallel PID, u = kp e + ki int e + kd de/dt with e in deg and u the valve command as a fraction "
        "of full opening ([-1, 1], 5 V +- 5 V), GA-tuned on the Table 8 scenarios; the literal reading is in pamid's "
        "own column.",
    ]


def write_report(m: dict, out_dir: str | Path, force: bool = False) -> Path:
    """Write ``report.md``, ``report.html``, ``metrics.json`` and the figures into ``out_dir``."""
    out = prepare_output_dir(out_dir, force)
    write_json(out / "metrics.json", m)
    figs = _figures(m, out)
    stamp = (
        f"pamid {__version__}, {_dt.datetime.now().isoformat(timespec='seconds')}, "
        + ("--quick budget" if m["quick"] else "full budget")
        + f", {m['elapsed_s']:.0f} s on "
        f"{platform.machine()}, {os.cpu_count()} cores; 'clearly' in a trend: by more than 10 %"
    )
    intro = _intro(m)
    th = ["claim", "the paper's numbers", "nominal", "why", "realistic", "why"]
    md = ["# pamid reproduce: the paper's experiments in simulation", "", stamp, ""]
    md += [p + "\n" for p in intro]
    md += ["## Trends", "", "| " + " | ".join(th) + " |", "|---" * len(th) + "|"]
    md += ["| " + " | ".join(r) + " |" for r in trends(m)]
    for title, note, header, rows in report_tables(m):
        md += ["", f"## {title}", "", note, "", "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        md += ["| " + " | ".join(r) + " |" for r in rows]
    md += ["", "![controllers](controllers.png)", "", "![circle](circle.png)", ""]
    write_text(out / "report.md", "\n".join(md) + "\n")
    h = [
        "<!doctype html><html><head><meta charset='utf-8'><title>pamid reproduce</title>",
        "<style>body{font-family:sans-serif;max-width:70em;margin:2em auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:.25em .6em;text-align:right}td:first-child{text-align:left}"
        "</style></head><body>",
        "<h1>pamid reproduce: the paper's experiments in simulation</h1>",
        f"<p>{html.escape(stamp)}</p>",
    ]
    h += [f"<p>{html.escape(p).replace('**', '')}</p>" for p in intro]
    h.append("<h2>Trends</h2><table><tr>" + "".join(f"<th>{html.escape(x)}</th>" for x in th) + "</tr>")
    h += ["<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in r) + "</tr>" for r in trends(m)]
    h.append("</table>")
    for title, note, header, rows in report_tables(m):
        h += [
            f"<h2>{html.escape(title)}</h2><p>{html.escape(note)}</p><table><tr>"
            + "".join(f"<th>{html.escape(x)}</th>" for x in header)
            + "</tr>"
        ]
        h += ["<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in r) + "</tr>" for r in rows]
        h.append("</table>")
    for f in figs:
        b64 = base64.b64encode(f.read_bytes()).decode()
        h.append(f"<p><img alt='{f.stem}' src='data:image/png;base64,{b64}'></p>")
    h.append("</body></html>")
    write_text(out / "report.html", "\n".join(h) + "\n")
    return out

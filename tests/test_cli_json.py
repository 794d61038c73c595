"""The command line for scripts and for the curious: ``--json`` (one object on stdout),
``-v``/``--verbose`` (logging on stderr), shell completion, simulate's default folder run
twice, and the reproduce circle figure's load groups."""

from __future__ import annotations

import json
import logging

import pytest
import yaml
from typer.testing import CliRunner

from pamid.cli import app

runner = CliRunner()


def _one_object(stdout: str) -> dict:
    """The one JSON object that is all of ``stdout``."""
    lines = stdout.strip().splitlines()
    assert len(lines) == 1, stdout
    doc = json.loads(lines[0])
    assert isinstance(doc, dict)
    return doc


def _no_handler_left() -> bool:
    return not any(type(h).__name__ == "_StderrHandler" for h in logging.getLogger("pamid").handlers)


def test_identify_json_is_the_run_folders_numbers_and_vv_logs_on_stderr(tiny_config, tmp_path):
    # -v before the command and -v after it add up to DEBUG
    res = runner.invoke(app, ["-v", "identify", str(tiny_config), "--json", "-v", "--seed", "3"])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    out = tmp_path / "out"
    metrics = json.loads((out / "metrics.json").read_text())
    assert doc["command"] == "identify"
    assert doc["fitness"] == metrics["fitness"] and doc["rmse"] == metrics["rmse"] and doc["logs"] == metrics["logs"]
    assert doc["params"] == yaml.safe_load((out / "params.yaml").read_text())["parameters"]
    assert doc["results"] == str(out) and doc["generations"] == 3 and doc["seed"] == 3
    assert {"params.yaml", "metrics.json", "history.parquet", "summary.md"} <= set(doc["files"])
    assert all((out / f).is_file() for f in doc["files"])
    err = res.stderr
    for line in (
        f"INFO pamid.config: config {tiny_config.resolve()}: identify, model pam-arm, 2 experiment(s)",
        "INFO pamid.io.logs: log short (",
        "301 samples",
        "INFO pamid.pipeline: simulator: numba backend",
        "INFO pamid.ga.search: GA: 9 genes, population 8, 3 generations, seed 3",
        "INFO pamid.ga.checkpoint: checkpoint at generation 0 written: ",
        "DEBUG pamid.ga.search: generation 3: best ",
        "INFO pamid.io.writers: results written: ",
    ):
        assert line in err, (line, err)
    assert "gen 3/3" not in err  # --json: no progress display
    assert _no_handler_left()
    # assess the identified set
    res = runner.invoke(app, ["assess", str(tiny_config), "-p", str(out / "params.yaml"), "--no-profiles", "--json"])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    folder = tmp_path / "out-assess"
    assert doc["command"] == "assess" and doc["results"] == str(folder)
    assert doc["fitness"] == json.loads((folder / "metrics.json").read_text())["fitness"]
    assert doc["parameters"] == json.loads((folder / "uncertainty.json").read_text())["parameters"]


def test_verbose_leaves_stdout_unchanged(tiny_config, tmp_path):
    target = str(tmp_path / "sim")
    plain = runner.invoke(app, ["simulate", str(tiny_config), "-q", "-o", target])
    loud = runner.invoke(app, ["simulate", str(tiny_config), "-q", "-o", target, "--force", "-v"])
    assert plain.exit_code == loud.exit_code == 0, loud.output
    assert loud.stdout == plain.stdout and plain.stdout.startswith("fitness ")
    assert "INFO" not in plain.stderr
    assert "INFO pamid.io.logs: log long (" in loud.stderr and "301 samples" in loud.stderr
    # params, metrics, traces, summary and a CSV per log (tiny_config writes no figures)
    assert f"INFO pamid.io.writers: results written: 6 files in {target}" in loud.stderr
    assert "DEBUG" not in loud.stderr
    assert _no_handler_left()


def test_simulate_json_and_a_json_error(tiny_config, tmp_path):
    res = runner.invoke(app, ["simulate", str(tiny_config), "--json", "-o", str(tmp_path / "sim")])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    metrics = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    assert doc["command"] == "simulate" and doc["fitness"] == metrics["fitness"]
    assert doc["logs"]["short"]["fit_percent"] == metrics["logs"]["short"]["fit_percent"]
    assert "simulated_short.csv" in doc["files"]
    # the same folder again: the error line on stderr, and as an object on stdout
    res = runner.invoke(app, ["simulate", str(tiny_config), "--json", "-o", str(tmp_path / "sim")])
    assert res.exit_code == 1
    doc = _one_object(res.stdout)
    assert doc == {"error": res.stderr.strip(), "exit_code": 1}
    assert doc["error"].startswith(f"error: {tmp_path / 'sim'}: output directory exists and is not empty")


def test_json_error_keeps_user_text_as_typed_and_usage_errors_print_nothing_on_stdout(tmp_path):
    name = str(tmp_path / "[bold]a[/bold] :smile:.yaml")
    res = runner.invoke(app, ["simulate", name, "--json"])
    assert res.exit_code == 1
    assert _one_object(res.stdout) == {
        "error": f"error: {name}: config file not found (check the path)",
        "exit_code": 1,
    }
    assert res.stderr.strip() == f"error: {name}: config file not found (check the path)"
    res = runner.invoke(app, ["simulate", "--json"])  # missing argument: typer's usage error, exit 2
    assert res.exit_code == 2 and res.stdout == ""


def test_synth_and_example_json(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "synth-sample.yaml").read_text())
    cfg["duration_s"] = 1.0
    cfg["output_dir"] = str(tmp_path / "logs")
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(cfg))
    doc = _one_object(runner.invoke(app, ["synth", str(p), "--json"]).stdout)
    assert doc["command"] == "synth" and doc["results"] == str(tmp_path / "logs")
    assert [f.rsplit("/", 1)[-1] for f in doc["files"]] == ["sample_short.csv", "sample_long.csv"]
    res = runner.invoke(app, ["example", "quickstart", str(tmp_path / "q"), "--json"])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    assert doc["run"] == ["pamid", "identify", str(tmp_path / "q" / "quickstart.yaml")]
    assert all((tmp_path / "q").joinpath(f.split("/q/", 1)[-1]).is_file() for f in doc["files"])
    listed = _one_object(runner.invoke(app, ["example", "--list", "--json"]).stdout)
    assert {e["name"]: e["command"] for e in listed["examples"]}["quickstart"] == "identify"


def test_tune_controller_and_control_json(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["simulation"]["duration_s"] = 1.0
    cfg["scenarios"] = cfg["scenarios"][:1]
    cfg["ga"] = {"population": 4, "generations": 1}
    cfg["output_dir"] = str(tmp_path / "tune")
    p = tmp_path / "tune.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["tune-controller", str(p), "--json"])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    metrics = json.loads((tmp_path / "tune" / "metrics.json").read_text())
    assert doc["command"] == "tune-controller" and doc["fitness"] == metrics["fitness"]
    assert doc["scenarios"] == metrics["scenarios"] and doc["generations"] == 1
    assert doc["gains"] == yaml.safe_load((tmp_path / "tune" / "gains.yaml").read_text())["gains"]
    res = runner.invoke(
        app, ["control", str(p), "-g", str(tmp_path / "tune" / "gains.yaml"), "--json", "-o", str(tmp_path / "c")]
    )
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    assert doc["command"] == "control"
    assert doc["fitness"] == json.loads((tmp_path / "c" / "metrics.json").read_text())["fitness"]


def test_shell_completion_is_on(monkeypatch):
    res = runner.invoke(app, ["--help"], terminal_width=140)
    assert "--install-completion" in res.output and "--show-completion" in res.output
    # the shell named, not detected from the parent processes (which a test worker may not reveal)
    monkeypatch.setenv("_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION", "1")
    res = runner.invoke(app, ["--show-completion", "bash"], prog_name="pamid")
    assert res.exit_code == 0 and "_PAMID_COMPLETE=complete_bash" in res.output, (res.output, res.exception)
    res = runner.invoke(
        app,
        [],
        prog_name="pamid",
        env={"_PAMID_COMPLETE": "complete_bash", "COMP_WORDS": "pamid sim", "COMP_CWORD": "1"},
    )
    assert res.output.split() == ["simulate"]


def test_simulate_twice_into_its_default_folder(tiny_config, tmp_path):
    """docs/index.md's sequence: a replay with the defaults, then one with a parameter file,
    both into the default folder <output_dir>-simulate."""
    folder = tmp_path / "out-simulate"
    first = runner.invoke(app, ["simulate", str(tiny_config), "-q"])
    assert first.exit_code == 0, first.output
    before = json.loads((folder / "metrics.json").read_text())["fitness"]
    params = tmp_path / "p.yaml"
    params.write_text("J_S: 17000\n")
    second = runner.invoke(app, ["simulate", str(tiny_config), "-p", str(params), "--defaults", "--json"])
    assert second.exit_code == 0, second.output
    doc = _one_object(second.stdout)
    assert doc["results"] == str(folder) and doc["params"]["J_S"] == 17000
    assert json.loads((folder / "metrics.json").read_text())["fitness"] == doc["fitness"] != before
    # a file that simulate did not write makes the folder the user's: refused as before
    (folder / "notes.txt").write_text("mine")
    third = runner.invoke(app, ["simulate", str(tiny_config), "-q"])
    assert third.exit_code == 1 and "--force" in third.stderr
    assert (folder / "notes.txt").read_text() == "mine"
    # an explicit --out is checked as before
    other = str(tmp_path / "mine")
    assert runner.invoke(app, ["simulate", str(tiny_config), "-q", "-o", other]).exit_code == 0
    assert runner.invoke(app, ["simulate", str(tiny_config), "-q", "-o", other]).exit_code == 1


def test_circle_figure_draws_each_reference_over_its_own_load(tmp_path):
    from pamid.reproduce.experiments import paper_rows, paper_value
    from pamid.reproduce.report import _figures, circle_groups

    m = {"values": {r["id"]: {"nominal": 1.0, "realistic": 2.0} for r in paper_rows()}}
    groups = circle_groups(m)
    assert [g[0] for g in groups] == ["zero load (Table 10)", "0.91 kg (Table 11)"]
    for (_, labels, series), table in zip(groups, ("t10", "t11"), strict=True):
        paper = dict(series)["paper"]
        assert paper == [paper_value(f"{table}.{c}.contour.{q}") for c in ("hosmc", "pid") for q in ("max", "rmse")]
        assert len(paper) == len(labels) and [n for n, _ in series] == ["paper", "nominal", "realistic"]
    paths = _figures(m, tmp_path)
    assert (tmp_path / "circle.png") in paths and (tmp_path / "circle.png").stat().st_size > 0


@pytest.mark.parametrize(
    "command", ["identify", "simulate", "assess", "synth", "control", "tune-controller", "example", "reproduce"]
)
def test_every_command_takes_json_verbose_and_quiet(command):
    res = runner.invoke(app, [command, "--help"], terminal_width=200)
    assert res.exit_code == 0
    assert "--json" in res.output and "--verbose" in res.output and "-v" in res.output
    assert "--quiet" in res.output


def test_example_and_control_quiet_print_only_their_last_line(tmp_path, root):
    res = runner.invoke(app, ["example", "quickstart", str(tmp_path / "q"), "--quiet"])
    assert res.exit_code == 0, res.output
    # (rich may wrap a long path anywhere: compare without whitespace)
    assert "".join(res.output.split()) == f"runit:pamididentify{tmp_path / 'q' / 'quickstart.yaml'}".replace(" ", "")
    res = runner.invoke(app, ["control", str(root / "configs" / "hosmc-paper.yaml"), "-o", str(tmp_path / "c"), "-q"])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert text.startswith("fitness (weighted theta1 RMSE)") and text.count("fitness") == 1 and "scenario" not in text
    assert (tmp_path / "c" / "metrics.json").exists()


def test_reproduce_json_is_its_metrics(tmp_path, monkeypatch):
    """The command's JSON from the folder that ``pamid.reproduce.reproduce`` writes (a stand-in
    here: the experiments themselves are the slow test of tests/test_reproduce.py)."""
    import pamid.reproduce

    m = {
        "quick": True,
        "elapsed_s": 1.5,
        "trends": [{"claim": "x", "paper": True, "nominal": False, "realistic": True}],
        "values": {"t6.20ms.rmse": {"nominal": 0.1}},
    }

    def fake(quick, out_dir, force, log):
        log("Table 6: [red]not markup[/red]")
        out_dir.mkdir()
        (out_dir / "metrics.json").write_text(json.dumps(m))
        (out_dir / "report.md").write_text("# report\n")
        return out_dir

    monkeypatch.setattr(pamid.reproduce, "reproduce", fake)
    res = runner.invoke(app, ["reproduce", "--quick", "--out", str(tmp_path / "r"), "--json"])
    assert res.exit_code == 0, res.output
    doc = _one_object(res.stdout)
    assert doc["command"] == "reproduce" and doc["report"] == str(tmp_path / "r" / "report.md")
    assert doc["trends"] == m["trends"] and doc["values"] == m["values"] and doc["elapsed_s"] == 1.5
    assert doc["files"] == ["metrics.json", "report.md"]
    assert "Table 6: [red]not markup[/red]" in res.stderr

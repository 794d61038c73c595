"""`pamid reproduce --quick` end to end (the CI smoke test of the paper's experiments)."""

from __future__ import annotations

import json

import pytest

from typer.testing import CliRunner

from pamid.cli import app


@pytest.mark.slow
def test_reproduce_quick_writes_the_report(tmp_path):
    out = tmp_path / "reproduce"
    r = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("report.md", "report.html", "metrics.json", "controllers.png", "circle.png"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["quick"] is True
    for key in ("table4", "table5", "table6", "table8_9", "tables10_12"):
        assert key in m
    # the numbers in the report are the metrics' (spot checks), and every trend is judged
    md = (out / "report.md").read_text()
    assert f"{m['table6']['results']['20 ms']['rmse_deg']:.4g}" in md
    assert md.count("reproduced") >= 7
    assert "data:image/png;base64," in (out / "report.html").read_text()
    # Table 6's trend holds in simulation: coarser sampling, larger error
    t6 = m["table6"]["results"]
    assert t6["20 ms"]["rmse_deg"] > t6["10 ms"]["rmse_deg"]
    # an existing report folder is refused with one line
    again = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert again.exit_code == 1 and "--force" in again.output

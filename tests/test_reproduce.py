"""`pamid reproduce --quick` end to end (the CI smoke test of the paper's experiments), and
the paper's tables as the package carries them."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pamid.cli import app
from pamid.reproduce.experiments import paper_rows, paper_value


def test_the_package_carries_every_compared_number_of_tables_4_to_12():
    rows = paper_rows()
    assert {r["table"] for r in rows} == {4, 5, 6, 7, 8, 9, 10, 11, 12, "abstract"}
    assert len({r["id"] for r in rows}) == len(rows)
    for r in rows:
        assert r["source"] in ("arm", "simulation", "setting") and isinstance(r["value"], (int, float)), r
        assert set(r) == {"id", "table", "row", "quantity", "unit", "value", "source"}, r
    # spot checks against the paper's text
    assert (paper_value("t6.20ms.max"), paper_value("t6.20ms.rmse")) == (2.089, 0.51468)
    assert (paper_value("t6.10ms.max"), paper_value("t6.10ms.rmse")) == (0.402, 0.12895)
    assert paper_value("t8.hosmc.long.rmse") == 0.090299 and paper_value("t12.pid.rmse") == 1.6673
    assert paper_value("t7.J_L") == 276077 and paper_value("t9.tsmc.beta1") == 4878.4087
    assert sum(r["table"] == 8 for r in rows) == 8 and sum(r["table"] == 10 for r in rows) == 8


@pytest.mark.slow
def test_reproduce_quick_writes_the_report(tmp_path):
    out = tmp_path / "reproduce"
    r = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("report.md", "report.html", "metrics.json", "controllers.png", "circle.png"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["quick"] is True
    md = (out / "report.md").read_text()
    # every paper row has pamid's nominal value, and every closed-loop row its realistic one
    for row in paper_rows():
        got = m["values"][row["id"]]
        assert got["nominal"] is not None, row["id"]
        if row["table"] != 4 and row["id"] not in ("t5.lambda", "t5.G", "t5.phi"):
            assert got["realistic"] is not None, row["id"]
    assert f"{m['values']['t6.20ms.rmse']['nominal']:.4g}" in md
    assert f"{m['values']['t8.hosmc.short.rmse']['realistic'] / 0.11126:.3g}" in md
    low = md.lower()
    for phrase in ("n/a", "workspace", "issue", "could not be retrieved"):
        assert phrase not in low, phrase
    assert "doi:10.3390/act10030066" in md
    assert len(m["trends"]) == 8 and all({"paper", "nominal", "realistic"} <= set(t) for t in m["trends"])
    assert "data:image/png;base64," in (out / "report.html").read_text()
    # Table 6's trend holds on the nominal plant: coarser sampling, larger error
    v = m["values"]
    assert v["t6.20ms.rmse"]["nominal"] > v["t6.10ms.rmse"]["nominal"]
    # the realistic plant is worse than the nominal one for the paper's HOSMC (Table 8)
    assert v["t8.hosmc.short.rmse"]["realistic"] > v["t8.hosmc.short.rmse"]["nominal"]
    # an existing report folder is refused with one line
    again = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert again.exit_code == 1 and "--force" in again.output

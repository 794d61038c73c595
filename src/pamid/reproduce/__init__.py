"""``pamid reproduce``: the paper's experiments in simulation, side by side with its tables (every
value of ``paper_tables.yaml``, on the nominal and the realistic plant).

>>> from pamid.reproduce import reproduce
>>> path = reproduce(quick=True, out_dir="reproduce")        # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pamid.reproduce.experiments import FULL, PAPER, QUICK, run_all
from pamid.reproduce.report import write_report

__all__ = ["reproduce", "run_all", "write_report", "QUICK", "FULL", "PAPER"]


def reproduce(
    quick: bool = True, out_dir: str | Path = "reproduce", force: bool = False, log: Callable[[str], None] = print
) -> Path:
    """Run the experiments and write the report into ``out_dir`` as one result set (the folder
    is checked before the long run: :mod:`pamid.io.runs`); returns the output folder."""
    from pamid.io.runs import run_folder
    from pamid.io.writers import publish_set

    with run_folder(out_dir, command="reproduce", force=force) as run:
        metrics = run_all(quick=quick, log=log)
        return publish_set(run.path, lambda stage: write_report(metrics, stage, force=True), command="reproduce")

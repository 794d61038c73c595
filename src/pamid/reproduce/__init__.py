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
    """Run the experiments and write the report; returns the output folder."""
    from pamid.io.writers import prepare_output_dir

    prepare_output_dir(out_dir, force)  # refuse an existing folder before the long run
    metrics = run_all(quick=quick, log=log)
    return write_report(metrics, out_dir, force=True)

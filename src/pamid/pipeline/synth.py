"""``pamid synth``: synthetic logs of a model with known parameters."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pamid.config import SynthConfig, load_synth_config
from pamid.io.params import MISSING_HINT_CONFIG, load_params

# ---------------------------------------------------------------- synth


def synth(
    config: SynthConfig | str | Path,
    *,
    overrides: Mapping | None = None,
    out_dir: str | Path | None = None,
    force: bool = False,
) -> list[Path]:
    """Write synthetic logs made from a parameter set and an excitation; returns their paths.

    The model's own generator (the arm: ``excitation:``) or, with ``inputs:``, open-loop
    waveforms on the model's inputs (:mod:`pamid.synthesis.openloop`). Every output file is
    checked before anything is simulated.
    """
    from pamid.errors import OutputError
    from pamid.io.logs import log_frame, write_log
    from pamid.sim.replay import substeps_for
    from pamid.synthesis import closed_loop_synth
    from pamid.synthesis.openloop import open_loop_logs

    cfg = (
        config if isinstance(config, SynthConfig) else load_synth_config(config, dict(overrides) if overrides else None)
    )
    desc = cfg.descriptor
    model = cfg.build_model()
    spec = model.params
    if isinstance(cfg.parameters, Path):
        given = load_params(cfg.parameters, spec, desc.name, missing_hint=MISSING_HINT_CONFIG)
    else:
        given = dict(cfg.parameters)
    theta_si = spec.to_si(spec.from_dict(given))
    rng = np.random.default_rng(cfg.seed)
    dt = cfg.sample_time_ms * 1e-3
    sub = substeps_for(dt, cfg.step_ms * 1e-3)
    out = Path(out_dir) if out_dir is not None else cfg.output_dir
    if out.exists() and not out.is_dir():
        raise OutputError(
            "output path exists and is not a directory", where=str(out), hint="give --out a folder for the logs"
        )
    targets = [lg.path if lg.path.is_absolute() else out / lg.path for lg in cfg.logs]
    from pamid.io.writers import owned_files, read_set

    for path in targets:
        if path.exists() and not force:
            raise OutputError("file exists", where=str(path), hint="pass --force to overwrite")
        entry = owned_files(read_set(path.parent)).get(path.name)
        if entry is not None and os.path.lexists(path):  # another command's result, not a log
            raise OutputError(
                f"is a result of pamid {entry.get('command') or 'a command'} in its run folder; synth does not "
                "overwrite results",
                where=str(path),
                hint="give the log another path or name",
            )
    make = open_loop_logs if cfg.open_loop else closed_loop_synth(desc)
    assert make is not None and cfg.format is not None  # the config's validation: a generator, a format
    p_atm = getattr(model, "p_atm", 101_300.0)
    paths = []
    for (_lg, time_s, signals), path in zip(make(cfg, model, theta_si, rng, dt, sub), targets, strict=True):
        paths.append(write_log(path, log_frame(cfg.format, time_s, signals, p_atm), force=force))
    return paths

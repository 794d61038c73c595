"""A checkpoint reads only its own files."""

from __future__ import annotations

import json
import pathlib

import pytest

from pamid import api
from pamid.errors import CheckpointError
from pamid.ga import load_checkpoint

from .hostile import small_config, write


@pytest.fixture(scope="module")
def checkpoint(root, tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt")
    cfg = small_config(root, d)
    cfg["ga"] = {"population": 6, "generations": 1, "checkpoint_every": 1}
    p = write(d, cfg)
    api.identify(p, checkpoint_dir=d / "run" / "checkpoint")
    return p, d / "run" / "checkpoint"


@pytest.mark.parametrize("npz", ["../../../../etc/hostname", "/etc/hostname", "../other/checkpoint-000001-0123456789ab.npz",
                                 "sub/checkpoint-000001-0123456789ab.npz", "checkpoint.json", "", "x.npz"])
def test_a_checkpoint_reads_only_its_own_files(checkpoint, tmp_path, monkeypatch, npz):
    """A checkpoint whose json named "npz": "../../../../etc/hostname" was read from outside its folder."""
    _, src = checkpoint
    folder = tmp_path / "run" / "checkpoint"
    folder.mkdir(parents=True)
    meta = json.loads((src / "checkpoint.json").read_text())
    for f in src.glob("*.npz"):
        (folder / f.name).write_bytes(f.read_bytes())
    meta["npz"] = npz
    (folder / "checkpoint.json").write_text(json.dumps(meta))
    opened = []
    real = pathlib.Path.read_bytes

    def spy(self):
        opened.append(self)
        return real(self)

    monkeypatch.setattr(pathlib.Path, "read_bytes", spy)
    with pytest.raises(CheckpointError, match="a checkpoint reads only its own files"):
        load_checkpoint(folder)
    assert opened == []

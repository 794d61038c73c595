"""A damaged checkpoint is one CheckpointError line, on load and on ``--resume``."""

from __future__ import annotations

import copy
import hashlib
import io
import json
import shutil

import numpy as np
import pytest
from hypothesis import given, strategies as st

from pamid import api
from pamid.errors import CheckpointError
from pamid.ga import load_checkpoint
from pamid.ga.engine import HISTORY_KEYS

from .hostile import HOSTILE, invoke, one_error_line, small_config, write


@pytest.fixture(scope="module")
def made(root, tmp_path_factory):
    """A config and the checkpoint of its 1-generation run."""
    d = tmp_path_factory.mktemp("made")
    cfg = small_config(root, d)
    cfg["ga"] = {"population": 6, "generations": 1, "checkpoint_every": 1}
    p = write(d, cfg)
    api.identify(p, checkpoint_dir=d / "run" / "checkpoint")
    folder = d / "run" / "checkpoint"
    meta = json.loads((folder / "checkpoint.json").read_text())
    blob = (folder / meta["npz"]).read_bytes()
    with np.load(io.BytesIO(blob)) as z:
        arrays = {k: z[k] for k in z.files}
    return p, meta, arrays, blob


def damaged(tmp_path, made, meta=None, arrays=None, raw_json=None, allow_pickle=False):
    """A copy of the made checkpoint in tmp_path/run/checkpoint with its json or arrays replaced
    (the npz's name and hash kept consistent, so that only the damage itself is wrong)."""
    _, meta0, _, blob = made
    folder = tmp_path / "run" / "checkpoint"
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    meta = copy.deepcopy(meta0) if meta is None else meta
    if arrays is not None:
        buf = io.BytesIO()
        np.savez(buf, **arrays, allow_pickle=allow_pickle)
        blob = buf.getvalue()
        meta["npz_sha256"] = hashlib.sha256(blob).hexdigest()
    (folder / meta0["npz"]).write_bytes(blob)
    (folder / "checkpoint.json").write_text(raw_json if raw_json is not None else json.dumps(meta))
    return folder


def resume_line(made, folder) -> str:
    p = made[0]
    res = invoke("identify", p, "--quiet", "--resume", folder.parent)
    return one_error_line(res.output, res.exit_code)


def _without(d, key):
    d = copy.deepcopy(d)
    d.pop(key)
    return d


def _with(d, key, value):
    d = copy.deepcopy(d)
    d[key] = value
    return d


JSON_DAMAGE = {
    "a list": lambda m: [m],
    "a number": lambda m: 5,
    "no rng": lambda m: _without(m, "rng"),
    "rng not a mapping": lambda m: _with(m, "rng", "PCG64"),
    "no rng state": lambda m: _with(m, "rng", {}),
    "wrong rng": lambda m: _with(m, "rng", {"state": {**m["rng"]["state"], "bit_generator": "MT19937"}}),
    "rng state garbage": lambda m: _with(m, "rng", {"state": {"bit_generator": "PCG64", "state": "x"}}),
    "generation abc": lambda m: _with(m, "generation", "abc"),
    "generation bool": lambda m: _with(m, "generation", True),
    "generation negative": lambda m: _with(m, "generation", -1),
    "no generation": lambda m: _without(m, "generation"),
    "best_fitness text": lambda m: _with(m, "best_fitness", "high"),
    "no fingerprint": lambda m: _without(m, "fingerprint"),
    "npz a number": lambda m: _with(m, "npz", 3),
}


@pytest.mark.parametrize("damage", list(JSON_DAMAGE))
def test_damaged_json_is_one_line(made, tmp_path, damage):
    folder = damaged(tmp_path, made, meta=JSON_DAMAGE[damage](copy.deepcopy(made[1])))
    with pytest.raises(CheckpointError) as exc:
        load_checkpoint(folder)
    assert "\n" not in str(exc.value) and "checkpoint" in str(exc.value)
    assert "damaged checkpoint" in resume_line(made, folder)


def test_json_that_is_not_json_is_one_line(made, tmp_path):
    for raw in ["", "{", "[" * 100_000, "\x00\x01"]:
        folder = damaged(tmp_path, made, raw_json=raw)
        with pytest.raises(CheckpointError, match="unreadable checkpoint"):
            load_checkpoint(folder)
        assert "unreadable checkpoint" in resume_line(made, folder)


def _arrays(made, **change):
    arrays = {k: v.copy() for k, v in made[2].items()}
    for k, v in change.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    return arrays


NPZ_DAMAGE = {
    "object array": (dict(population=np.array([{"a": 1}, None], dtype=object)), True),
    "missing population": (dict(population=None), False),
    "missing history": (dict(history_best=None), False),
    "text array": (dict(fitness=np.array(["a"] * 6)), False),
    "bool array": (dict(best_x=np.ones(9, dtype=bool)), False),
    "complex array": (dict(fitness=np.ones(6, dtype=complex)), False),
    "population 1-d": (dict(population=np.zeros(54)), False),
    "fitness too short": (dict(fitness=np.zeros(5)), False),
    "best_x too long": (dict(best_x=np.zeros(10)), False),
    "history uneven": (dict(history_mean=np.zeros(7)), False),
    "population NaN": (dict(population=np.full((6, 9), np.nan)), False),
    "population outside [0, 1]": (dict(population=np.full((6, 9), 7.0)), False),
}


@pytest.mark.parametrize("damage", list(NPZ_DAMAGE))
def test_damaged_arrays_are_one_line(made, tmp_path, damage):
    change, pickle = NPZ_DAMAGE[damage]
    folder = damaged(tmp_path, made, arrays=_arrays(made, **change), allow_pickle=pickle)
    with pytest.raises(CheckpointError, match="damaged checkpoint"):
        load_checkpoint(folder)
    assert "damaged checkpoint" in resume_line(made, folder)


def test_a_population_of_another_size_is_refused_on_resume(made, tmp_path):
    """Consistent arrays of a population that is not the run's (the json's fingerprint still matching)."""
    n = made[2]["population"].shape[1]
    folder = damaged(tmp_path, made, arrays=_arrays(made, population=np.full((4, n), 0.5), fitness=np.zeros(4)))
    load_checkpoint(folder)  # consistent in itself
    assert "its population has shape (4, 9), the run's is (6, 9)" in resume_line(made, folder)


def test_an_npz_that_is_not_a_zip_is_one_line(made, tmp_path):
    folder = damaged(tmp_path, made)
    meta = json.loads((folder / "checkpoint.json").read_text())
    blob = b"not a zip at all"
    (folder / meta["npz"]).write_bytes(blob)
    meta["npz_sha256"] = hashlib.sha256(blob).hexdigest()
    (folder / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="the npz cannot be read"):
        load_checkpoint(folder)


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3),
    max_leaves=8,
)
KEYS = [
    "format",
    "fingerprint",
    "npz",
    "npz_sha256",
    "generation",
    "best_fitness",
    "evaluations",
    "stall",
    "elapsed_s",
    "rng",
    "extra",
]


@given(key=st.sampled_from(KEYS), value=JSONISH, drop=st.booleans())
@HOSTILE
def test_any_json_value_loads_or_is_a_checkpoint_error(made, tmp_path_factory, key, value, drop):
    meta = copy.deepcopy(made[1])
    if drop:
        meta.pop(key)
    else:
        meta[key] = value
    folder = damaged(tmp_path_factory.mktemp("j"), made, meta=meta)
    try:
        state, rng, _ = load_checkpoint(folder)
    except CheckpointError as exc:
        assert "\n" not in str(exc)
    else:
        np.random.PCG64().state = rng
        assert state.population.shape == made[2]["population"].shape


ARRAYS = ["population", "fitness", "best_x"] + [f"history_{k}" for k in HISTORY_KEYS]


@given(
    key=st.sampled_from(ARRAYS),
    dtype=st.sampled_from(["f8", "f4", "i8", "u1", "b1", "U3", "c16", "M8[s]"]),
    shape=st.lists(st.integers(0, 7), max_size=3),
)
@HOSTILE
def test_any_array_loads_or_is_a_checkpoint_error(made, tmp_path_factory, key, dtype, shape):
    folder = damaged(tmp_path_factory.mktemp("a"), made, arrays=_arrays(made, **{key: np.zeros(shape, dtype=dtype)}))
    try:
        load_checkpoint(folder)
    except CheckpointError as exc:
        assert "\n" not in str(exc)

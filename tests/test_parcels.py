"""Large items and outcomes of a local pool travel as files in /dev/shm (sas_pipe.parcels):
the same bytes arrive, the files are gone once read, the directory once the engine closes."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from sas_pipe import engine as engine_module
from sas_pipe import parcels
from sas_pipe.engine import Engine, EngineConfig
from tests import _engine_tasks as tasks

pytestmark = pytest.mark.skipif(not parcels.SHARED_MEMORY.is_dir(), reason="no /dev/shm")


def _payload(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {"A": rng.normal(size=(90, 90, 8)), "n": np.arange(50_000, dtype=np.int64),
            "f": rng.normal(size=7).astype(np.float32)}


def test_a_large_payload_round_trips_bit_for_bit(tmp_path):
    obj = {"stats": _payload(), "name": "grasp", "t": (1, 2.5)}
    sent = parcels.wrap(obj, str(tmp_path))
    assert isinstance(sent, parcels.Parcel)
    assert len(os.listdir(tmp_path)) == 1
    got = parcels.unwrap(sent)
    assert os.listdir(tmp_path) == []          # read once, then removed
    assert got["name"] == "grasp" and got["t"] == (1, 2.5)
    for k, v in obj["stats"].items():
        w = got["stats"][k]
        assert w.dtype == v.dtype and w.shape == v.shape and w.tobytes() == v.tobytes()
        assert w.flags.writeable


def test_small_payloads_and_no_folder_go_through_the_pipe(tmp_path):
    small = {"x": np.arange(10.0)}
    assert parcels.wrap(small, str(tmp_path)) is small
    big = _payload()
    assert parcels.wrap(big, None) is big
    assert parcels.unwrap(big) is big
    assert os.listdir(tmp_path) == []


def test_a_write_that_fails_falls_back_to_the_pipe(tmp_path):
    big = _payload()
    assert parcels.wrap(big, str(tmp_path / "gone")) is big


def test_a_pool_sends_large_items_and_outcomes_as_parcels(monkeypatch):
    sent, received = [], []

    def counted_wrap(obj, folder):
        out = parcels.wrap(obj, folder)
        sent.append(isinstance(out, parcels.Parcel))
        return out

    def counted_unwrap(obj):
        received.append(isinstance(obj, parcels.Parcel))
        return parcels.unwrap(obj)

    monkeypatch.setattr(engine_module, "wrap", counted_wrap)
    monkeypatch.setattr(engine_module, "unwrap", counted_unwrap)
    items = [_payload(s) for s in range(5)]
    with Engine(EngineConfig(workers=2, progress=False)) as pool:
        folder = pool._parcels
        out = [o for _, o in sorted(pool.iter(tasks.arrays_and_pid, items))]
        made = folder.path
        assert made is not None and os.path.isdir(made)
        assert os.listdir(made) == []           # every parcel read and removed
    assert not os.path.exists(made)             # and the directory with the engine
    assert sent == [True] * 5 and received == [True] * 5     # both ways by file
    assert {o.result["pid"] for o in out} - {os.getpid()}   # they ran in workers
    for item, o in zip(items, out):
        assert o.ok and o.item is item and o.result["writable"]
        for k, v in item.items():
            assert o.result[k].tobytes() == (v * 2).tobytes()


def test_the_directory_of_a_killed_stage_is_removed_by_the_next(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    orphan = tmp_path / f"sas-pipe-parcels-{dead}-x"
    orphan.mkdir()
    (orphan / "left").write_bytes(b"1")
    mine = tmp_path / f"sas-pipe-parcels-{os.getpid()}-y"   # a live stage's: kept
    mine.mkdir()
    d = parcels.ParcelDir(tmp_path)
    made = d.get()
    assert not orphan.exists() and mine.exists() and os.path.isdir(made)
    d.close()
    assert not os.path.exists(made)

import json
import os
import stat

import pytest

from sas_pipe.errors import RunDirError
from sas_pipe.fsutil import (
    atomic_directory,
    atomic_output,
    ensure_writable_dir,
    remove_stale_temps,
    update_manifest,
)


def test_atomic_output_renames_only_on_success(tmp_path):
    target = tmp_path / "out" / "a.bin"
    with atomic_output(target) as tmp:
        tmp.write_bytes(b"done")
        assert not target.exists()
    assert target.read_bytes() == b"done"
    assert list(target.parent.iterdir()) == [target]


def test_outputs_get_the_mode_of_an_ordinary_new_file(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "a.bin") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o644


def test_atomic_output_leaves_nothing_when_interrupted(tmp_path):
    target = tmp_path / "a.bin"
    with pytest.raises(KeyboardInterrupt), atomic_output(target) as tmp:
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_atomic_output_keeps_the_old_file_when_a_rewrite_fails(tmp_path):
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_bytes(b"new")
        raise RuntimeError
    assert target.read_bytes() == b"old"


def test_stale_temps_of_a_killed_process_are_removed(tmp_path):
    (tmp_path / ".tmp-demo.mcap.abc").write_bytes(b"x")
    (tmp_path / "demo.mcap").write_bytes(b"x")
    assert remove_stale_temps(tmp_path) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["demo.mcap"]


def test_unwritable_run_dir_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(RunDirError, match="file: is a file, where a directory must be"):
        ensure_writable_dir(blocker / "run")


def test_manifest_keeps_each_stage_under_its_own_key(tmp_path):
    update_manifest(tmp_path, "record", {"seed": 1})
    update_manifest(tmp_path, "select", {"rho": 0.95})
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["stages"] == {"record": {"seed": 1}, "select": {"rho": 0.95}}
    assert "sas_pipe_version" in manifest


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o755), (0o027, 0o750), (0o077, 0o700)])
def test_atomic_directory_gets_the_mode_of_an_ordinary_new_directory(tmp_path, umask, mode):
    """selection/ and report/ are written whole through a temp directory: it must end with
    the mode mkdir gives under the user's umask (mkdtemp's 0700 shut other users out)."""
    old = os.umask(umask)
    try:
        with atomic_directory(tmp_path / "out") as tmp:
            (tmp / "a.bin").write_bytes(b"x")
        with atomic_directory(tmp_path / "out") as tmp:   # replacing an existing one too
            (tmp / "b.bin").write_bytes(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == mode
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["b.bin"]


def test_a_manifest_record_that_changes_nothing_is_not_written(tmp_path):
    import json
    import os

    from sas_pipe.constants import MANIFEST_FILE
    from sas_pipe.fsutil import update_manifest

    update_manifest(tmp_path, "select", {"config": {"rho": 0.95}, "chosen": {"a": "X"}})
    path = tmp_path / MANIFEST_FILE
    os.utime(path, ns=(1_000_000_000, 1_000_000_000))     # a time no write would give
    update_manifest(tmp_path, "select", {"chosen": {"a": "X"}, "config": {"rho": 0.95}})
    assert path.stat().st_mtime_ns == 1_000_000_000
    update_manifest(tmp_path, "select", {"config": {"rho": 0.9}, "chosen": {"a": "X"}})
    assert path.stat().st_mtime_ns != 1_000_000_000
    assert json.loads(path.read_text())["stages"]["select"]["config"] == {"rho": 0.9}

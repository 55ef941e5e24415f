"""Helpers of the issue-30 fault tests (tests/faults/test_*_rows.py and friends)."""


from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from sas_pipe import constants as C
from sas_pipe.cli import main
from sas_pipe.robot.spangle.testing.featurize_log import LogSpec
from tests.abstractions.conftest import make_run  # noqa: F401  (a fixture, used by name)
from tests.evaluate.conftest import run_dir as evaluated_run  # noqa: F401  (a fixture)

FAST_RECORD = ["--config", "cameras=false", "--config", "max_duration_s=5", "--keep-failed"]


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _one_line(result) -> str:
    """The one error line on stderr (record's `kept:`/`repaired:` notes are not errors)."""
    assert "Traceback" not in result.output
    lines = [ln for ln in result.stderr.strip().splitlines()
             if not ln.startswith(("kept: ", "repaired: "))]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def _tables(run):
    return sorted(p.name for p in (run / C.FEATURES_DIR).glob("*.parquet"))


def _bytes(d, pattern="*"):
    return {p.name: p.read_bytes() for p in sorted(Path(d).glob(pattern)) if p.is_file()}


def _no_temps(run):
    return not [p for p in Path(run).rglob(".tmp-*")]


def _three_logs(make_run):  # noqa: F811
    return make_run(*(LogSpec(n_steps=6, demo_id=d) for d in ("a", "b", "c")))


def _attachment_data(log: Path, name: str) -> tuple[int, int]:
    """(offset, length) in the file of attachment `name`'s data."""
    from mcap.reader import make_reader

    with log.open("rb") as f:
        summary = make_reader(f).get_summary()
    for index in summary.attachment_indexes:
        if index.name == name:
            start = (index.offset + 9 + 16 + 4 + len(index.name.encode())
                     + 4 + len(index.media_type.encode()) + 8)
            return start, index.data_size
    raise AssertionError(f"{log} has no attachment {name}")


def _flip(path: Path, at: int, n: int = 64) -> None:
    data = bytearray(path.read_bytes())
    data[at:at + n] = bytes(b ^ 0xFF for b in data[at:at + n])
    path.write_bytes(bytes(data))

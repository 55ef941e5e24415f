"""The report stage: `report(run_dir, cfg)` -> RUN/report/{report.rrd, figures/, summary.md}."""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from sas_pipe import constants as C
from sas_pipe.artifacts import selection as S
from sas_pipe.artifacts.chain import (
    CHAIN_FILE,
    CHAIN_PATHS_FILE,
    chain_path,
    chain_paths_path,
    chain_section,
    read_chain,
)
from sas_pipe.artifacts.curves import CURVES_FILE, REFINE_DIR
from sas_pipe.artifacts.evaluation import (
    CRITERIA_FILE,
    EVALUATE_DIR,
    EVALUATION_FILE,
    PATHS_FILE,
    summary_section,
)
from sas_pipe.artifacts.feature_table import with_phase_skills
from sas_pipe.artifacts.segments import SEGMENTS_PATH, check_selection_segments, load_segments
from sas_pipe.artifacts.segments import apply as apply_segments
from sas_pipe.artifacts.selection import fitted_tables, load_phase_level, load_summary
from sas_pipe.digests import code_digest_of, file_digest
from sas_pipe.engine import progress_bar
from sas_pipe.errors import ConfigError, RunDirError
from sas_pipe.fsutil import (
    TMP_PREFIX,
    atomic_directory,
    ensure_writable_dir,
    remove_stale_temps,
    update_manifest,
    write_bytes_atomic,
)
from sas_pipe.programs.blob_detect import hue_of
from sas_pipe.programs.library import load_library
from sas_pipe.programs.params import parameters_of
from sas_pipe.report.assemble import assemble, with_summary
from sas_pipe.report.boundaries import read_boundaries
from sas_pipe.report.config import ReportConfig
from sas_pipe.report.demo_log import read_demo_log_file
from sas_pipe.report.features import blob_bindings, blob_boxes, detected_boxes, read_features
from sas_pipe.report.inputs import find_inputs
from sas_pipe.report.model import CHAIN_FIGURE
from sas_pipe.report.refine_curves import read_curves
from sas_pipe.report.rollouts import read_rollouts
from sas_pipe.report.selection import load_selection_outputs
from sas_pipe.robot.registry import DEFAULT_ROBOT, ROBOTS
from sas_pipe.runlock import locks_run

RECORDING_FILE = "report.rrd"
SUMMARY_FILE = "summary.md"
FIGURES_DIR = "figures"


@dataclass(frozen=True)
class ReportResult:
    """What report() wrote, and how long each part took (s)."""

    recording: Path
    summary: Path
    figures: list[Path]
    demo_id: str
    seconds: dict[str, float] = field(default_factory=dict)
    up_to_date: bool = False       # made from the same inputs, config and code: not redone


def camera_side(topic: str | None, cameras: Mapping[str, str] | None = None) -> str:
    """The camera whose image topic `topic` is, among the log's cameras (name -> its image
    topic, `DemoLog.camera_topics`; the default robot's when none are given): the first
    camera when it is none of them (featurize's default camera topic is the first's)."""
    cameras = cameras or ROBOTS[DEFAULT_ROBOT].camera_topics
    return next((name for name, t in cameras.items() if t == topic), next(iter(cameras)))


def image_size(cam: Any, fallback: tuple[int, int] | None) -> tuple[int, int]:
    """A camera's image (width, height) in pixels: its CameraInfo's, else the robot's camera
    size, else its first image's."""
    if cam.width_px and cam.height_px:
        return cam.width_px, cam.height_px
    if fallback is not None:
        return cam.width_px or fallback[0], cam.height_px or fallback[1]
    import cv2
    import numpy as np

    h, w = cv2.imdecode(np.frombuffer(cam.images[0], np.uint8), cv2.IMREAD_UNCHANGED).shape[:2]
    return w, h


def selection_hues(config: Mapping[str, Any]) -> dict[str, int]:
    """The blob colours (binding -> OpenCV hue) of the library the selection was made with (its
    config's `abstractions`; the packaged library's when it names none)."""
    colours = parameters_of("sensor", "blob",
                            load_library(config.get("abstractions")).parameters)
    return {name: hue_of(tuple(rgb)) for name, rgb in colours.get("colours_rgb", {}).items()}


def check_selection_current(run_dir: Path) -> None:
    """Refuse a selection made from other inputs than the run now holds: a feature table
    added, removed or changed in content (SHA-256, so a touched table is current and a table
    with other bytes of the same size is not), or another abstraction library. Its counts and
    choices would be reported as if they were this run's. A table select left out (the batch
    policy) counts as an input: it is named in the selection."""
    summary = load_summary(run_dir)
    config = summary.get("config", {})
    features_dir = Path(config.get("features_dir") or run_dir / C.FEATURES_DIR)
    present = {p.name: p for p in sorted(features_dir.glob("*.parquet"))
               if p.is_file() and not p.name.startswith(TMP_PREFIX)}
    inputs = summary.get("inputs", {})
    # A selection from before digests were recorded: its file names are all there is to compare.
    recorded = inputs.get("tables") or dict.fromkeys(summary.get("files", present), None)
    gone = sorted(set(recorded) - set(present))
    new = sorted(set(present) - set(recorded))
    changed = sorted(n for n, digest in recorded.items()
                     if digest is not None and n in present and file_digest(present[n]) != digest)
    library = inputs.get("library")
    library_changed = library is not None and file_digest(
        load_library(config.get("abstractions")).path) != library
    what = "; ".join(part for part in (
        f"{len(gone)} table(s) removed since (first {gone[0]})" if gone else "",
        f"{len(new)} added since (first {new[0]})" if new else "",
        f"{len(changed)} changed since (first {changed[0]})" if changed else "",
        "the abstraction library changed since" if library_changed else "") if part)
    if what:
        raise RunDirError(run_dir, f"the selection is out of date ({what})",
                          f"run `sas-pipe select {run_dir}` again first")


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the code a report is made by: this module and every sas_pipe module it imports,
    transitively (the recording, the figures, the blob detector, the readers)."""
    return code_digest_of([Path(__file__)], data_files=())


def report_inputs(run_dir: Path, log_path: Path, features_path: Path,
                  segments: str) -> dict[str, str | None]:
    """The SHA-256 of every file a report reads, by its path in the run (None: absent): the
    shown demonstration's log and table, the selection, the evaluation, the learning curves
    and, with --segments auto, the detected segments. The other feature tables are the
    selection's (selection.json holds their digests, and check_selection_current compares)."""
    files = {"log": log_path, "features": features_path,
             **{f"{C.SELECTION_DIR}/{n}": run_dir / C.SELECTION_DIR / n
                for n in (S.SELECTION_FILE, S.TRENDS_FILE, S.FITS_FILE, S.SUMMARY_FILE,
                          S.CURVE_FILE)},
             **{f"{EVALUATE_DIR}/{n}": run_dir / EVALUATE_DIR / n
                for n in (EVALUATION_FILE, CRITERIA_FILE, PATHS_FILE)},
             f"{EVALUATE_DIR}/{CHAIN_FILE}": chain_path(run_dir),
             f"{EVALUATE_DIR}/{CHAIN_PATHS_FILE}": chain_paths_path(run_dir),
             f"{REFINE_DIR}/{CURVES_FILE}": run_dir / REFINE_DIR / CURVES_FILE}
    if segments == "auto":
        files[str(SEGMENTS_PATH)] = run_dir / SEGMENTS_PATH
    return {name: file_digest(path) if path.exists() else None for name, path in files.items()}


def _key_config(cfg: ReportConfig) -> dict:
    """The settings a report's content depends on, as they read back from the manifest
    (opening the viewer is not content)."""
    conf = json.loads(json.dumps(asdict(cfg)))
    conf.pop("spawn", None)
    return conf


def _read_manifest_entry(run_dir: Path) -> dict:
    try:
        entry = json.loads((run_dir / C.MANIFEST_FILE).read_text())["stages"]["report"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        return {}
    return entry if isinstance(entry, dict) else {}


def up_to_date(run_dir: Path, cfg: ReportConfig, demo_id: str,
               inputs: dict[str, str | None]) -> ReportResult | None:
    """The report in RUN/report/, if the manifest says it was made from these inputs (by
    content), for this demonstration, with these settings and this code, and its files are all
    there; else None."""
    entry = _read_manifest_entry(run_dir)
    config = entry.get("config")
    if (entry.get("inputs") != inputs or entry.get("code") != code_digest()
            or entry.get("demo_id") != demo_id or not isinstance(config, dict)):
        return None
    config = dict(config)
    config.pop("spawn", None)
    if config != _key_config(cfg):
        return None
    files = [run_dir / f for f in entry.get("files", [])]
    rrd, summary = run_dir / C.REPORT_DIR / RECORDING_FILE, run_dir / C.REPORT_DIR / SUMMARY_FILE
    if rrd not in files or summary not in files or not all(f.is_file() for f in files):
        return None
    figures = [f for f in files if f not in (rrd, summary)]
    return ReportResult(rrd, summary, figures, demo_id, up_to_date=True)


@locks_run("report")
def report(run_dir: str | Path, cfg: ReportConfig | None = None, *,
           force: bool = False, progress: bool = False) -> ReportResult:
    """Write the Rerun recording, the PNG figures and summary.md for one demonstration.

    A report made from the same inputs (`report_inputs`, by content), with the same settings
    and the same code (`code_digest`) is up to date: nothing is written (`force`: make it
    again anyway). `progress`: draw the project's progress bar on stderr (the CLI's, unless
    -q or not a terminal)."""
    cfg = cfg or ReportConfig()

    clock = time.perf_counter()
    seconds: dict[str, float] = {}

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[name] = now - clock
        clock = now

    inputs = find_inputs(run_dir, cfg.demo_id, cfg.logs)
    check_selection_current(Path(run_dir))
    check_selection_segments(run_dir, cfg.segments, load_summary(run_dir))
    key = report_inputs(Path(run_dir), inputs.log_path, inputs.features_path, cfg.segments)
    done = None if force else up_to_date(Path(run_dir), cfg, inputs.demo_id, key)
    if done is not None:
        if cfg.spawn:
            from sas_pipe.report import recording
            recording.spawn_viewer(done.recording)
        return done
    from sas_pipe.report import recording  # Rerun is imported only when a report is made
    final_dir = Path(run_dir) / C.REPORT_DIR
    ensure_writable_dir(final_dir.parent)
    remove_stale_temps(final_dir.parent)
    sel = load_selection_outputs(run_dir)
    features = read_features(inputs.features_path)
    boundaries, shown = None, None
    if cfg.segments == "auto":   # the selection's segments are the detected skills
        detected = load_segments(run_dir)
        boundaries = read_boundaries(fitted_tables(run_dir), detected)
        shown = next((b for b in boundaries if b.demo_id == inputs.demo_id), None)
        features = replace(features, frame=apply_segments(features.frame, detected).sort("t"))
    elif cfg.segments == "phases":   # the selection's segments are the phase level's skills
        level = load_phase_level(run_dir)
        features = replace(features, frame=with_phase_skills(features.frame, level,
                                                             inputs.features_path))
    demo = read_demo_log_file(inputs.log_path, inputs.demo_id)
    lap("read")
    if cfg.blob_camera is not None and cfg.blob_camera not in demo.camera_topics:
        raise ConfigError("blob_camera", cfg.blob_camera,
                          f"one of robot {demo.robot.name!r}'s cameras "
                          f"({', '.join(demo.camera_topics) or 'none'})")
    blob_camera = cfg.blob_camera or camera_side(features.camera_topic, demo.camera_topics)
    content = assemble(features, sel, demo_id=inputs.demo_id, run_dir=str(run_dir),
                       blob_camera=blob_camera)
    lap("assemble")
    jobs = []
    if cfg.figures:
        from sas_pipe.report.figures import figure_jobs  # matplotlib: only for figures

        n_demos = max((s.n_demos for s in content.summaries), default=0)
        n_draws = (sel.info.get("config") or {}).get("bootstrap_draws")
        jobs = figure_jobs(content, n_demos, boundaries, n_draws, read_chain(run_dir))
    # The figures take most of a report's time (about 1 s each): the bar counts them.
    with progress_bar(2 + len(jobs), "report", progress, steps=True) as bar:
        bar.update(0, "blob detection")
        # Boxes: the blob program's detector on every frame of both cameras (the table holds
        # only centroids and sizes, and a centroid is not a box's centre once a blob is clipped
        # by the image edge or foreshortened). Points: the table's centroids, on its camera.
        boxes, centroids = {}, {}
        bindings = blob_bindings(features.frame.columns)
        hues = selection_hues(sel.info.get("config") or {})
        for side, cam in demo.cameras.items():
            if bindings:
                boxes[side] = detected_boxes(cam.t_s, cam.images, bindings,
                                             f"{inputs.log_path} ({side} camera)", hues)
            if side == blob_camera:
                width, height = image_size(cam, demo.robot.camera_size_px)
                centroids[side] = blob_boxes(features, width, height)
        bar.update(1, "figures" if jobs else "recording")
        lap("blobs")
        rollouts = read_rollouts(run_dir)
        curves = read_curves(run_dir)
        # The recording, the figures and the summary are one report: they are built in a temp
        # directory that replaces report/ whole, so a failed report keeps the previous one,
        # and a report without figures leaves none of an earlier report's behind.
        with atomic_directory(final_dir) as out_dir:
            figure_names = []
            for i, job in enumerate(jobs):
                job.draw(out_dir / FIGURES_DIR)
                figure_names.append(f"{FIGURES_DIR}/{job.name}")
                bar.update(1, "figures" if i + 1 < len(jobs) else "recording")
            lap("figures")
            links: dict[str | None, list[str]] = {}
            for job, name in zip(jobs, figure_names):
                links.setdefault(job.segment, []).append(name)
            content = with_summary(content, sel, str(run_dir), links)
            recording.write_recording(out_dir / RECORDING_FILE, demo, boxes, content,
                                      centroids, rollouts, curves, shown)
            write_bytes_atomic(out_dir / SUMMARY_FILE,
                               (content.summary_markdown + summary_section(run_dir)
                                + chain_section(run_dir, next(
                                    (n for n in figure_names if n.endswith(CHAIN_FIGURE)),
                                    None))).encode())
            bar.update(1, "done")
            lap("recording")
    rrd, summary = final_dir / RECORDING_FILE, final_dir / SUMMARY_FILE
    figures = [final_dir / name for name in figure_names]
    update_manifest(run_dir, "report", {"config": asdict(cfg), "demo_id": inputs.demo_id,
                                        "files": [str(p.relative_to(run_dir)) for p in
                                                  [rrd, summary, *figures]],
                                        "inputs": key, "code": code_digest()})
    if cfg.spawn:
        recording.spawn_viewer(rrd)
    return ReportResult(rrd, summary, figures, inputs.demo_id, seconds)

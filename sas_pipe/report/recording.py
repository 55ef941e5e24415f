"""The Rerun recording: every Rerun call of the project is in this module and `readback.py`.

Layout (entity paths), all on the `sim_time` timeline (the demonstration's simulation time, s):
  /world                              3D scene, z up, from /tf
  /world/<tf frame>                   Transform3D over time (Spangle's base_link, door, ...)
  /world/path                         the base's path on the floor (static line strip)
  /world/room                         walls and floor (wireframe), from the log's room model
  /world/<tf frame>/model             the link that frame follows (the robot's frame_models)
  /world/<base frame>/sonar          one arrow per sonar, from the base to the echo
  /world/<camera frame>               Pinhole (from CameraInfo); /image the PNGs, /blobs the
                                      blob detector's boxes, /blob_features the table's centroids
  /segment                            the current skill segment (a text document per change)
  /trends/<segment>/<abstraction>     error after every sample (also on `segment_step`)
  /trend_excess/<segment>/<abstraction>  the same minus the lowest eligible error at that sample
  /policy/<segment>/<var>/{demonstrated,fitted}
  /summary                            the summary table (markdown)
  /rollouts/<segment>/<demo>/<role>/{base,wrist}   evaluate's rollouts (static line strips):
                                      the replayed demonstration beside each fitted policy's
                                      executed path, from every held-out start state;
                                      <segment> "chain": evaluate --chain's episodes, the
                                      chained policies beside the demonstration
  /refine/<segment>/<space>/<start>/{success_rate,mean_return}   refine's learning curves, on
                                      the `episode` timeline (explored episodes run)
Series (images, poses, scans, boxes, trends, policies) go in with `send_columns`, one call per
entity, never one `log` per row.
"""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from sas_pipe.fsutil import atomic_output
from sas_pipe.report.boundaries import DemoBoundaries
from sas_pipe.report.demo_log import DemoLog
from sas_pipe.report.features import BlobBoxes
from sas_pipe.report.model import ReportContent, Trend
from sas_pipe.report.refine_curves import Curve
from sas_pipe.report.rollouts import Rollout
from sas_pipe.report.scene import ROOM_ATTACHMENT, Shapes, frame_shapes, room_shapes

APPLICATION_ID = "sas_pipe_report"
TIMELINE = "sim_time"
STEP_TIMELINE = "segment_step"
EPISODE_TIMELINE = "episode"

WORLD = "/world"
PATH_ENTITY = "/world/path"
ROOM_ENTITY = "/world/room"
BLOBS = "blobs"  # under a camera: the blob detector's bounding boxes
BLOB_FEATURES = "blob_features"  # under the blob program's camera: the table's centroids
SEGMENT_ENTITY = "/segment"
DETECTED_ENTITY = "/segment_detected"     # the detected skill (report with segments="auto")
BOUNDARIES_ROOT = "/boundaries"           # recorded and detected segment number over time
SUMMARY_ENTITY = "/summary"
TRENDS_ROOT = "/trends"
EXCESS_ROOT = "/trend_excess"
POLICY_ROOT = "/policy"
ROLLOUTS_ROOT = "/rollouts"
REFINE_ROOT = "/refine"
# Curve colours by space, as the rollouts': chosen red, runner-up blue, worst grey, full green;
# from the fitted policy solid and wide, from zero thin.
_SPACE_RGB = {"chosen": (230, 40, 40), "runner_up": (31, 119, 180), "worst": (150, 150, 150),
              "full": (44, 160, 44)}
# Rollout colours by role: the demonstration dark, the chosen space's policy red (as in the
# trends), runner-up blue, worst grey.
_ROLE_RGB = {"replay": (30, 30, 30), "chosen": (230, 40, 40), "runner_up": (31, 119, 180),
             "worst": (150, 150, 150)}
_CHOSEN_RGB = (230, 40, 40)
# Series colours for the other abstractions: matplotlib's tab10 minus its red (the chosen one's).
_OTHER_RGB = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
              (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


def part(name: str) -> str:
    """An entity path part for a name that may hold characters paths reserve ('@', '.')."""
    return rr.escape_entity_path_part(name)


def camera_entity(side: str, demo: DemoLog) -> str:
    """Under its TF frame when the log has one (so it sits in the 3D scene), else on its own."""
    cam = demo.cameras.get(side)
    frame = cam.frame_id if cam is not None and cam.frame_id else demo.robot.camera_frames.get(side)
    return f"{WORLD}/{frame}" if frame in demo.poses else f"/cameras/{side}"


def base_frame(demo: DemoLog) -> str | None:
    """The /tf frame of the robot's base (its first tracked frame)."""
    frames = demo.robot.tracked_frames
    return demo.base_frame or (frames[0] if frames else None)


def sonar_entity(demo: DemoLog) -> str:
    """The sonar ring's arrows, under the log's robot's base frame."""
    base = base_frame(demo)
    return f"{WORLD}/{part(base)}/sonar" if base else f"{WORLD}/sonar"


def blob_rgb(demo: DemoLog) -> dict[str, tuple[int, int, int]]:
    """Blob binding -> its colour (0..255), the log's robot's library's."""
    return {k: tuple(round(255 * c) for c in v)   # type: ignore[misc]
            for k, v in demo.robot.blob_colours().items()}


def trend_entity(segment: str, abstraction: str, root: str = TRENDS_ROOT) -> str:
    return f"{root}/{part(segment)}/{part(abstraction)}"


def policy_entity(segment: str, variable: str, which: str) -> str:
    return f"{POLICY_ROOT}/{part(segment)}/{part(variable)}/{which}"


def rollout_entity(r: Rollout) -> str:
    return f"{ROLLOUTS_ROOT}/{part(r.segment)}/{part(r.demo_id)}/{part(r.role)}"


def curve_entity(c: Curve, series: str) -> str:
    return f"{REFINE_ROOT}/{part(c.segment)}/{part(c.space)}/{part(c.start)}/{series}"


def build_blueprint(content: ReportContent, demo: DemoLog,
                    rollouts: list[Rollout] | None = None,
                    curves: list[Curve] | None = None,
                    boundaries: DemoBoundaries | None = None) -> rrb.Blueprint:
    """Tabs: the demonstration, the error trends, the policy fits, the evaluation rollouts (when
    the run was evaluated), the learning curves (when it was refined), the summary."""
    cameras = [rrb.Spatial2DView(origin=camera_entity(side, demo), name=f"{side} camera")
               for side in demo.cameras]
    side = [rrb.TextDocumentView(origin=SEGMENT_ENTITY, name="segment (recorded)"),
            # Only each segment's chosen space here: all of them are in the trends tab.
            rrb.TimeSeriesView(origin=TRENDS_ROOT, name="error of the chosen space",
                               contents=[trend_entity(t.segment, t.abstraction)
                                         for t in content.trends if t.chosen] or "$origin/**")]
    shares = [1, 3]
    if boundaries is not None:
        side[1:1] = [rrb.TextDocumentView(origin=DETECTED_ENTITY, name="skill (detected)"),
                     rrb.TimeSeriesView(origin=BOUNDARIES_ROOT,
                                        name="segment number: recorded vs detected")]
        shares = [1, 1, 1.5, 3]
    demonstration = rrb.Horizontal(
        rrb.Vertical(*cameras) if cameras else rrb.TextDocumentView(origin=SEGMENT_ENTITY),
        rrb.Spatial3DView(origin=WORLD, name="world (from /tf)"),
        rrb.Vertical(*side, row_shares=shares),
        column_shares=[1, 2, 1.2],
        name="Demonstration",
    )
    # Per segment: the error (the paper's plot) over its excess over the lowest eligible error
    # at each sample (the ranking, which the errors' shared offset hides on the raw scale).
    trend_views = [
        rrb.Vertical(
            rrb.TimeSeriesView(origin=f"{TRENDS_ROOT}/{part(seg)}", name=f"{seg}: value error",
                               plot_legend=rrb.PlotLegend(corner="RightTop")),
            rrb.TimeSeriesView(origin=f"{EXCESS_ROOT}/{part(seg)}",
                               name=f"{seg}: error minus the lowest at each sample",
                               plot_legend=rrb.PlotLegend(visible=False)),
            name=seg)
        for seg in content.segments if content.trends_of(seg)
    ]
    policy_tabs = []
    for seg in content.segments:
        traces = content.policies_of(seg)
        if traces:
            views = [rrb.TimeSeriesView(origin=f"{POLICY_ROOT}/{part(seg)}/{part(p.variable)}",
                                        name=f"{seg}: {p.variable} ({p.abstraction})")
                     for p in traces]
            policy_tabs.append(rrb.Grid(*views, name=seg))
    tabs = [demonstration]
    if trend_views:
        tabs.append(rrb.Grid(*trend_views, name="Error trends (Figs. 4-6)"))
    if policy_tabs:
        tabs.append(rrb.Tabs(*policy_tabs, name="Policy fits (Figs. 7-8)"))
    segments = list(dict.fromkeys(r.segment for r in rollouts or []))
    if segments:
        # Each held-out start is its own world (door placement, start pose), so the rollouts get
        # their own 3D views, one per segment, not the shown demonstration's room.
        tabs.append(rrb.Grid(*[rrb.Spatial3DView(origin=f"{ROLLOUTS_ROOT}/{part(seg)}",
                                                 name=f"{seg}: rollouts")
                               for seg in segments], name="Evaluation rollouts"))
    refined = list(dict.fromkeys(c.segment for c in curves or []))
    if refined:
        tabs.append(rrb.Grid(*[
            rrb.Vertical(*[rrb.TimeSeriesView(origin=f"{REFINE_ROOT}/{part(seg)}",
                                              name=f"{seg}: {series.replace('_', ' ')}",
                                              contents=[f"$origin/*/*/{series}"])
                           for series in ("success_rate", "mean_return")], name=seg)
            for seg in refined], name="Learning curves (refine)"))
    tabs.append(rrb.TextDocumentView(origin=SUMMARY_ENTITY, name="Summary"))
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)


def write_recording(path: str | Path, demo: DemoLog, boxes: dict[str, BlobBoxes],
                    content: ReportContent, centroids: dict[str, BlobBoxes] | None = None,
                    rollouts: list[Rollout] | None = None,
                    curves: list[Curve] | None = None,
                    boundaries: DemoBoundaries | None = None) -> Path:
    """Write the recording to `path` atomically (a temp file renamed when complete).

    boxes: the blob boxes to draw on each camera ("left"/"right"), in that camera's pixels.
    centroids: the feature table's blob centroids, on the camera the blob program read.
    rollouts: evaluate's rollouts (none when the run was not evaluated).
    curves: refine's learning curves (none when the run was not refined).
    boundaries: the shown demonstration's detected and recorded segments (segments="auto").
    """
    path = Path(path)
    # A recording id derived from the demonstration: the same inputs give the same ids.
    rec_id = uuid.uuid5(uuid.NAMESPACE_URL, f"sas-pipe/report/{demo.demo_id}")
    rec = _InOrderStream(APPLICATION_ID, recording_id=rec_id, send_properties=False)
    # Only simulation time means anything here; wall-clock timelines would only add noise.
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    with atomic_output(path) as tmp:
        rec.save(tmp, default_blueprint=build_blueprint(content, demo, rollouts, curves,
                                                        boundaries))
        rec.send_recording_name(f"sas-pipe report: {demo.demo_id}")
        _send_world(rec, demo)
        _send_cameras(rec, demo, boxes, centroids or {})
        _send_sonar(rec, demo)
        _send_segments(rec, demo)
        if boundaries is not None:
            _send_boundaries(rec, boundaries)
        for trend in content.trends:
            _send_trend(rec, trend, _trend_style(trend, content))
        for trace in content.policies:
            _send_policy(rec, trace)
        for rollout in rollouts or []:
            _send_rollout(rec, rollout)
        for curve in curves or []:
            _send_curve(rec, curve)
        rec.log(SUMMARY_ENTITY, rr.TextDocument(content.summary_markdown,
                                                media_type=rr.MediaType.MARKDOWN), static=True)
        rec.flush()
        rec.disconnect()  # closes the file and writes its footer before the rename
    return path


class _InOrderStream(rr.RecordingStream):
    """A RecordingStream whose chunks reach the file in the order they are sent, so the same
    inputs give the same file. Rerun sends `send_columns` chunks straight to the sink but
    queues `log` rows in its batcher, which a background thread flushes on a timer: without
    a flush after each `log`, where those rows land among the columns (and how many rows each
    batched chunk holds) depends on thread timing, and `rerun rrd compare` (ordered) finds
    two runs different."""

    def log(self, *args: Any, **kwargs: Any) -> None:
        super().log(*args, **kwargs)
        self.flush()

    def send_recording_name(self, name: str) -> None:
        super().send_recording_name(name)
        self.flush()


def _time(t_s: np.ndarray) -> rr.TimeColumn:
    # Whole nanoseconds, rounded: Rerun truncates float seconds, which turns 2.05 s into
    # 2.049999999 s and would put a row one nanosecond before the log message it came from.
    ns = np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))


def _rgba8(rgba: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba) * 255), 0, 255).astype(np.uint8)


def _send_shapes(rec: rr.RecordingStream, entity: str, shapes: Shapes, solid: bool) -> None:
    fill = rr.components.FillMode.Solid if solid else rr.components.FillMode.MajorWireframe
    if len(shapes.box_centres):
        rec.log(f"{entity}/boxes", rr.Boxes3D(centers=shapes.box_centres,
                                              half_sizes=shapes.box_half_sizes,
                                              quaternions=shapes.box_quats,
                                              colors=_rgba8(shapes.box_rgba), fill_mode=fill),
                static=True)
    if len(shapes.cyl_centres):
        rec.log(f"{entity}/cylinders", rr.Cylinders3D(lengths=shapes.cyl_lengths,
                                                      radii=shapes.cyl_radii,
                                                      centers=shapes.cyl_centres,
                                                      quaternions=shapes.cyl_quats,
                                                      colors=_rgba8(shapes.cyl_rgba),
                                                      fill_mode=fill), static=True)


def _send_world(rec: rr.RecordingStream, demo: DemoLog) -> None:
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if ROOM_ATTACHMENT in demo.attachments:
        try:
            room = room_shapes(demo.attachments[ROOM_ATTACHMENT])
        except (ValueError, KeyError, TypeError):
            room = None  # a damaged room model only costs the walls in the picture
        if room is not None:
            _send_shapes(rec, ROOM_ENTITY, room, solid=False)
    models = frame_shapes(demo.attachments, demo.robot.frame_models)
    camera_frames = {*demo.robot.camera_frames.values(),
                     *(c.frame_id for c in demo.cameras.values())}
    colours = blob_rgb(demo)
    for frame, track in demo.poses.items():
        entity = f"{WORLD}/{part(frame)}"
        rec.send_columns(entity, indexes=[_time(track.t_s)],
                         columns=rr.Transform3D.columns(translation=track.translation_m,
                                                        quaternion=track.quaternion_xyzw))
        rec.log(entity, rr.TransformAxes3D(0.25), static=True)
        if frame in models:
            _send_shapes(rec, f"{entity}/model", models[frame], solid=True)
        if frame not in camera_frames:
            rec.log(f"{entity}/label", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.03, labels=[frame],
                                                   colors=[_frame_rgb(frame, demo, colours)]),
                    static=True)
    base = demo.poses.get(base_frame(demo) or "")
    if base is not None:
        floor = base.translation_m.copy()
        floor[:, 2] = 0.0
        rec.log(PATH_ENTITY, rr.LineStrips3D([floor], radii=0.01, colors=[(60, 60, 60)],
                                             labels=["base path"]), static=True)


def _frame_rgb(frame: str, demo: DemoLog, colours: dict[str, tuple[int, int, int]]
               ) -> tuple[int, int, int]:
    """A frame's label colour: the blob colour of the object it follows, else grey."""
    binding = demo.robot.frame_blobs.get(frame)
    return colours.get(binding, (90, 90, 90)) if binding else (90, 90, 90)


def _send_cameras(rec: rr.RecordingStream, demo: DemoLog, boxes: dict[str, BlobBoxes],
                  centroids: dict[str, BlobBoxes]) -> None:
    for side, cam in demo.cameras.items():
        entity = camera_entity(side, demo)
        if cam.k is not None and cam.width_px and cam.height_px:
            rec.log(entity, rr.Pinhole(image_from_camera=cam.k,
                                       resolution=[cam.width_px, cam.height_px],
                                       camera_xyz=rr.ViewCoordinates.RDF,
                                       image_plane_distance=0.3), static=True)
        media = [cam.media_type] * len(cam.images)
        rec.send_columns(f"{entity}/image", indexes=[_time(cam.t_s)],
                         columns=rr.EncodedImage.columns(blob=cam.images, media_type=media))
        if side in boxes:
            _send_boxes(rec, f"{entity}/{BLOBS}", boxes[side], blob_rgb(demo))
        if side in centroids:
            _send_centroids(rec, f"{entity}/{BLOB_FEATURES}", centroids[side])


def _seen(boxes: BlobBoxes, with_size: bool) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Bindings, and per row the blobs seen: (rows, bindings) index pairs grouped by row."""
    bindings = list(boxes.centers_px)
    seen = np.column_stack([np.isfinite(boxes.centers_px[b]).all(axis=1)
                            & (np.isfinite(boxes.half_sizes_px[b]).all(axis=1) if with_size
                               else True) for b in bindings])
    rows, which = np.nonzero(seen)  # row-major: grouped by row, in binding order
    return bindings, np.stack([rows, which], axis=1), seen.sum(axis=1)


def _send_boxes(rec: rr.RecordingStream, entity: str, boxes: BlobBoxes,
                colours: dict[str, tuple[int, int, int]]) -> None:
    """One row per frame with a box for every blob seen then (none: the row is empty)."""
    if not boxes.centers_px:
        return
    bindings, pairs, lengths = _seen(boxes, with_size=True)
    centers = np.array([boxes.centers_px[bindings[j]][i] for i, j in pairs]).reshape(-1, 2)
    halves = np.array([boxes.half_sizes_px[bindings[j]][i] for i, j in pairs]).reshape(-1, 2)
    labels = [bindings[j] for _, j in pairs]
    colors = [colours.get(b, (255, 255, 255)) for b in labels]
    rec.send_columns(entity, indexes=[_time(boxes.t_s)],
                     columns=rr.Boxes2D.columns(centers=centers, half_sizes=halves,
                                                labels=labels, colors=colors).partition(lengths))


def _send_centroids(rec: rr.RecordingStream, entity: str, blobs: BlobBoxes) -> None:
    """One row per feature step: a point at each blob's centroid as the feature table has it."""
    if not blobs.centers_px:
        return
    bindings, pairs, lengths = _seen(blobs, with_size=False)
    points = np.array([blobs.centers_px[bindings[j]][i] for i, j in pairs]).reshape(-1, 2)
    names = [bindings[j] for _, j in pairs]
    rec.send_columns(entity, indexes=[_time(blobs.t_s)],
                     columns=rr.Points2D.columns(positions=points,
                                                 colors=[(255, 255, 255)] * len(names),
                                                 radii=[2.0] * len(names),
                                                 labels=[f"{b} (features)" for b in names])
                     .partition(lengths))


def sonar_vectors(demo: DemoLog) -> tuple[np.ndarray, np.ndarray]:
    """Each sonar's reading as a vector in base_link: (n, m, 3) m, and (n, m) bool echo.

    No echo (+inf) is drawn at the maximum range, flagged False so it can be drawn faintly.
    """
    s = demo.sonar
    assert s is not None
    m = s.ranges_m.shape[1]
    angles = s.angle_min_rad + s.angle_increment_rad * np.arange(m)
    echo = np.isfinite(s.ranges_m)
    r = np.where(echo, s.ranges_m, s.range_max_m)
    vec = np.stack([r * np.cos(angles), r * np.sin(angles), np.zeros_like(r)], axis=-1)
    return vec, echo


def _send_sonar(rec: rr.RecordingStream, demo: DemoLog) -> None:
    if demo.sonar is None:
        return
    vec, echo = sonar_vectors(demo)
    n, m, _ = vec.shape
    colors = np.where(echo.reshape(-1, 1), np.array([[0, 170, 255, 255]]),
                      np.array([[160, 160, 160, 60]])).astype(np.uint8)
    rec.send_columns(sonar_entity(demo), indexes=[_time(demo.sonar.t_s)],
                     columns=rr.Arrows3D.columns(vectors=vec.reshape(-1, 3),
                                                 origins=np.zeros((n * m, 3)),
                                                 colors=colors, radii=np.full(n * m, 0.008))
                     .partition(np.full(n, m)))


def _send_segments(rec: rr.RecordingStream, demo: DemoLog) -> None:
    seg = demo.segments.changes()
    if not len(seg.t_s):      # a log without recorded labels
        return
    total = len(demo.skills or demo.robot.skills)
    texts = [f"## {name}\n\nsegment {int(i) + 1} of {total}, from t = {t:.2f} s"
             for t, i, name in zip(seg.t_s, seg.index, seg.names)]
    rec.send_columns(SEGMENT_ENTITY, indexes=[_time(seg.t_s)],
                     columns=rr.TextDocument.columns(text=texts,
                                                     media_type=["text/markdown"] * len(texts)))


def _send_boundaries(rec: rr.RecordingStream, b: DemoBoundaries) -> None:
    """The detected skill as a text per change (beside the recorded segment's), and both
    segmentations as a segment number over time: each boundary is a step of its staircase."""
    def t_of(step: int) -> float:
        return float(b.t_s[min(max(step - b.first_step, 0), len(b.t_s) - 1)])

    starts = np.array([t_of(s.start) for s in b.detected])
    texts = [f"## {s.name}\n\ndetected segment {i + 1} of {len(b.detected)} (steps "
             f"{s.start}-{s.end}), from t = {t:.2f} s"
             for i, (s, t) in enumerate(zip(b.detected, starts))]
    rec.send_columns(DETECTED_ENTITY, indexes=[_time(starts)],
                     columns=rr.TextDocument.columns(text=texts,
                                                     media_type=["text/markdown"] * len(texts)))
    steps = b.first_step + np.arange(len(b.t_s))
    for which, spans, rgb, width in (("recorded", b.recorded, (20, 20, 20), 3.0),
                                     ("detected", b.detected, _CHOSEN_RGB, 1.5)):
        if not spans:
            continue
        number = np.searchsorted([s.start for s in spans], steps, side="right") - 1
        entity = f"{BOUNDARIES_ROOT}/{which}"
        rec.log(entity, rr.SeriesLines(colors=[rgb], widths=[width], names=[which]),
                static=True)
        rec.send_columns(entity, indexes=[_time(b.t_s)],
                         columns=rr.Scalars.columns(scalars=number.astype(np.float64)))


def _trend_style(trend: Trend, content: ReportContent) -> rr.SeriesLines:
    others = [t.abstraction for t in content.trends_of(trend.segment) if not t.chosen]
    if trend.chosen:
        return rr.SeriesLines(colors=[_CHOSEN_RGB], widths=[4.0],
                              names=[f"{trend.abstraction} (chosen)"])
    rgb = _OTHER_RGB[others.index(trend.abstraction) % len(_OTHER_RGB)]
    # Spaces whose motor program was idle in the segment are not candidates: hidden by default.
    return rr.SeriesLines(colors=[rgb], widths=[1.25], names=[trend.abstraction],
                          visible_series=[trend.eligible])


def _send_trend(rec: rr.RecordingStream, trend: Trend, style: rr.SeriesLines) -> None:
    series = [(TRENDS_ROOT, trend.error)]
    if trend.excess is not None:
        series.append((EXCESS_ROOT, trend.excess))
    on_demo = np.isfinite(trend.t_s)
    for root, values in series:
        entity = trend_entity(trend.segment, trend.abstraction, root)
        rec.log(entity, style, static=True)
        if on_demo.any():
            rec.send_columns(entity,
                             indexes=[_time(trend.t_s[on_demo]),
                                      rr.TimeColumn(STEP_TIMELINE, sequence=trend.step[on_demo])],
                             columns=rr.Scalars.columns(scalars=values[on_demo]))
        if (~on_demo).any():  # steps past the end of this demonstration's segment
            rec.send_columns(entity, indexes=[rr.TimeColumn(STEP_TIMELINE,
                                                            sequence=trend.step[~on_demo])],
                             columns=rr.Scalars.columns(scalars=values[~on_demo]))


def _send_policy(rec: rr.RecordingStream, trace) -> None:
    demo_e = policy_entity(trace.segment, trace.variable, "demonstrated")
    fit_e = policy_entity(trace.segment, trace.variable, "fitted")
    rec.log(demo_e, rr.SeriesLines(colors=[(20, 20, 20)], widths=[3.5],
                                   names=[f"{trace.variable}: demonstrated"]), static=True)
    rec.log(fit_e, rr.SeriesLines(colors=[_CHOSEN_RGB], widths=[1.5],
                                  names=[f"{trace.variable}: policy fit ({trace.abstraction})"]),
            static=True)
    idx = [_time(trace.t_s)]
    rec.send_columns(demo_e, indexes=idx, columns=rr.Scalars.columns(scalars=trace.demonstrated))
    rec.send_columns(fit_e, indexes=idx, columns=rr.Scalars.columns(scalars=trace.fitted))


def _send_rollout(rec: rr.RecordingStream, r: Rollout) -> None:
    """Two static line strips (the base on the floor, the wrist marker), labelled with the space
    and whether the goal was reached."""
    label = f"{r.role}: {r.abstraction} ({'goal reached' if r.success else 'goal missed'})"
    colour = _ROLE_RGB.get(r.role, (127, 127, 127))
    for name, xyz, radius in (("base", r.base_xyz, 0.01), ("wrist", r.wrist_xyz, 0.005)):
        rec.log(f"{rollout_entity(r)}/{name}",
                rr.LineStrips3D([xyz], colors=[colour], radii=[radius], labels=[label]),
                static=True)


def _send_curve(rec: rr.RecordingStream, c: Curve) -> None:
    """The curve's success rate and mean return against the episodes run, one series each."""
    rgb = _SPACE_RGB.get(c.space, (127, 127, 127))
    width = 3.0 if c.start == "fitted" else 1.25
    name = f"{c.space} {c.abstraction} (from {c.start})"
    index = [rr.TimeColumn(EPISODE_TIMELINE, sequence=c.episode)]
    for series, values in (("success_rate", c.success_rate), ("mean_return", c.mean_return)):
        entity = curve_entity(c, series)
        rec.log(entity, rr.SeriesLines(colors=[rgb], widths=[width], names=[name]), static=True)
        rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))


def spawn_viewer(path: str | Path) -> None:
    """Open the Rerun viewer on a saved recording (needs a display)."""
    # The viewer ships with rerun-sdk as the `rerun` command; run it beside this interpreter.
    exe = Path(sys.executable).with_name("rerun")
    subprocess.Popen([str(exe) if exe.exists() else "rerun", str(path)],
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

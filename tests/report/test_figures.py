"""The PNG figures: the decision, the trends and the policy fit per segment and the learning
curve; real images, labelled axes, legends off the data, and the chosen space marked."""

from __future__ import annotations

from dataclasses import replace

import cv2
import matplotlib.colors
import matplotlib.pyplot as plt
import numpy as np
import pytest

from sas_pipe.report.figures import (
    CHOSEN_COLOUR,
    SET_SHADE,
    curve_plot,
    heldout_plot,
    policy_plot,
    trend_plot,
)
from sas_pipe.report.model import LearningCurve, PolicyTrace, SegmentSummary, SpaceScore, Trend
from sas_pipe.robot.spangle import constants as SC


def _red_mask(img_bgr):
    r, g, b = (int(CHOSEN_COLOUR[i:i + 2], 16) for i in (1, 3, 5))
    target = np.array([b, g, r], dtype=np.int16)
    return (np.abs(img_bgr.astype(np.int16) - target).max(axis=2) < 12)


def test_every_figure_of_every_segment_is_written(reported_run):
    """Per segment (skill order) the decision, the trends and the policy fit; then the
    learning curve; every file a real PNG."""
    figures = reported_run[1].figures
    expect = [name for k, s in enumerate(SC.SEGMENTS, 1)
              for name in (f"heldout_{s}.png", f"trends_{k}_{s}.png", f"policy_{k}_{s}.png")]
    assert [p.name for p in figures] == [*expect, "learning_curve.png"]
    for p in figures:
        assert p.stat().st_size > 10_000, p
        img = cv2.imread(str(p))
        assert img is not None and img.shape[0] > 250 and img.shape[1] > 500, p


def _pixels(fig):
    """The figure as a BGR image, and a function giving an axes' pixel box in it."""
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    h = rgba.shape[0]

    def box(ax):
        b = ax.get_window_extent()
        return slice(int(h - b.y1), int(h - b.y0)), slice(int(b.x0), int(b.x1))

    return rgba[:, :, 2::-1].copy(), box


def _trend(name, err, chosen=False, eligible=True):
    err = np.asarray(err, dtype=np.float64)
    return Trend("approach", name, np.arange(len(err)), err, np.arange(len(err)) * 0.05,
                 chosen, eligible)


TRENDS = [_trend("Door", [-1, -5, -9, -12], chosen=True), _trend("Wrist", [-1, -2, -3, -4]),
          _trend("Idle", [-50, -60, -70, -80], eligible=False)]


def test_the_chosen_space_is_drawn_in_both_trend_panels():
    fig = trend_plot("approach", TRENDS, 3)
    img, box = _pixels(fig)
    for ax in fig.axes[:2]:
        assert _red_mask(img[box(ax)]).sum() > 100, ax.get_title()
    plt.close(fig)


def test_trend_plot_shows_the_excess_over_the_lowest_with_the_legend_off_the_data():
    fig = trend_plot("approach", TRENDS, 3)
    ax_a, ax_b = fig.axes[:2]
    assert ax_a.get_xlabel() == "sample in segment"
    assert "summed over 3 demos" in ax_a.get_ylabel()
    # one legend, the figure's, outside both panels; an ineligible space is not a candidate
    assert ax_a.get_legend() is None and ax_b.get_legend() is None
    legend = fig.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == ["Wrist", "Door (chosen)"]
    fig.canvas.draw()
    where = legend.get_window_extent()
    for ax in (ax_a, ax_b):
        assert not where.overlaps(ax.get_window_extent())
    # both panels: the excess over the lowest error at each step (the chosen, lowest, is 0):
    # no offset of the raw errors, no cliff
    for ax in (ax_a, ax_b):
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        np.testing.assert_allclose(lines["Door (chosen)"].get_ydata(), 0.0)
        np.testing.assert_allclose(lines["Wrist"].get_ydata(), [0, 3, 6, 8])
        assert lines["Door (chosen)"].get_linewidth() > lines["Wrist"].get_linewidth()
    assert ax_a.get_yscale() == "linear"    # a small range: linear
    big = [_trend("Door", [-1, -5e5, -9e5], chosen=True), _trend("Wrist", [-1, -2, -3])]
    fig2 = trend_plot("approach", big, 3)
    assert fig2.axes[0].get_yscale() == "symlog" and "log axis" in fig2.axes[0].get_ylabel()
    plt.close(fig)
    plt.close(fig2)


def _space(name, excess, *, equivalent, selected=False, p_best=0.0, n_state=4, rank=1):
    return SpaceScore(name, "arm", n_state, 5.0, 100.0 * (1 + excess[1]), rank, p_best,
                      1.0 if equivalent else 0.0, excess, excess[1], equivalent, selected,
                      {}, None, None)


SUMMARY = SegmentSummary(
    "grasp", "equivalent", "Small", "arm", "Best",
    spaces=(_space("Best", (0.0, 0.0, 0.0), equivalent=True, p_best=0.6, n_state=8),
            _space("Small", (-0.02, 0.03, 0.08), equivalent=True, selected=True, p_best=0.3,
                   rank=2),
            _space("Worse", (0.2, 0.4, 0.6), equivalent=False, p_best=0.1, rank=3)),
    ineligible=("Idle",), n_demos=20, n_folds=20)


def test_heldout_plot_draws_each_interval_the_set_and_the_choice():
    fig = heldout_plot(SUMMARY, "heldout", 200)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    # best first, top down; the chosen and the best named; ineligible spaces not drawn
    assert labels == ["Best (best score), 8 vars", "Small (chosen), 4 vars", "Worse, 4 vars"]
    ys = dict(zip(labels, ax.get_yticks()))
    bars = {float(ln.get_ydata()[0]): ln for ln in ax.get_lines()
            if len(ln.get_xdata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]}
    # drawn as score / best's = 1 + excess: the 5%..95% interval, the median, the best's line
    small = bars[ys["Small (chosen), 4 vars"]]
    np.testing.assert_allclose(small.get_xdata(), [0.98, 1.08])
    assert matplotlib.colors.to_hex(small.get_color()) == CHOSEN_COLOUR
    np.testing.assert_allclose(bars[ys["Worse, 4 vars"]].get_xdata(), [1.2, 1.6])
    dots = {float(ln.get_ydata()[0]): float(ln.get_xdata()[0]) for ln in ax.get_lines()
            if ln.get_marker() == "o"}
    assert dots[ys["Small (chosen), 4 vars"]] == pytest.approx(1.03)
    assert any(ln.get_xdata()[0] == 1 and ln.get_xdata()[1] == 1 for ln in ax.get_lines())
    assert ax.get_xscale() == "linear"   # ratios within LOG_SPAN
    fig.canvas.draw()
    ticks = {t.get_text() for t in ax.get_xticklabels()}
    assert "0" in ticks and any(t.endswith("%") for t in ticks)
    # the equivalent set shaded: one band per member, behind its row
    bands = [p for p in ax.patches if matplotlib.colors.to_hex(p.get_facecolor()) == SET_SHADE]
    assert len(bands) == 2
    assert "200 bootstrap resamples" in ax.get_title() and "chosen Small" in ax.get_title()
    assert "excess over the best" in ax.get_xlabel()
    # p_best beside each row, outside the data
    texts = [t.get_text() for t in ax.texts]
    assert texts == ["p_best", "60%", "30%", "10%"]
    assert not fig.legends[0].get_window_extent().overlaps(ax.get_window_extent())
    plt.close(fig)


def test_heldout_plot_gives_the_fold_tests_evidence_beside_p_best():
    # a set decided by a fold test: each space's folds worse than the best's, and the rule
    tested = replace(SUMMARY, spaces=tuple(
        replace(x, folds_worse=k, folds_compared=20 if k is not None else None)
        for x, k in zip(SUMMARY.spaces, (None, 11, 16))))
    fig = heldout_plot(tested, "heldout", 200)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.texts] == ["p_best", "60%", "30%", "10%",
                                                 "worse", "11/20", "16/20"]
    assert "by the fold test" in ax.get_title()
    plt.close(fig)
    # without one (the bootstrap test), neither the column nor the sentence
    plain = heldout_plot(SUMMARY, "heldout", 200)
    assert "worse" not in [t.get_text() for t in plain.axes[0].texts]
    assert "fold test" not in plain.axes[0].get_title()
    plt.close(plain)


def test_heldout_plot_is_logarithmic_when_an_outlier_would_squash_the_set():
    far = _space("Far", (50.0, 140.0, 340.0), equivalent=False, rank=4)
    fig = heldout_plot(replace(SUMMARY, spaces=(*SUMMARY.spaces, far)), "heldout", 200)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and "log axis" in ax.get_xlabel()
    fig.canvas.draw()
    assert "+900%" in {t.get_text() for t in ax.get_xticklabels()}   # score 10 x the best's
    plt.close(fig)


def test_curve_plot_one_panel_per_segment_with_the_selected_space():
    curves = [LearningCurve("approach", np.array([3, 5, 10]), np.array([3, 5, 10]),
                            np.array([4, 2, 1]), np.array([9, 9, 9]), ("A", "B", "B"),
                            ("undecided", "equivalent", "clear")),
              LearningCurve("grasp", np.array([3, 5, 10]), np.array([3, 5, 10]),
                            np.array([3, 3, 3]), np.array([5, 5, 5]), ("C", "C", "C"),
                            ("undecided", "undecided", "undecided"))]
    fig = curve_plot(curves)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == ["approach: clear, B", "grasp: undecided, C"]
    ax = shown[0]
    sizes = next(ln for ln in ax.get_lines() if ln.get_linestyle() == "-")
    np.testing.assert_array_equal(sizes.get_xdata(), [3, 5, 10])
    np.testing.assert_array_equal(sizes.get_ydata(), [4, 2, 1])
    assert [t.get_text() for t in ax.texts] == ["A", "B", "B"]
    assert ax.get_xlabel() == "demonstrations used"
    plt.close(fig)


def test_policy_plot_one_panel_per_variable():
    t = np.linspace(0, 1, 5)
    traces = [PolicyTrace("grasp", "Arm", c, t, t, t + 0.1)
              for c in ("a.arm.q0", "a.arm.gripper", "m.arm.gripper", "a.navigation.speed")]
    fig = policy_plot("grasp", traces, "demo_0000")
    assert len(fig.axes) == 4
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "a.arm.q0\n(rad/s per step)", "a.arm.gripper\n(m per step)", "m.arm.gripper\n(m)",
        "a.navigation.speed\n(m/s per step)"]
    assert "demo_0000" in fig.axes[-1].get_xlabel()
    assert [x.get_text() for x in fig.legends[0].get_texts()] == [
        "demonstrated (sample)", "policy fit"]
    fig.canvas.draw()
    assert not any(fig.legends[0].get_window_extent().overlaps(ax.get_window_extent())
                   for ax in fig.axes)
    np.testing.assert_allclose(fig.axes[1].get_lines()[1].get_ydata(), t + 0.1)
    plt.close(fig)


def test_figures_of_an_earlier_report_are_removed(tmp_path):
    from sas_pipe.report.figures import write_figures
    from sas_pipe.report.model import ReportContent

    stale = tmp_path / "trends_9_gone.png"
    stale.write_bytes(b"old")
    other = tmp_path / "notes.txt"
    other.write_text("mine")
    content = ReportContent("d", ("approach",), [_trend("Door", [-1, -2], chosen=True)], [], [],
                            "", "left")
    paths = write_figures(content, tmp_path, 1)
    assert [p.name for p in paths] == ["trends_1_approach.png"]
    assert not stale.exists() and other.exists()

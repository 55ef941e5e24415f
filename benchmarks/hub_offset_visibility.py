"""Can a grasp space's state tell how far the gripper still is from the hub? Measured on the
demonstrations and at the states where the fitted policy's rollouts stop.

    python benchmarks/hub_offset_visibility.py RUN [--spaces chosen,runner_up] [--demos 10]
        [--ridges 1e-8,1e-6,1e-4,1e-2]

RUN: a run with a selection and held-out logs in RUN/evaluate/logs (a copy of one that
`sas-pipe evaluate` has run on). The grasp rollouts stall a few cm short of the hub (docs/
evaluate.md). If the cause is that the space's state, seen through the fit's own basis, looks
the same a few cm short of the hub as at the hub, a regression of the true offset on that basis
will predict "arrived" at the stall; if the state does show the offset, it will predict the
offset, and the policy's failure to act on it lies in the policy fit, not in what it sees.

1. **Training offsets.** Each training demonstration's grasp is replayed in the simulator from
   its saved start with its own logged commands (open loop, every logged step; the replay
   reaches the goal in every log) and the true offset e = hub grasp point - gripper grasp point
   is read in the base frame at every step, aligned with the feature table's grasp rows.
2. **The offset regression.** For each space: e (3 columns, m) regressed on the fit's own basis
   Phi(state) (`Fit.features`, the columns and RBFs the policy reads) by ridge least squares,
   the ridge relative to the mean of diag(Phi'Phi) as select's; chosen from --ridges by
   leave-one-demonstration-out error, which is printed (RMS of |e - e_hat| in cm, over all grasp
   rows and over the last quarter of each demonstration, beside the RMS of |e| itself).
3. **At the stall.** The fitted policy is run from the first --demos held-out starts with
   evaluate's own rollout (`rollout.rollout`); at every step the true offset is read and the
   regression applied to the rollout's own online features. Printed per rollout: success, the
   true |e| at the end, the predicted |e_hat| there, and the error |e - e_hat|, all in cm.
   |e_hat| near 0 while |e| is several cm: the state looks arrived (the cause above holds).
   |e_hat| close to |e|: the state shows the offset (the cause above is wrong).
   And whether the rollouts' end points follow the hub at all: over the starts, the spread of
   the end grasp points beside the spread of the hubs (base frame), and the least-squares slope
   of the end point on the start's hub per axis (1: the policy goes where this start's hub is;
   0: to the same place from every start, as a policy that does not see the hub must).
4. **Through other regressors** (`--raw`): the same offsets regressed on the state's raw
   columns, all of them and the sensor columns alone (s.*, without the motor levels m, which
   on a demonstration are the demonstrator's own commands), (each scaled to [0, 1] by the training rows' range, a null as 0 with a 0/1 column
   saying it is null) linearly and with every pairwise product (quadratic), so their
   predictions extrapolate where the fit's RBFs (local, each variable tiled separately) fall
   back to their constant. If these predict the stall's offset and the basis does not, the
   information is in the state and the basis loses it off the demonstrated states; if none
   does, the state does not show it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np
import polars as pl

from sas_pipe.evaluate.rollout import apply_logged_command, rollout
from sas_pipe.evaluate.stage import load_start_log
from sas_pipe.evaluate.startstate import restore_segment_start
from sas_pipe.record import task
from sas_pipe.record.demonstrator import GRASP_DEPTH_M
from sas_pipe.select.outputs import load_fits, load_selection, load_summary

SEGMENT = "grasp"


def offset_in_base(ep) -> np.ndarray:
    """Hub grasp point minus the gripper's grasp point, in the base frame (m)."""
    _, rot = ep.robot.link_matrix("base_link")
    d = ep.world.handle_grasp_point(GRASP_DEPTH_M) - task.grasp_point(ep.robot)
    return rot.T @ d


def hub_in_base(ep) -> np.ndarray:
    """The hub's grasp point in the base frame (m): where this start's goal is, seen from the
    robot."""
    pos, rot = ep.robot.link_matrix("base_link")
    return rot.T @ (ep.world.handle_grasp_point(GRASP_DEPTH_M) - pos)


def training_hubs(run: Path) -> np.ndarray:
    """The hub's grasp point in the base frame at each training demonstration's grasp start."""
    hubs = []
    for name in load_summary(run)["files"]:
        log, _ = load_start_log(str(run / "logs" / name.replace(".parquet", ".mcap")))
        ep = restore_segment_start(log, SEGMENT)
        try:
            hubs.append(hub_in_base(ep))
        finally:
            ep.close()
    return np.array(hubs)


def replayed_offsets(log_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(steps, offsets): the grasp's logged control steps and the true offset before each."""
    log, track = load_start_log(str(log_path))
    span = log.spans[SEGMENT]
    ep = restore_segment_start(log, SEGMENT)
    steps, offs = [], []
    try:
        for step in range(span.first_step, span.last_step + 1):
            steps.append(step)
            offs.append(offset_in_base(ep))
            apply_logged_command(ep, track, step)
    finally:
        ep.close()
    return np.array(steps), np.array(offs)


def training_rows(run: Path) -> list[tuple[pl.DataFrame, np.ndarray]]:
    """Per training demonstration: its grasp rows and the true offsets aligned with them."""
    out = []
    for name in load_summary(run)["files"]:
        df = (pl.read_parquet(run / "features" / name)
              .filter(pl.col("segment") == SEGMENT).sort("step"))
        if not df.height:
            continue
        steps, offs = replayed_offsets(run / "logs" / name.replace(".parquet", ".mcap"))
        by_step = dict(zip(steps.tolist(), offs))
        keep = [s in by_step for s in df["step"].to_list()]
        df = df.filter(pl.Series(keep))
        out.append((df, np.array([by_step[s] for s in df["step"].to_list()])))
    return out


def ridge_solve(X: np.ndarray, Y: np.ndarray, rel: float) -> np.ndarray:
    A = X.T @ X
    lam = rel * float(np.mean(np.diag(A)))
    return np.linalg.solve(A + lam * np.eye(A.shape[0]), X.T @ Y)


def _rms(parts: list[np.ndarray]) -> float:
    return float(np.sqrt(np.mean(np.concatenate(parts) ** 2)))


def loo_errors(Xs, Ys, rel: float) -> tuple[float, float]:
    """Leave-one-demonstration-out RMS |e - e_hat| (m): all rows, and each demo's last quarter."""
    A_all = sum(X.T @ X for X in Xs)
    b_all = sum(X.T @ Y for X, Y in zip(Xs, Ys))
    err_all, err_end = [], []
    for X, Y in zip(Xs, Ys):
        A = A_all - X.T @ X
        lam = rel * float(np.mean(np.diag(A)))
        W = np.linalg.solve(A + lam * np.eye(A.shape[0]), b_all - X.T @ Y)
        r = np.linalg.norm(X @ W - Y, axis=1)
        err_all.append(r)
        err_end.append(r[int(0.75 * len(r)):])
    return _rms(err_all), _rms(err_end)


def raw_design(df: pl.DataFrame, columns, lo, hi, quadratic: bool) -> np.ndarray:
    """The raw state columns scaled by the training range, nulls as 0 plus a null indicator,
    a constant, and with `quadratic` every pairwise product of the scaled columns."""
    X = df.select(columns).cast(pl.Float64).to_numpy().astype(np.float64)
    null = np.isnan(X)
    Z = np.where(null, 0.0, (X - lo) / np.where(hi > lo, hi - lo, 1.0))
    parts = [np.ones((len(Z), 1)), Z, null.astype(float)]
    if quadratic:
        i, j = np.triu_indices(Z.shape[1])
        parts.append(Z[:, i] * Z[:, j])
    return np.hstack(parts)


def pick_spaces(sel: pl.DataFrame, spec: str) -> list[str]:
    seg = sel.filter((pl.col("segment") == SEGMENT) & pl.col("eligible")).sort("rank")
    names = seg["abstraction"].to_list()
    out = []
    for tok in spec.split(","):
        if tok == "chosen":
            out.append(names[0])
        elif tok == "runner_up":
            out.append(names[1])
        elif tok == "worst":
            out.append(names[-1])
        elif tok == "all":
            out.extend(names)
        else:
            out.append(tok)
    return list(dict.fromkeys(out))


class OffsetObserver:
    def __init__(self):
        self.offsets: list[np.ndarray] = []
        self.hub: np.ndarray | None = None
        self.end_grasp_point: np.ndarray | None = None

    def __call__(self, i: int, ep) -> None:
        self.offsets.append(offset_in_base(ep))
        if i == 0:
            self.hub = hub_in_base(ep)   # this start's goal (contacts may move it later)
        self.end_grasp_point = hub_in_base(ep) - self.offsets[-1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--spaces", default="chosen,runner_up")
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--ridges", default="1e-8,1e-6,1e-4,1e-2")
    ap.add_argument("--raw", action="store_true",
                    help="also the linear and quadratic regressions on the raw columns")
    args = ap.parse_args()
    run = args.run
    sel = load_selection(run)
    fits = load_fits(run)
    ridges = [float(r) for r in args.ridges.split(",")]
    rows = training_rows(run)
    E = np.concatenate([y for _, y in rows])
    n_end = np.concatenate([y[int(0.75 * len(y)):] for _, y in rows])
    print(f"training grasp rows: {len(E)} from {len(rows)} demonstrations; RMS |e| "
          f"{100 * np.sqrt(np.mean(np.sum(E ** 2, 1))):.2f} cm (last quarter "
          f"{100 * np.sqrt(np.mean(np.sum(n_end ** 2, 1))):.2f} cm)")
    held = sorted((run / "evaluate" / "logs").glob("*.mcap"))[: args.demos]
    hubs = training_hubs(run)
    mean_hub = hubs.mean(axis=0)
    spread = np.linalg.norm(hubs - mean_hub, axis=1)
    print(f"the hub in the base frame at the {len(hubs)} training grasp starts: std x/y/z "
          + " / ".join(f"{100 * v:.2f}" for v in hubs.std(axis=0))
          + f" cm; distance from their mean: median {100 * np.median(spread):.2f} cm, "
          f"max {100 * spread.max():.2f} cm")
    for space in pick_spaces(sel, args.spaces):
        fit = fits[(SEGMENT, space)]
        ridge = float(sel.filter((pl.col("segment") == SEGMENT)
                                 & (pl.col("abstraction") == space))["policy_ridge"][0])
        Xs = [fit.policy_features(df) for df, _ in rows]   # the policy's basis
        Ys = [y for _, y in rows]
        scored = [(rel, *loo_errors(Xs, Ys, rel)) for rel in ridges]
        best = min(scored, key=lambda t: t[1])
        print(f"\n{space} (policy ridge {ridge:g}, {Xs[0].shape[1]} basis functions): "
              "held-out offset error, RMS cm all rows / last quarter: "
              + "; ".join(f"ridge {r:g}: {100 * a:.2f} / {100 * b:.2f}" for r, a, b in scored)
              + f" -> ridge {best[0]:g}")
        W = ridge_solve(np.concatenate(Xs), np.concatenate(Ys), best[0])
        cols = list(fit.pi_basis.columns)
        train = pl.concat([df.select(cols) for df, _ in rows]).cast(pl.Float64).to_numpy()
        lo, hi = np.nanmin(train, axis=0), np.nanmax(train, axis=0)
        raw = {}   # name -> (columns, quadratic, lo, hi, weights)
        sensors = [c for c in cols if c.startswith("s.")]
        sets = {"all": cols, "sensors": sensors} if args.raw else {}
        for set_name, cs in sets.items():
            if not cs:
                print(f"  {set_name}: no columns")
                continue
            idx = [cols.index(c) for c in cs]
            for kind in ("linear", "quadratic"):
                quad = kind == "quadratic"
                Rs = [raw_design(df, cs, lo[idx], hi[idx], quad) for df, _ in rows]
                sc = [(rel, *loo_errors(Rs, Ys, rel)) for rel in ridges]
                b = min(sc, key=lambda t: t[1])
                raw[f"{kind} {set_name}"] = (cs, quad, lo[idx], hi[idx], ridge_solve(
                    np.concatenate(Rs), np.concatenate(Ys), b[0]))
                print(f"  {kind} on the raw {set_name} columns ({len(cs)}): held-out offset "
                      f"error RMS cm all rows / last quarter {100 * b[1]:.2f} / "
                      f"{100 * b[2]:.2f} (ridge {b[0]:g})")
        extra = "".join(f" {k} error (cm) |" for k in raw)
        print("| held-out start | success | steps | true end offset |e| (cm) | predicted "
              "|e_hat| (cm) | error |e - e_hat| (cm) | closest |e| (cm) | this start's hub "
              "from the training mean (cm) | end grasp point from the training mean hub (cm) |"
              + extra)
        print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |" + " ---: |" * len(raw))
        ends, mean_ends, tracks = [], [], []
        for lp in held:
            log, track = load_start_log(str(lp))
            obs = OffsetObserver()
            res = rollout(log, track, SEGMENT, fit, observer=obs)
            feats = pl.DataFrame([{c: (np.nan if f[c] is None else float(f[c]))
                                   for c in fit.pi_basis.columns} for f in res.features])
            e_hat = fit.policy_features(feats) @ W
            e_true = np.array(obs.offsets[: len(e_hat)])
            e_end, h_end = e_true[-1], e_hat[-1]
            raw_err = [float(np.linalg.norm(
                e_end - (raw_design(feats[-1:], cs, lo_k, hi_k, quad) @ Wk)[0]))
                for cs, quad, lo_k, hi_k, Wk in raw.values()]
            ends.append((np.linalg.norm(e_end), np.linalg.norm(h_end),
                         np.linalg.norm(e_end - h_end), *raw_err))
            closest = min(np.linalg.norm(o) for o in obs.offsets)
            hub_off = float(np.linalg.norm(obs.hub - mean_hub))
            gp_mean = float(np.linalg.norm(obs.end_grasp_point - mean_hub))
            mean_ends.append((hub_off, gp_mean))
            tracks.append((obs.hub, obs.end_grasp_point))
            print(f"| {log.demo_id} | {res.success} | {res.steps} | "
                  f"{100 * ends[-1][0]:.2f} | {100 * ends[-1][1]:.2f} | {100 * ends[-1][2]:.2f} "
                  f"| {100 * closest:.2f} | {100 * hub_off:.2f} | {100 * gp_mean:.2f} |"
                  + "".join(f" {100 * v:.2f} |" for v in raw_err))
        med = np.median(np.array(ends), axis=0)
        print(f"median over {len(ends)}: |e| {100 * med[0]:.2f} cm, |e_hat| {100 * med[1]:.2f}"
              f" cm, |e - e_hat| {100 * med[2]:.2f} cm"
              + "".join(f", {k} error {100 * v:.2f} cm" for k, v in zip(raw, med[3:]))
              + f"; the start's hub from the training mean {100 * np.median([h for h, _ in mean_ends]):.2f}"
              f" cm, the end grasp point from the training mean hub "
              f"{100 * np.median([g for _, g in mean_ends]):.2f} cm")
        H = np.array([h for h, _ in tracks])
        G = np.array([g for _, g in tracks])
        print("does the end follow the hub? over the starts, per base-frame axis x / z (the hub's "
              "y varies by 0.1 cm): the hubs' std, the end grasp points' std, and the slope of "
              "the end point on the hub (1: follows it, 0: goes to the same place whatever the "
              "hub): " + "; ".join(
                  f"{ax}: {100 * H[:, k].std():.2f} / {100 * G[:, k].std():.2f} cm, slope "
                  f"{np.polyfit(H[:, k], G[:, k], 1)[0]:+.2f}"
                  for ax, k in (("x", 0), ("z", 2))))


if __name__ == "__main__":
    main()

"""The criteria against independent computations, and the padded-variable test.

- A variable that only names the demonstration (constant within each, random across) is
  never chosen by the default held-out criterion; the paper's in-sample e_value (and BIC)
  choose it.
- The held-out value error and the policy's held-out action error are reproduced by refitting
  on the training rows with numpy.linalg.lstsq and scoring the held-out rows.
- edf_value is the trace of the hat matrix computed from the rows.
- The bootstrap: its all-folds-once draw is the full fit, its leave-one-fold-out draws sum to
  the held-out error, win rates sum to 1 and repeat for a seed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from sas_pipe.artifacts import selection as O
from sas_pipe.artifacts.features import feature_tables
from sas_pipe.engine import EngineConfig
from sas_pipe.model.bootstrap import draw_scores, draws
from sas_pipe.model.config import SelectConfig
from sas_pipe.model.stats import Stats, returns, segment_rewards, weights
from sas_pipe.select.stage import build_plan, reduce_demos, select
from sas_pipe.testing.synthetic import PADDED, write_padded_run
from sas_pipe.testing.synthetic import PADDED_SEGMENTS as SEGMENTS

ENG = EngineConfig(progress=False)


def _winner(table: pl.DataFrame, segment: str, rank_col: str) -> str:
    return table.filter((pl.col("segment") == segment) & (pl.col(rank_col) == 1))[
        "abstraction"][0]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_demonstration_naming_variable_is_never_chosen_by_default(tmp_path, seed):
    lib = write_padded_run(tmp_path / "run", 12, seed)
    res = select(tmp_path / "run", SelectConfig(abstractions=lib, n_rbf=40, trends=False,
                                                bootstrap_draws=50), ENG)
    assert res.criterion == "heldout"
    for seg in SEGMENTS:
        assert res.chosen[seg] not in PADDED, (seed, seg, res.chosen)
        # in-sample, telling the demonstrations apart pays: the paper's e_value picks the pad
        assert _winner(res.selection, seg, "rank_paper") in PADDED, seed
    paper = select(tmp_path / "run", SelectConfig(abstractions=lib, n_rbf=40, trends=False,
                                                  criterion="paper", bootstrap_draws=0), ENG)
    assert all(paper.chosen[s] in PADDED for s in SEGMENTS)


def _rows(run: Path, segment: str, fit: O.Fit):
    """Per demonstration (file order): Phi (T, p), actions (T, m), returns R (T,)."""
    out = []
    for path in feature_tables(run):
        df = pl.read_parquet(path).filter(pl.col("segment") == segment).sort("step")
        Phi = fit.features(df)
        a = df.select(fit.motor_columns).to_numpy().astype(np.float64)
        out.append((Phi, a, returns(segment_rewards(df.height))))
    return out


def _ridge_lstsq(Phi, y, w, ridge):
    """argmin sum_j w_j (Phi_j x - y_j)^2 + lam |x|^2, lam = ridge * mean(diag(Phi'WPhi)), by
    lstsq on the rows stacked over sqrt(lam) I."""
    sw = np.sqrt(w)[:, None]
    p = Phi.shape[1]
    lam = ridge * float((w[:, None] * Phi * Phi).sum()) / p
    X = np.vstack([Phi * sw, np.sqrt(lam) * np.eye(p)])
    Y = np.vstack([y.reshape(len(w), -1) * sw, np.zeros((p, y.reshape(len(w), -1).shape[1]))])
    return np.linalg.lstsq(X, Y, rcond=None)[0]


@pytest.mark.parametrize("weighting", ["rho", "uniform"])
@pytest.mark.parametrize("basis,ridge,pol_ridge", [("linear", 0.0, 0.0),
                                                   ("rbf", 1e-6, 1e-2)])
def test_heldout_errors_match_an_independent_refit_on_rows(tmp_path, basis, ridge, pol_ridge,
                                                           weighting):
    n, folds, rho = 7, 3, 0.9
    lib = write_padded_run(tmp_path / "run", n, 5)
    cfg = SelectConfig(abstractions=lib, basis=basis, n_rbf=30, ridge=ridge, rho=rho,
                       policy_ridge=pol_ridge, policy_ridges=(pol_ridge,), heldout_folds=folds,
                       trends=False, bootstrap_draws=0, policy_weighting=weighting,
                       policy_basis="same")   # the refit below is in the value's basis

    def policy_weights(T: int) -> np.ndarray:   # the policy fit's sample weights
        return weights(T, rho) if weighting == "rho" else np.ones(T)

    res = select(tmp_path / "run", cfg, ENG)
    fits = O.load_fits(tmp_path / "run")
    for seg in SEGMENTS:
        for name in ("Prog", "WalkPad"):
            fit = fits[(seg, name)]
            demos = _rows(tmp_path / "run", seg, fit)
            v_err = p_err = 0.0
            for f in range(folds):
                train = [d for i, d in enumerate(demos) if i % folds != f]
                test = [d for i, d in enumerate(demos) if i % folds == f]
                Phi = np.vstack([d[0] for d in train])
                w = np.concatenate([weights(len(d[2]), rho) for d in train])
                wv = _ridge_lstsq(Phi, np.concatenate([d[2] for d in train]), w, ridge)[:, 0]
                wpol = np.concatenate([policy_weights(len(d[2])) for d in train])
                wp = _ridge_lstsq(Phi, np.vstack([d[1] for d in train]), wpol, pol_ridge)
                for P, a, R in test:
                    wt = weights(len(R), rho)
                    v_err += float(wt @ (P @ wv - R) ** 2)
                    pt = policy_weights(len(R))
                    p_err += float((pt[:, None] * (P @ wp - a) ** 2).sum())
            row = res.selection.filter((pl.col("segment") == seg)
                                       & (pl.col("abstraction") == name)).row(0, named=True)
            assert row["heldout"] == pytest.approx(v_err, rel=1e-6), (seg, name)
            assert row["heldout_policy"] == pytest.approx(p_err, rel=1e-6), (seg, name)
            assert row["policy_ridge"] == pol_ridge


def test_policy_ridge_is_the_grid_point_with_least_heldout_action_error(tmp_path):
    lib = write_padded_run(tmp_path / "run", 8, 6)
    grid = (1e-8, 1e-4, 1e-1, 10.0)
    errs = {}
    for r in grid:
        t = select(tmp_path / "run", SelectConfig(abstractions=lib, n_rbf=40, trends=False,
                                                  policy_ridge=r, policy_ridges=(r,),
                                                  bootstrap_draws=0), ENG).selection
        errs[r] = t["heldout_policy"].to_numpy()
    chosen = select(tmp_path / "run", SelectConfig(abstractions=lib, n_rbf=40, trends=False,
                                                   policy_ridges=grid, bootstrap_draws=0),
                    ENG).selection
    E = np.stack([errs[r] for r in grid])                 # (grid, rows)
    np.testing.assert_allclose(chosen["heldout_policy"], E.min(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(chosen["policy_ridge"],
                                  np.array(grid)[np.argmin(E, axis=0)])
    # in-sample e_policy grows with the ridge: the grid's choice is not the in-sample one
    assert (chosen["policy_ridge"] > grid[0]).any()


def test_edf_is_the_trace_of_the_hat_matrix(tmp_path):
    lib = write_padded_run(tmp_path / "run", 5, 7)
    ridge = 1e-3
    res = select(tmp_path / "run", SelectConfig(abstractions=lib, n_rbf=30, ridge=ridge,
                                                trends=False, bootstrap_draws=0), ENG)
    fits = O.load_fits(tmp_path / "run")
    for (seg, name), fit in fits.items():
        demos = _rows(tmp_path / "run", seg, fit)
        Phi = np.vstack([d[0] for d in demos])
        w = np.concatenate([weights(len(d[2]), 0.95) for d in demos])
        A = (Phi * w[:, None]).T @ Phi
        lam = ridge * np.trace(A) / A.shape[0]
        X = Phi * np.sqrt(w)[:, None]
        H = X @ np.linalg.solve(A + lam * np.eye(A.shape[0]), X.T)
        row = res.selection.filter((pl.col("segment") == seg) & (pl.col("abstraction") == name))
        assert row["edf_value"][0] == pytest.approx(np.trace(H), rel=1e-8, abs=1e-8)
        assert row["edf_value"][0] < fit.basis.n_basis


def test_bootstrap_draws_reduce_to_the_fit_and_the_heldout_error(tmp_path):
    lib = write_padded_run(tmp_path / "run", 6, 8)
    cfg = SelectConfig(abstractions=lib, n_rbf=30, trends=False, heldout_folds=6)
    run = tmp_path / "run"
    res = select(run, cfg, ENG)
    paths = feature_tables(run)
    plan = build_plan(paths, cfg)
    red = reduce_demos(paths, plan, cfg, ENG)
    for seg in SEGMENTS:
        for a in plan.abstractions:
            p, m = a.basis.n_basis, len(a.motor_columns)
            folds = [f.get((seg, a.name), Stats.zeros(p, m)) for f in red.folds]
            K = len(folds)
            mult = np.vstack([np.ones(K), 1.0 - np.eye(K)])   # all once; each left out
            sc = draw_scores(folds, mult, cfg.ridge, edf=1.0)
            row = res.selection.filter((pl.col("segment") == seg)
                                       & (pl.col("abstraction") == a.name)).row(0, named=True)
            assert sc["paper"][0] == pytest.approx(row["e_value"], rel=1e-9)
            assert np.isnan(sc["heldout"][0])                   # nothing out of bag
            # (total minus a fold vs the sum of the others: the same up to rounding)
            assert sc["heldout"][1:].sum() == pytest.approx(row["heldout"], rel=1e-6)
    t = res.selection.filter(pl.col("eligible"))
    sums = t.group_by("segment").agg(pl.col("win_rate").sum())["win_rate"].to_numpy()
    np.testing.assert_allclose(sums, 1.0)
    # computed again (not the stored selection): the draws are seeded
    assert select(run, cfg, ENG, force=True).selection["win_rate"].equals(
        res.selection["win_rate"])
    np.testing.assert_array_equal(draws(6, 20, 0), draws(6, 20, 0))
    assert not np.array_equal(draws(6, 20, 0), draws(6, 20, 1))
    assert (draws(6, 20, 0).sum(axis=1) == 6).all()


def test_fit_items_packed_to_the_live_functions_restore_the_same_bits(tmp_path):
    """What select sends a solving worker: the folds packed to the functions some sample
    reaches, restored exactly (every array, zeros' signs too), and the same fit."""
    from sas_pipe.fitting.mapreduce import fit_item, fit_task

    lib = write_padded_run(tmp_path / "run", 6, 8)
    for weighting in ("uniform", "rho"):
        cfg = SelectConfig(abstractions=lib, n_rbf=60, trends=False, heldout_folds=3,
                           policy_basis="same", policy_weighting=weighting)
        paths = feature_tables(tmp_path / "run")
        plan = build_plan(paths, cfg)
        red = reduce_demos(paths, plan, cfg, ENG)
        packed_any = False
        for seg in SEGMENTS:
            for a in plan.abstractions:
                folds = tuple(f.get((seg, a.name), a.zero_stats()) for f in red.folds)
                present = tuple((seg, a.name) in f for f in red.folds)
                item = fit_item(folds, present, cfg, draws(3, 10, 0))
                packed_any |= item.live is not None
                for got, want in zip(item.full_folds(), folds):
                    for k in ("A", "b", "z", "c", "Ap", "cp"):
                        x, y = getattr(got, k), getattr(want, k)
                        assert (x is None) == (y is None), k
                        if x is not None:
                            assert np.array_equal(x.view(np.int64), y.view(np.int64)), k
                plain = fit_task(dataclasses.replace(item, folds=folds, live=None, p=0))
                res = fit_task(item)
                assert res.row == plain.row or all(
                    res.row[k] == plain.row[k] or (res.row[k] != res.row[k]
                                                   and plain.row[k] != plain.row[k])
                    for k in res.row)
                assert np.array_equal(res.w, plain.w)
        assert packed_any


def test_fit_items_from_the_packed_folds_are_those_of_the_unpacked_folds(tmp_path):
    """select builds its solve tasks from the reduce's packed folds (`fit_item_of`): the same
    FitItem, array for array and bit for bit, as `fit_item` of the unpacked folds; a fold's
    second chunk is summed as full arrays would be; the counts and reached functions are the
    unpacked folds'."""
    from sas_pipe.fitting.mapreduce import PackedFolds, fit_item, fit_item_of

    lib = write_padded_run(tmp_path / "run", 6, 8)
    for weighting, folds_k in (("uniform", 3), ("rho", 6)):
        cfg = SelectConfig(abstractions=lib, n_rbf=60, trends=False, heldout_folds=folds_k,
                           policy_basis="same", policy_weighting=weighting)
        paths = feature_tables(tmp_path / "run")
        plan = build_plan(paths, cfg)
        red = reduce_demos(paths, plan, cfg, ENG)
        for seg in SEGMENTS:
            for a in plan.abstractions:
                key = (seg, a.name)
                got = fit_item_of([f.get(key) for f in red.packed], a.zero_stats(), cfg, None)
                # as a solve task lays them out (PackedFolds: the zeros sent only if needed)
                sent = PackedFolds.of([f.get(key) for f in red.packed], a.zero_stats(), cfg)
                assert sent.n_live() == (len(got.live) if got.live is not None else a.basis.n_basis
                                         if any(key in f for f in red.packed) else 0)
                laid = sent.item()
                assert (laid.live is None) == (got.live is None) and laid.p == got.p
                assert sent.present == got.present
                pairs = [*zip(laid.folds, got.folds), *zip(sent.full_folds(), got.full_folds())]
                for x, y in pairs:
                    for k in ("A", "b", "z", "c", "d", "Ap", "cp", "dp"):
                        u, v = getattr(x, k), getattr(y, k)
                        assert (u is None) == (v is None), k
                        if u is not None:
                            assert np.array_equal(u.view(np.int64), v.view(np.int64)), k
                full = red.folds
                want = fit_item(tuple(f.get(key, a.zero_stats()) for f in full),
                                tuple(key in f for f in full), cfg, None)
                assert got.present == want.present and got.p == want.p
                assert (got.live is None) == (want.live is None)
                if got.live is not None:
                    assert np.array_equal(got.live, want.live)
                for x, y in zip(got.folds, want.folds):
                    for k in ("A", "b", "z", "c", "d", "Ap", "cp", "dp"):
                        u, v = getattr(x, k), getattr(y, k)
                        assert (u is None) == (v is None), k
                        if u is not None:
                            assert u.shape == v.shape
                            assert np.array_equal(u.view(np.int64), v.view(np.int64)), k
                    assert (x.q, x.y, x.sw, x.n, x.n_demos) == (y.q, y.y, y.sw, y.n, y.n_demos)
                n, n_demos, sw = red.counts(key)
                assert n == sum(f[key].n for f in full if key in f)
                assert n_demos == sum(f[key].n_demos for f in full if key in f)
                want_sw = 0.0
                for f in full:
                    if key in f:
                        want_sw += f[key].sw
                assert sw == want_sw
                diag = np.zeros(a.basis.n_basis, dtype=bool)
                for f in full:
                    if key in f:
                        diag |= np.diagonal(f[key].A) > 0
                assert np.array_equal(red.reached(key, a.basis.n_basis), np.flatnonzero(diag))


def test_a_folds_second_chunk_sums_as_full_arrays(tmp_path, monkeypatch):
    """More demonstrations in a fold than a map task takes: the chunks' packed sums add up to
    the sum of their full arrays, bit for bit."""
    from sas_pipe.fitting import mapreduce

    lib = write_padded_run(tmp_path / "run", 6, 8)
    cfg = SelectConfig(abstractions=lib, n_rbf=60, trends=False, heldout_folds=2)
    paths = feature_tables(tmp_path / "run")
    plan = build_plan(paths, cfg)
    want = reduce_demos(paths, plan, cfg, ENG).folds
    monkeypatch.setattr(mapreduce, "DEMOS_PER_TASK", 1)
    got = reduce_demos(paths, plan, cfg, ENG).folds
    for f, g in zip(want, got):
        assert f.keys() == g.keys()
        for key in f:
            for k in ("A", "b", "z", "c", "d"):
                assert np.array_equal(getattr(f[key], k).view(np.int64),
                                      getattr(g[key], k).view(np.int64)), (key, k)


def test_map_results_packed_restore_the_same_bits_and_refuse_a_negative_zero():
    """What a map task sends back: each sum packed to the functions its samples reach and
    restored exactly; statistics with a -0.0 outside them are sent whole."""
    from sas_pipe.fitting.mapreduce import pack
    from sas_pipe.model.stats import Stats

    s = Stats.zeros(5, 2)
    s.A[np.ix_([1, 3], [1, 3])] = [[2.0, 0.5], [0.5, 1.0]]
    s.b[[1, 3]] = [1.0, -2.0]
    s.z[1], s.c[3, 1] = 0.25, 7.0
    p = pack(s)
    assert p.live.tolist() == [1, 3] and p.stats.A.shape == (2, 2)
    back = p.unpacked()
    for k in ("A", "b", "z", "c"):
        assert np.array_equal(getattr(back, k).view(np.int64), getattr(s, k).view(np.int64))
    s.b[0] = -0.0
    assert pack(s).live is None and pack(s).unpacked() is s


def test_one_task_per_space_gives_every_rung_the_fit_of_its_first_folds(tmp_path):
    """The learning curve's rungs of a (segment, abstraction) solved in one task (the folds
    sent once) give, rung by rung, the results of a task of that rung's first folds."""
    from sas_pipe.fitting.mapreduce import FitGroup, fit_group_task, fit_item, fit_task

    lib = write_padded_run(tmp_path / "run", 6, 8)
    cfg = SelectConfig(abstractions=lib, n_rbf=60, trends=False, heldout_folds=6)
    paths = feature_tables(tmp_path / "run")
    plan = build_plan(paths, cfg)
    red = reduce_demos(paths, plan, cfg, ENG)
    a = plan.abstractions[0]
    key = (SEGMENTS[0], a.name)
    folds = tuple(f.get(key, a.zero_stats()) for f in red.folds)
    present = tuple(key in f for f in red.folds)
    rungs = ((3, draws(3, 10, 0)), (6, draws(6, 10, 0)), (5, None))
    got = fit_group_task(FitGroup(fit_item(folds, present, cfg, None), rungs))
    for res, (k, boot) in zip(got, rungs):
        want = fit_task(fit_item(folds[:k], present[:k], cfg, boot))
        assert set(res.row) == set(want.row)
        for c in res.row:
            assert res.row[c] == want.row[c] or (res.row[c] != res.row[c]
                                                 and want.row[c] != want.row[c]), c
        assert np.array_equal(res.w, want.w) and np.array_equal(res.w_pi, want.w_pi)
        assert (res.draws is None) == (boot is None)
        if boot is not None:
            for c, v in res.draws.items():
                assert np.array_equal(v, want.draws[c], equal_nan=True), c

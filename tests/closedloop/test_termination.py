"""The learned switch (closedloop/termination.py): the initiation classifier on small exact
tables."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from sas_pipe.closedloop.termination import fit_classifier, logistic, pair_rows


def _table(xs_a, xs_b, demo=0):
    """One demonstration: skill a's rows (feature f), then skill b's."""
    f = [*xs_a, *xs_b]
    return pl.DataFrame({"segment": ["a"] * len(xs_a) + ["b"] * len(xs_b),
                         "step": list(range(len(f))), "f": f, "g": [float(demo)] * len(f)})


def test_rows_are_the_states_inside_a_but_its_last_and_the_first_of_b():
    x, y = pair_rows([_table([0.0, 1.0, 2.0], [3.0, 4.0])], "a", "b", ["f"])
    assert x[:, 0].tolist() == [0.0, 1.0, 3.0] and y.tolist() == [0.0, 0.0, 1.0]


def test_separable_starts_are_learned_and_fire_only_there():
    tables = [_table(list(np.linspace(0, 1, 30) + d), [5.0 + d, 6.0], d) for d in range(4)]
    c = fit_classifier(tables, "a", "b", ["f"])
    assert (c.n_pos, c.n_neg) == (4, 4 * 29)
    assert c.train_balanced_acc == 1.0
    assert c({"f": 5.5}) and not c({"f": 0.5})
    # a missing reading is the mean: z = 0, the bias alone
    assert c.prob(np.array([[np.nan]]))[0] == pytest.approx(1 / (1 + np.exp(-c.b)))


def test_the_classes_weigh_equally_whatever_their_counts():
    z = np.array([[0.0]] * 99 + [[1.0]])
    y = np.array([0.0] * 99 + [1.0])
    w, b = logistic(z, y, np.where(y > 0, 50.0, 100 / 198), l2=0.0)
    # both classes' weight halves: the boundary sits between them
    assert 1 / (1 + np.exp(-(w[0] + b))) > 0.5 > 1 / (1 + np.exp(-b))


def test_no_positive_is_a_one_line_error():
    with pytest.raises(ValueError, match="no start of b"):
        fit_classifier([_table([0.0, 1.0], [])], "a", "b", ["f"])

"""Basis functions Phi(s) for one abstraction's state space.

Two kinds (DESIGN.md "select"):

- `rbf` (default): every sensor variable is tiled separately over its *declared* range
  `[lo, hi]` (from the table's `sas_pipe.ranges` metadata, never from the data) by `m` Gaussian
  RBFs, `m = max(2, n_rbf // n_vars)` (200 in all: 4 variables -> 50 each, 8 -> 25), plus one
  constant function. Centres sit at `lo + i * delta`, `delta = (hi - lo) / (m - 1)`; the width
  (standard deviation) is `width_spacings * delta` (default 1: neighbours cross at exp(-1/8)).
  Each Gaussian is truncated to zero beyond `cutoff_widths` widths (default 3, where it has
  fallen to exp(-4.5) = 0.011), so a sample activates a fixed band of at most
  `ceil(2 * cutoff_widths * width_spacings)` functions per variable (6 by default). The truncated
  function *is* the basis: the dense and the banded accumulations compute the same numbers.
  A null (NaN) variable contributes zeros.
- `linear`: the raw columns (nulls as 0), no scaling, plus a constant 1.
- `quadratic` (a policy basis; not the paper's): each column scaled by its declared range to
  z = (x - mid) / half-width (so z is in [-1, 1] on the range, and the products below stay of
  order one whatever the column's units), then z, every product z_i z_j with i <= j, and a
  constant 1: n + n (n + 1) / 2 + 1 functions. A null contributes zeros (z = 0). It adds to the
  linear policy the interactions a linear map cannot make (a turn that depends on heading
  *and* lateral offset, a gripper that closes only near the hub), still without tiling.

The constant is always the last function. `band(X)` gives the sparse form used by the fast
accumulation (column indices and values, a fixed number per sample), `dense(X)` the full matrix.

A fitted basis may carry its **support** (`support`, select's `--basis-support data`): the
indices of the functions the fit was made over, those some training sample activates. The
tiling is unchanged (every demonstration is tiled alike, the indices are the declared
basis'), but a function outside the support contributes nothing: `band` and `dense` give it
0 (its weight is 0 too), so a value or policy computed online from these features is the one
the fit describes. `off_support(X)` tells the samples that would have activated a dropped
function. `support=None` (a basis before fitting, a fit with `--basis-support all`, and every
fits.parquet written before the option) keeps every function.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from dataclasses import dataclass, field

import numpy as np

from sas_pipe.errors import ConfigError
from sas_pipe.model.stats import dense_from_band

BASES = ("rbf", "linear", "quadratic")
DEFAULT_N_RBF = 200
DEFAULT_WIDTH_SPACINGS = 1.0
DEFAULT_CUTOFF_WIDTHS = 3.0
FLOAT_MAX = float(np.finfo(np.float64).max)


@dataclass(frozen=True)
class Basis:
    """A basis over the sensor `columns` of one abstraction.

    kind: "rbf", "linear" or "quadratic".
    columns: the sensor column names, in the order of the rows of X.
    ranges: declared (lo, hi) per column (rbf and quadratic; empty for linear).
    n_per_var: RBFs per column (rbf only).
    width_spacings: Gaussian standard deviation in units of the centre spacing.
    cutoff_widths: truncation radius in units of the standard deviation.
    support: the kept functions of a fitted basis (ascending indices into the n_basis
        functions); None: all of them.
    """

    kind: str
    columns: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...] = ()
    n_per_var: tuple[int, ...] = ()
    width_spacings: float = DEFAULT_WIDTH_SPACINGS
    cutoff_widths: float = DEFAULT_CUTOFF_WIDTHS
    support: tuple[int, ...] | None = None
    _offsets: tuple[int, ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in BASES:
            raise ConfigError("basis", self.kind, f"one of {', '.join(BASES)}")
        if self.kind == "rbf":
            if len(self.ranges) != len(self.columns) or len(self.n_per_var) != len(self.columns):
                raise ValueError("rbf basis needs one range and one count per column")
            offsets = np.concatenate([[0], np.cumsum(self.n_per_var)]).astype(int)
            object.__setattr__(self, "_offsets", tuple(int(o) for o in offsets))
        if self.kind == "quadratic" and len(self.ranges) != len(self.columns):
            raise ValueError("quadratic basis needs one range per column")
        if self.support is not None:
            keep = tuple(int(i) for i in self.support)
            if any(b <= a for a, b in itertools.pairwise(keep)) or (
                    keep and not 0 <= keep[0] <= keep[-1] < self.n_basis):
                raise ValueError(f"support must be ascending distinct indices in "
                                 f"[0, {self.n_basis})")
            object.__setattr__(self, "support", keep)

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def rbf(cls, columns: list[str] | tuple[str, ...], ranges: dict[str, tuple[float, float]],
            n_rbf: int = DEFAULT_N_RBF, width_spacings: float = DEFAULT_WIDTH_SPACINGS,
            cutoff_widths: float = DEFAULT_CUTOFF_WIDTHS) -> Basis:
        """Tile each column over ranges[column] with max(2, n_rbf // len(columns)) RBFs."""
        m = max(2, n_rbf // max(1, len(columns)))
        rs = tuple((float(ranges[c][0]), float(ranges[c][1])) for c in columns)
        return cls("rbf", tuple(columns), rs, (m,) * len(columns), float(width_spacings),
                   float(cutoff_widths))

    @classmethod
    def linear(cls, columns: list[str] | tuple[str, ...]) -> Basis:
        return cls("linear", tuple(columns))

    @classmethod
    def quadratic(cls, columns: list[str] | tuple[str, ...],
                  ranges: dict[str, tuple[float, float]]) -> Basis:
        """z, z_i z_j (i <= j) and 1, z each column scaled by its declared range."""
        rs = tuple((float(ranges[c][0]), float(ranges[c][1])) for c in columns)
        return cls("quadratic", tuple(columns), rs)

    def with_support(self, support: np.ndarray | list[int] | tuple[int, ...] | None) -> Basis:
        """This basis restricted to the functions `support` (None, or every function: the
        basis with no support, which keeps all and describes itself as before)."""
        keep = None if support is None else tuple(int(i) for i in np.asarray(support))
        if keep is not None and keep == tuple(range(self.n_basis)):
            keep = None
        return dataclasses.replace(self, support=keep)

    # --- description --------------------------------------------------------------------------
    @property
    def n_basis(self) -> int:
        n = len(self.columns)
        if self.kind == "linear":
            return n + 1
        if self.kind == "quadratic":
            return n + n * (n + 1) // 2 + 1
        return self._offsets[-1] + 1

    @property
    def n_kept(self) -> int:
        """Functions the basis keeps (n_basis without a support)."""
        return self.n_basis if self.support is None else len(self.support)

    def kept_mask(self) -> np.ndarray:
        """(n_basis,) bool: the functions kept."""
        mask = np.ones(self.n_basis, dtype=bool)
        if self.support is not None:
            mask[:] = False
            mask[list(self.support)] = True
        return mask

    @functools.cached_property
    def _dropped_functions(self) -> np.ndarray:
        """Indices of the functions outside the support (made once per basis)."""
        return np.flatnonzero(~self.kept_mask())

    @property
    def band_width(self) -> int:
        """Functions a sample can activate per variable (rbf)."""
        return math.ceil(2 * self.cutoff_widths * self.width_spacings)

    @property
    def nnz_per_sample(self) -> int:
        """Entries of the banded form per sample (fixed; some may hold zeros)."""
        if self.kind in ("linear", "quadratic"):
            return self.n_basis
        return len(self.columns) * self.band_width + 1

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "columns": list(self.columns), "n_basis": self.n_basis,
             "constant_index": self.n_basis - 1}
        if self.kind == "rbf":
            d.update(ranges=[list(r) for r in self.ranges], n_per_var=list(self.n_per_var),
                     width_spacings=self.width_spacings, cutoff_widths=self.cutoff_widths)
        elif self.kind == "quadratic":
            d.update(ranges=[list(r) for r in self.ranges])
        if self.support is not None:   # absent: every function (and the bytes of before)
            d["support"] = list(self.support)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> Basis:
        """The reader's half of `to_dict`; a description without `support` (every file
        written before it existed) keeps every function."""
        if d["kind"] == "linear":
            basis = cls.linear(d["columns"])
        elif d["kind"] == "quadratic":
            basis = cls("quadratic", tuple(d["columns"]),
                        tuple(tuple(map(float, r)) for r in d["ranges"]))
        else:
            basis = cls("rbf", tuple(d["columns"]),
                        tuple(tuple(map(float, r)) for r in d["ranges"]),
                        tuple(int(m) for m in d["n_per_var"]), float(d["width_spacings"]),
                        float(d["cutoff_widths"]))
        support = d.get("support")
        return basis if support is None else basis.with_support(support)

    @classmethod
    def from_json(cls, text: str) -> Basis:
        return cls.from_dict(json.loads(text))

    # --- evaluation ---------------------------------------------------------------------------
    def band(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sparse form of Phi(X).

        X: (T, n_vars) float64, NaN for null. Returns (cols, vals), both (T, nnz_per_sample):
        Phi[t, cols[t, k]] += vals[t, k]. Inactive slots hold value 0 at a valid column, and
        no column repeats within a row with a non-zero value. A function outside `support`
        holds 0 (its slot parked like an inactive one).
        """
        cols, vals = self._band(X)
        if self.support is None:
            return cols, vals
        return self._drop(cols, vals, ~self.kept_mask())

    def off_support(self, X: np.ndarray) -> np.ndarray:
        """(T,) bool: the samples of X that activate (non-zero) some function outside
        `support` (all False without one): states where the fit has no data under a function
        the declared tiling puts there."""
        X = np.asarray(X, dtype=np.float64)
        if self.support is None:
            return np.zeros(len(X), dtype=bool)
        cols, vals = self._band(X)
        return ((~self.kept_mask())[cols] & (vals != 0)).any(axis=1)

    def _drop(self, cols: np.ndarray, vals: np.ndarray, dropped: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """(cols, vals) with every slot on a `dropped` function zeroed. The constant's column
        takes the parked slots and is set by the last one (dense_from_band), so it is
        zeroed there."""
        vals = vals.copy()
        last = self.n_basis - 1
        off = dropped[cols]
        off[:, -1] = False
        vals[off] = 0.0
        cols = np.where(off, last, cols)
        if dropped[last]:
            vals[:, -1] = 0.0
        return cols, vals

    def _band(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`band` of every function, the support aside."""
        X = np.asarray(X, dtype=np.float64)
        T = X.shape[0]
        if self.kind == "linear":
            cols = np.broadcast_to(np.arange(self.n_basis), (T, self.n_basis)).copy()
            vals = np.ones((T, self.n_basis))
            vals[:, :-1] = np.nan_to_num(X, nan=0.0)
            return cols, vals
        if self.kind == "quadratic":
            lo = np.array([a for a, _ in self.ranges])
            hi = np.array([b for _, b in self.ranges])
            z = np.nan_to_num((X - 0.5 * (lo + hi)) / (0.5 * (hi - lo)), nan=0.0)
            i, j = np.triu_indices(len(self.columns))
            vals = np.concatenate([z, z[:, i] * z[:, j], np.ones((T, 1))], axis=1)
            cols = np.broadcast_to(np.arange(self.n_basis), (T, self.n_basis)).copy()
            return cols, vals
        L = self.band_width
        r = self.cutoff_widths * self.width_spacings
        nv = len(self.columns)
        lo = np.array([a for a, _ in self.ranges])
        m = np.array(self.n_per_var)
        delta = (np.array([b for _, b in self.ranges]) - lo) / (m - 1)
        null = np.isnan(X)
        # u: position in units of the centre spacing, per variable; clipped far outside the
        # tiling so the integer band stays small (every function there is zero anyway).
        u = np.clip(np.where(null, -1e6, (X - lo) / delta), -r - 2.0, m + r + 1.0)
        start = np.floor(u - r).astype(np.int64) + 1           # first i with i > u - r
        idx = start[:, :, None] + np.arange(L)                  # (T, nv, L)
        dist = idx - u[:, :, None]                              # i - u, in spacings
        keep = ((idx >= 0) & (idx < m[None, :, None]) & (dist <= r) & (dist > -r)
                & ~null[:, :, None])
        g = np.exp(-0.5 * (dist / self.width_spacings) ** 2)
        offsets = np.array(self._offsets[:-1])[None, :, None]
        # Zero slots are parked on the constant's column, which no variable's band uses, so a
        # live column never repeats within a row.
        cols = np.empty((T, nv * L + 1), dtype=np.int64)
        vals = np.empty((T, nv * L + 1))
        cols[:, :-1] = np.where(keep, offsets + idx, self.n_basis - 1).reshape(T, nv * L)
        vals[:, :-1] = np.where(keep, g, 0.0).reshape(T, nv * L)
        cols[:, -1] = self.n_basis - 1
        vals[:, -1] = 1.0
        return cols, vals

    def dense(self, X: np.ndarray) -> np.ndarray:
        """Phi(X): (T, n_basis) float64."""
        if self.kind == "linear":
            # the banded form's values put in place directly (the same numbers, a few array
            # operations instead of some twenty: a rollout's policy, once a control step)
            X = np.asarray(X, dtype=np.float64)
            if X.ndim == 2 and X.shape[0] == 1 and X.shape[1] == self.n_basis - 1:
                # one state (a rollout's, every control step): the same clamp on Python
                # floats (NaN to 0, then the minimum, then the maximum; a tie keeps the value,
                # as np.minimum and np.maximum do), one array made instead of six
                Phi = np.array([[0.0 if math.isnan(v) else max(min(v, FLOAT_MAX), -FLOAT_MAX)
                                 for v in X[0].tolist()] + [1.0]])
                if self.support is not None:
                    Phi[:, self._dropped_functions] = 0.0
                return Phi
            Phi = np.ones((X.shape[0], self.n_basis))
            # np.nan_to_num(X, nan=0.0), as `band` takes it (infinities to the largest
            # finite floats), in four array operations instead of its dozen
            raw = Phi[:, :-1]
            np.copyto(raw, np.where(np.isnan(X), 0.0, X))
            np.minimum(raw, FLOAT_MAX, out=raw)
            np.maximum(raw, -FLOAT_MAX, out=raw)
            if self.support is not None:
                Phi[:, self._dropped_functions] = 0.0
            return Phi
        cols, vals = self.band(X)
        return dense_from_band(cols, vals, self.n_basis)

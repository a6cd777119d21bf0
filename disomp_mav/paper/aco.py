"""Search module: distributed ant-colony optimisation over a pheromone grid (paper Sec. 3.2).

Each agent owns one :class:`PheromoneMap`. Per step it applies the local update of
Eq. 15-16 around every UAV it knows of (its own position and its neighbours' predicted
ones), the global update of Eq. 17 every ``global_interval_steps`` steps, and chooses the
next cell by Eq. 18 over its candidate set.
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid

__all__ = ["local_kernel", "PheromoneMap", "transition_scores", "choose_candidate"]


def local_kernel(radius_cells: float, attenuation: float, reach: int | None = None) -> np.ndarray:
    """Eq. 16 on a (2R+1)^2 patch: ``attenuation * (R^4 - d^4) / R^4`` for d <= R, else 0.

    ``d`` is the distance in cells from the patch centre. float32, like the map. ``reach``
    crops the patch to that half-width, as :func:`~disomp_mav.grid.disk_mask` does.
    """
    r = int(np.floor(radius_cells))
    if reach is not None:
        r = min(r, reach)
    yy, xx = (a.astype(np.float64) for a in np.ogrid[-r : r + 1, -r : r + 1])
    d4 = (xx * xx + yy * yy) ** 2
    r4 = float(radius_cells) ** 4
    k = np.where(d4 <= r4, attenuation * (r4 - d4) / r4, 0.0)
    return k.astype(np.float32)


class PheromoneMap:
    """tau of one agent: a float32 grid plus a scalar offset that carries Eq. 17.

    The global update adds the same amount to every cell, so it is kept as one number
    (``offset``) instead of a full-grid write; ``tau = stored + offset``. tau never goes
    below zero: Eq. 18 raises it to the power alpha, and a negative pheromone would
    otherwise rank above a small positive one.
    """

    def __init__(self, grid: Grid, initial: float):
        self.grid = grid
        self.stored = np.full((grid.ny, grid.nx), initial, dtype=np.float32)
        self.offset = 0.0

    def local_update(self, ix: int, iy: int, kernel: np.ndarray) -> None:
        """Eq. 15: subtract the Eq. 16 kernel centred on cell (ix, iy), floored at tau = 0."""
        r = kernel.shape[0] // 2
        rows, cols, krows, kcols = self.grid.patch(ix, iy, r)
        view = self.stored[rows, cols]
        np.subtract(view, kernel[krows, kcols], out=view)
        np.maximum(view, np.float32(-self.offset), out=view)

    def global_update(self, uncertainty_f: float, global_update: float) -> None:
        """Eq. 17: tau += F * Delta tau_g0 at every cell."""
        self.offset += uncertainty_f * global_update

    def at(self, cells: list[tuple[int, int]]) -> np.ndarray:
        """tau at each cell (ix, iy)."""
        ix = np.fromiter((c[0] for c in cells), dtype=np.intp, count=len(cells))
        iy = np.fromiter((c[1] for c in cells), dtype=np.intp, count=len(cells))
        return self.stored[iy, ix].astype(np.float64) + self.offset

    def values(self) -> np.ndarray:
        """The whole tau grid (a new array)."""
        return self.stored + np.float32(self.offset)


def transition_scores(tau: np.ndarray, eta: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """The quantity Eq. 18 maximises: tau^alpha * eta^beta, per candidate.

    Where the powers would overflow (a large pheromone to a large alpha) the scores are
    taken in float64 logarithms and scaled so the best is 1: the ranking and the shares are
    the same, and no score is inf or NaN.
    """
    with np.errstate(over="ignore", under="ignore"):
        s = np.power(tau, alpha) * np.power(eta, beta)
    if np.all(np.isfinite(s)):
        return s
    with np.errstate(divide="ignore"):
        logs = alpha * np.log(np.asarray(tau, np.float64)) + beta * np.log(np.asarray(eta, np.float64))
    return np.exp(logs - logs.max())


def choose_candidate(
    scores: np.ndarray, feasible: np.ndarray, rng: np.random.Generator, exploration_prob: float
) -> int | None:
    """Eq. 18's argmax over the feasible candidates (ties broken at random).

    With probability ``exploration_prob`` the choice is instead drawn in proportion to
    the scores (the pseudo-random proportional rule of Ant Colony System). None when no
    candidate is feasible.
    """
    idx = np.flatnonzero(feasible)
    if len(idx) == 0:
        return None
    s = scores[idx]
    if exploration_prob > 0.0 and rng.random() < exploration_prob and s.sum() > 0.0:
        return int(idx[rng.choice(len(idx), p=s / s.sum())])
    best = np.flatnonzero(s == s.max())
    return int(idx[best[0] if len(best) == 1 else rng.choice(best)])

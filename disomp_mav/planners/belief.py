"""Where undetected targets may be: a belief map for the search of ``disomp+``.

The area is cut into coarse cells (``cell_m``, about a step). Each cell holds the expected
mass of targets not yet seen there, split over eight headings, because targets move in
straight lines (or nearly): uniform at first, over cells and headings; a sensor footprint
(R_S about a UAV: this one's, or a neighbour's as its reports say) empties its cells; and
each heading's mass moves on at the targets' speed (``target_step_m`` per step), a cell at
a time as it accrues, reflected at the area's edge into the mirrored heading as the targets
are. A small share of each heading's mass (``turn_share`` a step) turns to the next
headings, for targets that wander; it is applied when the mass next moves.

The search reads two things off the mass summed over headings:

- :meth:`BeliefMap.swept_pairs`: the mass two footprints in a row would newly sweep, each
  cell once;
- :meth:`BeliefMap.pull`: the mass around a point weighted by ``exp(-r / length_m)``,
  summed by an FFT convolution (the kernel transformed once), from a map in which cells
  nearer a neighbour than this UAV count less, so that UAVs spread over the area instead of
  chasing the same mass.

Frame: local metres, x east, y north; arrays indexed ``[iy, ix]``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.fft import irfft2, next_fast_len, rfft2

__all__ = ["BeliefMap", "HEADINGS"]

HEADINGS = 8
_DIRS = [(round(math.cos(2 * math.pi * k / HEADINGS), 9), round(math.sin(2 * math.pi * k / HEADINGS), 9)) for k in range(HEADINGS)]
# the heading a target takes when it bounces off an east/west edge, or a north/south one
_MIRROR_X = [(HEADINGS // 2 - k) % HEADINGS for k in range(HEADINGS)]
_MIRROR_Y = [(-k) % HEADINGS for k in range(HEADINGS)]


class BeliefMap:
    """The mass of undetected targets per coarse cell and heading, for one UAV's search."""

    def __init__(self, width_m: float, height_m: float, cell_m: float, sensor_m: float, target_step_m: float,
                 turn_share: float = 0.02):
        self.cell_m = cell_m
        self.nx = max(1, int(math.ceil(width_m / cell_m)))
        self.ny = max(1, int(math.ceil(height_m / cell_m)))
        self.by_heading = np.full((HEADINGS, self.ny, self.nx), 1.0 / HEADINGS)
        self.mass = self.by_heading.sum(axis=0)
        self.sensor_m = sensor_m
        r = int(math.ceil(sensor_m / cell_m))
        yy, xx = np.mgrid[-r : r + 2, -r : r + 2]
        # offsets from the cell below-left of a point that can hold a centre within R_S of it
        near = (np.maximum(np.abs(xx - 0.5) - 0.5, 0) ** 2 + np.maximum(np.abs(yy - 0.5) - 0.5, 0) ** 2) <= (sensor_m / cell_m) ** 2
        self._off = np.column_stack([xx[near], yy[near]])
        self._speed_cells = target_step_m / cell_m
        self._acc = np.zeros((HEADINGS, 2))  # cells of motion accrued per heading (x, y)
        self._turn = turn_share
        self._turn_due = 0.0
        self._pull_field: np.ndarray | None = None
        self._kernel_key = None
        self._kernel_fft = None
        self._spare: np.ndarray | None = None   # buffers of step's turning, reused
        self._sides: np.ndarray | None = None
        self._marks: np.ndarray | None = None   # scratch rows of cell marks for swept_pairs
        self._centres: tuple[np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------------ changes

    def _footprints(self, x_m, y_m) -> np.ndarray:
        """Flat cell indices of the footprints at many points: (..., K), -1 where none."""
        x_m, y_m = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
        cx, cy = x_m / self.cell_m - 0.5, y_m / self.cell_m - 0.5
        ix = np.floor(cx).astype(int)[..., None] + self._off[:, 0]
        iy = np.floor(cy).astype(int)[..., None] + self._off[:, 1]
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        ok &= (ix - cx[..., None]) ** 2 + (iy - cy[..., None]) ** 2 <= (self.sensor_m / self.cell_m) ** 2
        return np.where(ok, iy * self.nx + ix, -1)

    def clear(self, x_m, y_m) -> float:
        """Footprints at (x, y) (a point, or arrays of points): their cells are empty now.
        Returns the mass removed."""
        cells = self._footprints(x_m, y_m).ravel()
        cells = np.unique(cells[cells >= 0]) if cells.size > len(self._off) else cells[cells >= 0]   # each cell once
        flat = self.mass.ravel()
        removed = float(flat[cells].sum())
        if removed:
            self.by_heading.reshape(HEADINGS, -1)[:, cells] = 0.0
            flat[cells] = 0.0
        return removed

    def footprint_mass(self, x_m: float, y_m: float) -> float:
        """The mass a footprint at (x, y) would sweep now."""
        cells = self._footprints(x_m, y_m)
        return float(self.mass.ravel()[cells[cells >= 0]].sum())

    def _shift(self, k: int, axis: int, sign: int, bounced: list) -> None:
        """Move heading k's mass one cell along ``axis`` (1: x, 0: y) by ``sign``; what
        crosses the edge is put in ``bounced``, to go back into the mirrored heading in the
        edge cells once every heading has moved (so it does not move twice in one step)."""
        m = self.by_heading[k]
        mirror = (_MIRROR_X if axis == 1 else _MIRROR_Y)[k]
        mt = m.T if axis == 0 else m  # rows: work on the transpose, the same code
        if sign > 0:
            edge = mt[:, -1].copy()
            mt[:, 1:] = mt[:, :-1].copy()
            mt[:, 0] = 0.0
        else:
            edge = mt[:, 0].copy()
            mt[:, :-1] = mt[:, 1:].copy()
            mt[:, -1] = 0.0
        bounced.append((mirror, axis, -1 if sign > 0 else 0, edge))

    def step(self) -> None:
        """One step of target motion."""
        if self._speed_cells <= 0.0:
            return
        bounced: list = []
        for k, (dx, dy) in enumerate(_DIRS):
            self._acc[k] += (dx * self._speed_cells, dy * self._speed_cells)
            for axis, col in ((1, 0), (0, 1)):
                while abs(self._acc[k, col]) >= 1.0 - 1e-9:  # 10 x 0.1 is 0.999...
                    sign = 1 if self._acc[k, col] > 0 else -1
                    self._shift(k, axis, sign, bounced)
                    self._acc[k, col] -= sign
        for mirror, axis, where, edge in bounced:
            target = self.by_heading[mirror].T if axis == 0 else self.by_heading[mirror]
            target[:, where] += edge
        self._turn_due += self._turn
        if bounced:
            if self._turn_due > 0.0:  # the turns of the steps since the last move, all at once
                b, t = self.by_heading, min(self._turn_due, 1.0)
                if self._spare is None:
                    self._spare, self._sides = np.empty_like(b), np.empty_like(b)
                sides, out = self._sides, self._spare   # each heading's two neighbours, summed
                np.add(b[:-2], b[2:], out=sides[1:-1])
                np.add(b[-1], b[1], out=sides[0])
                np.add(b[-2], b[0], out=sides[-1])
                np.multiply(sides, 0.5 * t, out=sides)
                np.multiply(b, 1.0 - t, out=out)
                out += sides
                self.by_heading, self._spare = out, b
                self._turn_due = 0.0
            self.mass = self.by_heading.sum(axis=0)

    # ------------------------------------------------------------------ what the search reads

    def swept_pairs(self, x1: np.ndarray, y1: np.ndarray, x2: np.ndarray, y2: np.ndarray) -> np.ndarray:
        """Mass newly swept by a footprint at first point i, then at its second point (i, j),
        each cell once: arrays x1, y1 (n,) and x2, y2 (n, m); returns (n, m)."""
        n_cells = self.nx * self.ny
        a = self._footprints(x1, y1)                    # (n, K)
        b = self._footprints(x2, y2)                    # (n, m, K)
        a = np.where(a >= 0, a, n_cells)                # no cell: the spare slot past the map
        b = np.where(b >= 0, b, n_cells)
        flat = np.append(self.mass.ravel(), 0.0)
        rows = np.arange(a.shape[0])[:, None]
        if self._marks is None or self._marks.shape[0] < a.shape[0]:
            self._marks = np.zeros((a.shape[0], n_cells + 1), dtype=bool)
        marks = self._marks
        marks[rows, a] = True                           # first footprint i's cells, in row i
        seen = marks[rows[:, :, None], b]               # (n, m, K): cell already in footprint i
        marks[rows, a] = False
        return flat[a].sum(axis=-1)[:, None] + np.where(seen, 0.0, flat[b]).sum(axis=-1)

    def refresh_pull(self, length_m: float, me: tuple[float, float], others: list[tuple[float, float]],
                     others_weight: float = 0.25) -> None:
        """Recompute the pull field: the mass, cells nearer a neighbour than this UAV weighted
        by ``others_weight``, convolved with exp(-r / length_m)."""
        share = np.ones_like(self.mass)
        if others:
            if self._centres is None:
                ys, xs = np.mgrid[0 : self.ny, 0 : self.nx]
                self._centres = ((xs + 0.5) * self.cell_m, (ys + 0.5) * self.cell_m)
            cx, cy = self._centres
            d_me = np.hypot(cx - me[0], cy - me[1])
            nearer = np.zeros(d_me.shape, dtype=bool)
            for ox, oy in others:
                nearer |= np.hypot(cx - ox, cy - oy) < d_me
            share = np.where(nearer, others_weight, 1.0)
        key = (length_m, self.ny, self.nx)
        if self._kernel_key != key:
            r = int(math.ceil(3.0 * length_m / self.cell_m))
            yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
            kernel = np.exp(-np.hypot(xx, yy) * self.cell_m / length_m)
            shape = (next_fast_len(self.ny + 2 * r, real=True), next_fast_len(self.nx + 2 * r, real=True))
            self._kernel_fft = (rfft2(kernel, shape), r, shape)
            self._kernel_key = key
        kf, r, shape = self._kernel_fft
        full = irfft2(rfft2(self.mass * share, shape) * kf, shape)
        self._pull_field = full[r : r + self.ny, r : r + self.nx]

    def pull(self, x_m, y_m) -> np.ndarray:
        """The pull field at each point (0 before :meth:`refresh_pull`)."""
        x_m, y_m = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
        if self._pull_field is None:
            return np.zeros(x_m.shape)
        ix = np.clip((x_m // self.cell_m).astype(int), 0, self.nx - 1)
        iy = np.clip((y_m // self.cell_m).astype(int), 0, self.ny - 1)
        return self._pull_field[iy, ix]

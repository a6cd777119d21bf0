"""The grid: cells of side ``cell_m``, cell (ix, iy) with x east and y north.

Maps are numpy arrays indexed ``[iy, ix]``. Disk-shaped footprints are applied as small
patches around a cell, clipped at the area's edge, so that one update costs the area of
the footprint, never the whole grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Grid", "disk_mask", "disk_cells", "CoverageMap"]


@dataclass(frozen=True)
class Grid:
    nx: int
    ny: int
    cell_m: float

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The cell holding the point, clipped to the grid."""
        ix = min(max(int(x_m // self.cell_m), 0), self.nx - 1)
        iy = min(max(int(y_m // self.cell_m), 0), self.ny - 1)
        return ix, iy

    def centre_of(self, ix: int, iy: int) -> tuple[float, float]:
        """Local metres of the cell's centre."""
        return (ix + 0.5) * self.cell_m, (iy + 0.5) * self.cell_m

    def patch(self, ix: int, iy: int, r: int) -> tuple[slice, slice, slice, slice]:
        """Slices (map rows, map cols, kernel rows, kernel cols) of a (2r+1)^2 kernel at (ix, iy)."""
        x0, x1 = ix - r, ix + r + 1
        y0, y1 = iy - r, iy + r + 1
        kx0, ky0 = max(0, -x0), max(0, -y0)
        kx1 = 2 * r + 1 - max(0, x1 - self.nx)
        ky1 = 2 * r + 1 - max(0, y1 - self.ny)
        return (
            slice(max(y0, 0), min(y1, self.ny)),
            slice(max(x0, 0), min(x1, self.nx)),
            slice(ky0, ky1),
            slice(kx0, kx1),
        )


def disk_mask(radius_cells: float, reach: int | None = None) -> np.ndarray:
    """Boolean (2r+1)^2 mask of the cells whose centres lie within ``radius_cells``.

    ``reach`` crops it to a half-width of that many cells: a disk wider than the grid
    touches no cell beyond ``max(nx, ny)`` from its centre, so cropping there changes no
    update while bounding the mask by the grid's size.
    """
    r = int(math.floor(radius_cells))
    if reach is not None:
        r = min(r, reach)
    yy, xx = np.ogrid[-r : r + 1, -r : r + 1]
    return (xx * xx + yy * yy) <= radius_cells * radius_cells


def disk_cells(radius_cells: float) -> int:
    """How many cell centres lie within ``radius_cells`` of a centre (the uncropped mask's count)."""
    r = int(math.floor(radius_cells))
    r2 = radius_cells * radius_cells
    total = 0
    for y in range(-r, r + 1):
        w = math.isqrt(max(0, int(r2 - y * y)))
        while (w + 1) ** 2 + y * y <= r2:
            w += 1
        while w > 0 and w * w + y * y > r2:
            w -= 1
        total += 2 * w + 1 if w * w + y * y <= r2 else 0
    return total


class CoverageMap:
    """Which cells have been searched (Eq. 2's node_xy), and how many."""

    def __init__(self, grid: Grid, radius_m: float):
        self.grid = grid
        self.covered = np.zeros((grid.ny, grid.nx), dtype=bool)
        self.count = 0
        reach = max(grid.nx, grid.ny)
        self._mask = disk_mask(radius_m / grid.cell_m, reach)
        self._r = self._mask.shape[0] // 2
        # the whole footprint's size, also when the mask is cropped to the grid
        self._total = disk_cells(radius_m / grid.cell_m) if self._r == reach else int(np.count_nonzero(self._mask))

    @property
    def fraction(self) -> float:
        """The surveillance coverage rate P of Eq. 2."""
        return self.count / self.covered.size

    def mark(self, x_m: float, y_m: float) -> int:
        """Mark the footprint at a point as searched; returns how many cells were new."""
        ix, iy = self.grid.cell_of(x_m, y_m)
        rows, cols, krows, kcols = self.grid.patch(ix, iy, self._r)
        view = self.covered[rows, cols]
        mask = self._mask[krows, kcols]
        new = int(np.count_nonzero(mask & ~view))
        if new:
            view |= mask
            self.count += new
        return new

    def unsearched_share(self, cells: list[tuple[int, int]]) -> np.ndarray:
        """For each cell, the share of its whole footprint that is inside the area and not yet
        searched: a footprint half off the map is worth half as much as a whole one."""
        out = np.empty(len(cells))
        total = self._total
        for k, (ix, iy) in enumerate(cells):
            rows, cols, krows, kcols = self.grid.patch(ix, iy, self._r)
            mask = self._mask[krows, kcols]
            out[k] = np.count_nonzero(mask & ~self.covered[rows, cols]) / total
        return out

    def nearest_unsearched(self, x_m: float, y_m: float) -> tuple[float, float] | None:
        """Centre of the unsearched cell nearest the point, or None when all is searched.

        Searches square windows that double in size, so the common case (an unsearched
        cell nearby) touches a small part of the map.
        """
        if self.count >= self.covered.size:
            return None
        ix, iy = self.grid.cell_of(x_m, y_m)
        half = 32
        while True:
            x0, x1 = max(ix - half, 0), min(ix + half + 1, self.grid.nx)
            y0, y1 = max(iy - half, 0), min(iy + half + 1, self.grid.ny)
            ys, xs = np.nonzero(~self.covered[y0:y1, x0:x1])
            if len(xs):
                d2 = (xs + x0 - ix) ** 2 + (ys + y0 - iy) ** 2
                k = int(np.argmin(d2))
                # A cell in the window's corner may be farther than one just outside it;
                # accept only hits within the inscribed circle, unless the window is the grid.
                whole = x0 == 0 and y0 == 0 and x1 == self.grid.nx and y1 == self.grid.ny
                if d2[k] <= half * half or whole:
                    return self.grid.centre_of(int(xs[k] + x0), int(ys[k] + y0))
            half *= 2

"""The belief map of disomp+: mass is conserved as it moves and bounces, footprints empty it,
and what the search reads off it (swept mass, pull) is what it says."""

import math

import numpy as np
import pytest

from disomp_mav.planners.belief import HEADINGS, BeliefMap


def _map(**kw):
    # 4 km x 3 km in 200 m cells, R_S 600 m, targets 20 m per step
    return BeliefMap(4000.0, 3000.0, 200.0, 600.0, 20.0, **kw)


def test_mass_is_conserved_while_it_moves_and_bounces():
    b = _map(turn_share=0.05)
    b.clear(2000.0, 1500.0)
    total = b.mass.sum()
    for _ in range(700):  # 14 km: every heading crosses the map and bounces several times
        b.step()
    assert b.mass.sum() == pytest.approx(total, rel=1e-9)
    assert b.mass == pytest.approx(b.by_heading.sum(axis=0))
    assert (b.by_heading >= 0).all()


def test_a_footprint_empties_its_cells_and_says_how_much():
    b = _map()
    before = b.mass.copy()
    removed = b.clear(2000.0, 1500.0)
    cells = np.argwhere(b.mass == 0.0)
    assert removed == pytest.approx(before.sum() - b.mass.sum())
    assert len(cells) == pytest.approx(math.pi * 3.0**2, rel=0.25)  # R_S / cell = 3 cells
    cx, cy = (cells[:, 1] + 0.5) * 200.0, (cells[:, 0] + 0.5) * 200.0
    assert np.hypot(cx - 2000.0, cy - 1500.0).max() <= 600.0
    assert b.clear(2000.0, 1500.0) == 0.0
    assert b.footprint_mass(2000.0, 1500.0) == 0.0 and b.footprint_mass(1000.0, 1500.0) > 0.0


def test_each_headings_mass_moves_along_it_at_the_targets_speed():
    b = _map(turn_share=0.0)
    b.by_heading[:] = 0.0
    b.by_heading[0, 5, 5] = 1.0  # heading 0: east
    b.by_heading[2, 5, 5] = 1.0  # heading 2: north
    b.mass = b.by_heading.sum(axis=0)
    for _ in range(30):  # 600 m: three cells
        b.step()
    assert b.by_heading[0, 5, 8] == 1.0 and b.by_heading[2, 8, 5] == 1.0
    assert b.mass.sum() == pytest.approx(2.0)


def test_mass_at_the_east_edge_comes_back_west():
    b = _map(turn_share=0.0)
    b.by_heading[:] = 0.0
    b.by_heading[0, 5, b.nx - 1] = 1.0
    b.mass = b.by_heading.sum(axis=0)
    for _ in range(10):
        b.step()
    assert b.by_heading[0].sum() == 0.0 and b.by_heading[HEADINGS // 2].sum() == pytest.approx(1.0)


def test_swept_pairs_count_each_cell_once():
    b = _map()
    b.by_heading *= np.random.default_rng(1).random(b.by_heading.shape)
    b.mass = b.by_heading.sum(axis=0)
    x1, y1 = np.array([1000.0, 2500.0]), np.array([1000.0, 2000.0])
    x2, y2 = x1[:, None] + np.array([[200.0, 0.0]]), y1[:, None] + np.array([[0.0, 200.0]])
    got = b.swept_pairs(x1, y1, x2, y2)
    for i in range(2):
        for j in range(2):
            c = _map()
            c.by_heading[:], c.mass[:] = b.by_heading, b.mass
            want = c.clear(x1[i], y1[i]) + c.clear(x2[i, j], y2[i, j])
            assert got[i, j] == pytest.approx(want)


def test_pull_is_the_mass_weighted_by_distance():
    b = _map()
    b.clear(1000.0, 1000.0)
    b.refresh_pull(1000.0, (500.0, 500.0), [(3500.0, 2500.0)], others_weight=0.25)
    ys, xs = np.mgrid[0 : b.ny, 0 : b.nx]
    cx, cy = (xs + 0.5) * 200.0, (ys + 0.5) * 200.0
    share = np.where(np.hypot(cx - 500.0, cy - 500.0) <= np.hypot(cx - 3500.0, cy - 2500.0), 1.0, 0.25)
    px, py = 1900.0, 1300.0  # the centre of cell (9, 6)
    want = (b.mass * share * np.exp(-np.hypot(cx - px, cy - py) / 1000.0)).sum()
    assert b.pull(px, py) == pytest.approx(want, rel=1e-6)


def test_swept_pairs_count_each_cell_once_near_the_edges_and_beyond():
    b = _map()
    b.by_heading *= np.random.default_rng(2).random(b.by_heading.shape)
    b.mass = b.by_heading.sum(axis=0)
    rng = np.random.default_rng(3)
    x1, y1 = rng.uniform(-700.0, 4700.0, 9), rng.uniform(-700.0, 3700.0, 9)   # some footprints off the map
    h = rng.uniform(0.0, 2.0 * math.pi, (9, 7))
    x2, y2 = x1[:, None] + 200.0 * np.cos(h), y1[:, None] + 200.0 * np.sin(h)
    got = b.swept_pairs(x1, y1, x2, y2)
    for i in range(9):
        for j in range(7):
            c = _map()
            c.by_heading[:], c.mass[:] = b.by_heading, b.mass
            assert got[i, j] == pytest.approx(c.clear(x1[i], y1[i]) + c.clear(x2[i, j], y2[i, j]), abs=1e-12)
    assert b.swept_pairs(x1, y1, x2, y2) == pytest.approx(got)   # the scratch marks are left clean


def test_footprints_cleared_at_once_are_the_footprints_cleared_one_by_one():
    a, b = _map(), _map()
    xs, ys = np.array([500.0, 700.0, 3900.0, -100.0]), np.array([500.0, 600.0, 2900.0, 100.0])
    removed = a.clear(xs, ys)
    assert removed == pytest.approx(sum(b.clear(x, y) for x, y in zip(xs, ys)))
    assert (a.mass == b.mass).all() and (a.by_heading == b.by_heading).all()


def test_pull_splits_the_map_with_every_neighbour():
    b = _map()
    others = [(3500.0, 2500.0), (3500.0, 500.0)]
    b.refresh_pull(1000.0, (500.0, 1500.0), others, others_weight=0.25)
    ys, xs = np.mgrid[0 : b.ny, 0 : b.nx]
    cx, cy = (xs + 0.5) * 200.0, (ys + 0.5) * 200.0
    d_me = np.hypot(cx - 500.0, cy - 1500.0)
    share = np.where(np.all([d_me <= np.hypot(cx - ox, cy - oy) for ox, oy in others], axis=0), 1.0, 0.25)
    px, py = 2500.0, 1500.0
    want = (b.mass * share * np.exp(-np.hypot(cx - px, cy - py) / 1000.0)).sum()
    assert b.pull(px, py) == pytest.approx(want, rel=1e-6)

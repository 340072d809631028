"""The fleet split's prefilter (rptrack.tracking.fleet.may_hold_two): cheap, and never wrong.

split_merged asks parts_inside (array work) for every cluster of a frame; the prefilter spares it for the
clusters that cannot hold two predicted robot centres, so it must say "may" wherever parts_inside finds two.
"""

from __future__ import annotations

import numpy as np

from rptrack.tracking.fleet import SPLIT_MARGIN, may_hold_two, parts_inside
from rptrack.types import Cluster


def test_the_split_prefilter_never_hides_two_centres_inside_a_box():
    """fleet.may_hold_two spares parts_inside only where parts_inside finds fewer than two centres: random boxes
    and predicted centres, many of them on the inflated box's edges and corners."""
    rng = np.random.default_rng(2)
    spared = 0
    for _ in range(3000):
        dims = rng.uniform(0.05, 1.5, 3)
        yaw = float(rng.uniform(-np.pi, np.pi))
        c = Cluster(center=rng.uniform(-3, 3, 3), dims=dims, yaw=yaw, n_points=50)
        # Centres in the box's own frame, a third of them exactly on the inflated box's corners.
        local = rng.uniform(-1.5, 1.5, (3, 2)) * (0.5 * dims[:2] + SPLIT_MARGIN)
        local[::3] = np.sign(local[::3]) * (0.5 * dims[:2] + SPLIT_MARGIN)
        cy, sy = np.cos(yaw), np.sin(yaw)
        world = c.center[:2] + local @ np.array([[cy, sy], [-sy, cy]])
        centers = np.column_stack([world, np.zeros(3)])
        hold = may_hold_two(c, [(float(x), float(y)) for x, y, _ in centers])
        if len(parts_inside(c, centers)) >= 2:
            assert hold
        spared += not hold
    assert spared > 200  # and it does spare those far from the box

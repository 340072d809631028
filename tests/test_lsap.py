"""The native linear sum assignment against SciPy's: the same pairs (same algorithm, same tie-breaking)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment as scipy_lsap

from rptrack import _core


@pytest.mark.parametrize("seed", range(40))
def test_the_same_pairs_as_scipy(seed):
    rng = np.random.default_rng(seed)
    nr, nc = rng.integers(1, 9, 2)
    cost = rng.uniform(0, 10, (nr, nc))
    if seed % 3 == 0:
        cost = np.floor(cost / 3)  # ties everywhere
    if seed % 4 == 1:
        cost[rng.uniform(size=cost.shape) < 0.3] = np.inf  # forbidden pairs (the gates)
    try:
        want = scipy_lsap(cost)
    except ValueError:
        with pytest.raises(ValueError, match="infeasible"):
            _core.linear_sum_assignment(cost)
        return
    got = _core.linear_sum_assignment(cost)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def test_empty_and_bad_matrices():
    for shape in ((0, 3), (3, 0), (0, 0)):
        r, c = _core.linear_sum_assignment(np.zeros(shape))
        assert len(r) == len(c) == 0
    with pytest.raises(ValueError, match="invalid numeric entries"):
        _core.linear_sum_assignment(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="infeasible"):
        _core.linear_sum_assignment(np.array([[np.inf, np.inf], [1.0, 2.0]]))

"""The plain-Python median against NumPy's."""

import math
from collections import deque

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rptrack.median import median


@given(st.lists(st.floats(allow_nan=False, width=64), min_size=1, max_size=25))
def test_equals_numpy_bit_for_bit(values):
    assert median(values) == float(np.median(values)) or (math.isnan(median(values))
                                                          and math.isnan(float(np.median(values))))


@given(st.lists(st.integers(0, 10**6), min_size=1, max_size=25))
def test_point_counts(values):
    assert median(deque(values)) == float(np.median(values))


def test_by_hand():
    assert median([3.0]) == 3.0
    assert median([5, 1, 3]) == 3.0
    assert median(deque([4.0, 1.0, 2.0, 3.0])) == 2.5
    assert math.isnan(median([1.0, math.nan, 2.0]))
    with pytest.raises(ValueError):
        median([])

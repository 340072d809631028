"""Figures of merit comparing two boxes, or a box and a robot model (paper 3.5, Equations 2-5).

All functions take box dimensions in any order: the equations are defined on the dimensions sorted by
size (A1 largest), so a box's axis order (along yaw, across, vertical) must not change its error.

Every function broadcasts over leading axes: ``dims`` may be ``(3,)`` or ``(..., 3)`` (and centres the
same), so a whole cluster-by-track error matrix is one call. Scalar inputs give a numpy float.

Weights. The paper sums ``E = E_a + E_v + E_d`` with ``E_v`` already divided by three (Equation 3). The
reference implementation that produced the paper's results instead computes the undivided volume error
``|V_A/V_B - 1|`` and averages with weights 3:1(:3), i.e. ``(3 E_a + |V_A/V_B - 1|) / 4`` and
``(3 E_a + |V_A/V_B - 1| + 3 E_d) / 7``. These have the paper's relative weights (``E_a : E_v/3 : E_d``
= 3 : 1 : 3) but a different scale, and the maxima of the configuration (0.5) were tuned on that scale,
so :func:`static_error` and :func:`continuous_error` follow the reference (DESIGN.md section 4).
"""

from __future__ import annotations

import math

import numpy as np

from rptrack import _core

__all__ = [
    "aspect_error",
    "continuous_error",
    "continuous_error_matrix",
    "distance_error",
    "sorted_dims",
    "static_error",
    "static_error_matrix",
    "volume_error",
]

DEFAULT_MIN_DIM = 0.05


def _one_box(dims, min_dim) -> tuple[float, float, float] | None:
    """One box's dims clamped and sorted descending as Python floats, where ``dims`` is one finite box (three
    numbers): the tracker compares boxes one at a time dozens of times a frame, and NumPy's call overhead on
    three numbers was most of a comparison's time. The arithmetic below does the same IEEE operations in the
    same order as the array path, so both give the same bits (tests/test_errors.py compares them). None where
    the array path is needed (arrays of boxes, non-finite values)."""
    box = _one_point(dims)
    if box is None or not (math.isfinite(min_dim) and min_dim > 0):
        return None
    a, b, c = box
    a, b, c = (a if a > min_dim else float(min_dim)), (b if b > min_dim else float(min_dim)), \
        (c if c > min_dim else float(min_dim))
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
        if a < b:
            a, b = b, a
    return a, b, c


def _one_point(p) -> tuple[float, float, float] | None:
    """One finite point or box (three numbers) as Python floats, or None (see :func:`_one_box`)."""
    if isinstance(p, np.ndarray):
        if p.shape != (3,) or p.dtype.kind not in "fiu":
            return None
        p = p.tolist()
    elif not (isinstance(p, (tuple, list)) and len(p) == 3):
        return None
    try:
        x, y, z = float(p[0]), float(p[1]), float(p[2])  # as the array path's float64 would hold them
    except (TypeError, ValueError):
        return None
    return (x, y, z) if math.isfinite(x) and math.isfinite(y) and math.isfinite(z) else None


def _aspect_one(sa: tuple[float, float, float], sb: tuple[float, float, float]) -> float:
    d1, d2 = sa[1] / sa[0] - sb[1] / sb[0], sa[2] / sa[0] - sb[2] / sb[0]
    return math.sqrt(d1 * d1 + d2 * d2)


def _volume_one(sa: tuple[float, float, float], sb: tuple[float, float, float]) -> float:
    return abs((sa[0] * sa[1]) * sa[2] / ((sb[0] * sb[1]) * sb[2]) - 1.0)


def _static_one(sa: tuple[float, float, float], sb: tuple[float, float, float]) -> float:
    """:func:`static_error` of two boxes from :func:`_one_box`."""
    return (3.0 * _aspect_one(sa, sb) + _volume_one(sa, sb)) / 4.0


def sorted_dims(dims, min_dim: float = DEFAULT_MIN_DIM) -> np.ndarray:
    """Box dimensions clamped to at least ``min_dim`` and sorted descending along the last axis.

    Clamping matters because a flat cluster (a wall seen edge-on, a drone seen from the side) can have a
    zero extent, which would make the ratios of Equation 2 and the volume of Equation 3 degenerate
    (division by zero, or every flat box having the same zero volume). ``min_dim`` must be positive.
    """
    if not (np.isfinite(min_dim) and min_dim > 0):
        raise ValueError(f"min_dim must be a positive number, got {min_dim!r}")
    d = np.asarray(dims, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise ValueError(f"box dimensions must have a last axis of length 3, got shape {d.shape}")
    return np.sort(np.maximum(d, min_dim), axis=-1)[..., ::-1]


def aspect_error(a, b, min_dim: float = DEFAULT_MIN_DIM):
    """Equation 2: distance between the two boxes' shapes, ignoring their size.

    Each box is reduced to its two ratios ``(X2/X1, X3/X1)`` (each in ``(0, 1]``) and the error is the
    Euclidean distance of these ratio pairs. So it is zero for boxes of the same shape at any scale, is
    symmetric in ``a`` and ``b`` (each box is normalised by its own largest side), and is below sqrt(2).
    """
    return _aspect(sorted_dims(a, min_dim), sorted_dims(b, min_dim))


def _aspect(sa: np.ndarray, sb: np.ndarray):
    """:func:`aspect_error` of dims already sorted (:func:`sorted_dims`): the combined errors sort each box once."""
    ra = sa[..., 1:] / sa[..., :1]
    rb = sb[..., 1:] / sb[..., :1]
    return np.sqrt(np.sum((ra - rb) ** 2, axis=-1))


def _volume_ratio_error(a, b, min_dim: float = DEFAULT_MIN_DIM):
    """``|V_A / V_B - 1|``: the reference code's volume error, before the paper's division by three.

    Not symmetric on purpose: a box larger than the reference (``V_A > V_B``) is penalised without bound,
    a smaller one by at most 1 (paper: "more emphasized when the first cluster is larger").
    """
    return _volume_ratio(sorted_dims(a, min_dim), sorted_dims(b, min_dim))


def _volume_ratio(sa: np.ndarray, sb: np.ndarray):
    return np.abs(np.prod(sa, axis=-1) / np.prod(sb, axis=-1) - 1.0)


def volume_error(a, b, min_dim: float = DEFAULT_MIN_DIM):
    """Equation 3: ``(1/3) |A1 A2 A3 / (B1 B2 B3) - 1|`` on clamped dimensions.

    The division by three is the paper's way of reducing this error's influence, since small changes of
    the sides already change the volume a lot. Not symmetric in ``a`` and ``b``.
    """
    return _volume_ratio_error(a, b, min_dim) / 3.0


def distance_error(pa, pb):
    """Equation 4: Euclidean distance between the two box centres (m); symmetric."""
    pa = np.asarray(pa, dtype=np.float64)
    pb = np.asarray(pb, dtype=np.float64)
    return np.sqrt(np.sum((pa - pb) ** 2, axis=-1))


def static_error(cluster_dims, model_dims, min_dim: float = DEFAULT_MIN_DIM):
    """Equation 5's ``E_s`` (cluster against a robot model, which has no position), reference weights.

    ``(3 E_a + |V_c/V_m - 1|) / 4``, which equals ``3/4 (E_a + E_v)`` with the paper's ``E_v``. The cluster
    is the first argument, so clusters larger than the model are the ones penalised most.
    """
    fa, fb = _one_box(cluster_dims, min_dim), _one_box(model_dims, min_dim)
    if fa is not None and fb is not None:
        return np.float64(_static_one(fa, fb))
    sa, sb = sorted_dims(cluster_dims, min_dim), sorted_dims(model_dims, min_dim)
    return (3.0 * _aspect(sa, sb) + _volume_ratio(sa, sb)) / 4.0


def continuous_error(dims_a, center_a, dims_b, center_b, min_dim: float = DEFAULT_MIN_DIM):
    """Equation 5's ``E`` (a new cluster ``a`` against a continuous cluster ``b``), reference weights.

    ``(3 E_a + |V_a/V_b - 1| + 3 E_d) / 7``, which equals ``3/7 (E_a + E_v + E_d)`` with the paper's
    ``E_v``. Not symmetric, because the volume error is not.
    """
    fa, fb = _one_box(dims_a, min_dim), _one_box(dims_b, min_dim)
    if fa is not None and fb is not None:
        pa, pb = _one_point(center_a), _one_point(center_b)
        if pa is not None and pb is not None:
            dx, dy, dz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
            distance = math.sqrt(dx * dx + dy * dy + dz * dz)
            return np.float64((3.0 * _aspect_one(fa, fb) + _volume_one(fa, fb) + 3.0 * distance) / 7.0)
    sa, sb = sorted_dims(dims_a, min_dim), sorted_dims(dims_b, min_dim)
    return (3.0 * _aspect(sa, sb) + _volume_ratio(sa, sb) + 3.0 * distance_error(center_a, center_b)) / 7.0


def _rows(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 3))


def continuous_error_matrix(dims_a, centers_a, dims_b, centers_b, min_dim: float = DEFAULT_MIN_DIM) -> np.ndarray:
    """(N, M) :func:`continuous_error` of each box ``a`` ((N, 3) dims and centres) against each box ``b``
    ((M, 3)): the same values as broadcasting it over the pairs, in one native call (``_core.box_errors``; the
    tracker's per-frame cluster-by-track matrices were a dozen NumPy operations each). Non-finite boxes take
    the NumPy path."""
    da, ca, db, cb = _rows(dims_a), _rows(centers_a), _rows(dims_b), _rows(centers_b)
    try:
        return _core.box_errors(da, db, float(min_dim), ca, cb)
    except ValueError:
        return continuous_error(da[:, None, :], ca[:, None, :], db[None], cb[None], min_dim)


def static_error_matrix(dims_a, dims_b, min_dim: float = DEFAULT_MIN_DIM) -> np.ndarray:
    """(N, M) :func:`static_error` of each box ``a`` ((N, 3) dims) against each box or model ``b`` ((M, 3)),
    as :func:`continuous_error_matrix` computes it."""
    da, db = _rows(dims_a), _rows(dims_b)
    try:
        return _core.box_errors(da, db, float(min_dim))
    except ValueError:
        return static_error(da[:, None, :], db[None], min_dim)

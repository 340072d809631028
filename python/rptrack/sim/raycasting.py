"""Ray casting with occlusion against a list of shapes: the nearest hit per ray, in the native core where every
shape has a native form (:meth:`rptrack.sim.shapes.Shape.raycast_rows`), in NumPy otherwise (the same
formulas, float64)."""

from __future__ import annotations

import os

import numpy as np

from rptrack.sim.shapes import _as_rays

# The native caster, found on first use: None until then, False when the extension lacks it or the
# environment sets RPTRACK_NATIVE_RAYCAST=0 (then every cast runs in NumPy).
_NATIVE = None


def _native_raycast():
    global _NATIVE
    if _NATIVE is None:
        _NATIVE = False
        if os.environ.get("RPTRACK_NATIVE_RAYCAST", "1") != "0":
            try:
                from rptrack import _core

                _NATIVE = getattr(_core, "raycast_nearest", False)
            except ImportError:
                pass
    return _NATIVE


def encode_shapes(shapes) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``shapes`` as the native caster's ``(params (K,8) float64, kinds (K,) int32, ids (K,) int32)``, the
    parts of a compound sharing its index as id; None when some shape has no native form."""
    params, kinds, ids = [], [], []
    for i, shape in enumerate(shapes):
        rows = shape.raycast_rows()
        if rows is None:
            return None
        for kind, row in rows:
            kinds.append(kind)
            params.append(row)
            ids.append(i)
    return (np.asarray(params, dtype=np.float64).reshape(-1, 8), np.asarray(kinds, dtype=np.int32),
            np.asarray(ids, dtype=np.int32))


def nearest_hits(shapes, origins, dirs, backend: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Ray casting with occlusion: for each ray the nearest hit over ``shapes`` and which shape it was.

    Returns ``(dist, ids)``: ``dist`` (N,) with ``inf`` for no hit, ``ids`` (N,) int32 indices into
    ``shapes`` with -1 for no hit. ``backend`` "auto" casts in the native core when every shape has a
    native form (:meth:`Shape.raycast_rows`) and in NumPy otherwise; "numpy" always uses NumPy, "rust"
    raises when the native path cannot be taken. Both give the same distances (float64, same formulas).
    """
    if backend not in ("auto", "numpy", "rust"):
        raise ValueError(f"backend must be 'auto', 'numpy' or 'rust', got {backend!r}")
    shapes = list(shapes)
    o, d = _as_rays(origins, dirs)
    if backend != "numpy":
        hits = native_nearest_hits(shapes, o, d)
        if hits is not None:
            return hits
        if backend == "rust":
            raise ValueError("the native ray caster cannot take these shapes or rays (or is not built)")
    return _nearest_hits_numpy(shapes, o, d)


def native_nearest_hits(shapes, origins, dirs) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`nearest_hits` in the native core, or None when it cannot be used (a shape without native
    form, rays of another layout, or an extension built without the caster): then cast in NumPy."""
    native = _native_raycast()
    if not native:
        return None
    o, d = _as_rays(origins, dirs)
    if d.ndim != 2 or not (o.ndim == 1 or o.shape in (d.shape, (1, 3))):
        return None
    encoded = encode_shapes(shapes)
    if encoded is None:
        return None
    return native(np.ascontiguousarray(o.reshape(-1, 3)), np.ascontiguousarray(d), *encoded)


def _nearest_hits_numpy(shapes, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = d.shape[0]
    dist = np.full(n, np.inf)
    ids = np.full(n, -1, dtype=np.int32)
    for i, shape in enumerate(shapes):
        t = shape.intersect(o, d)
        closer = t < dist
        dist = np.where(closer, t, dist)
        ids[closer] = i
    return dist, ids

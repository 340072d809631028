"""Kernel benchmark: every `rptrack._core` kernel against a NumPy/SciPy implementation of the same step.

Clouds are synthetic rooms sampled like a depth sensor sees them (floor, four walls, furniture boxes, a
robot-sized box and a person-sized cylinder, 1 cm Gaussian noise, points in scan order), not uniform noise in a
cube. Both sides run in the same process, single-threaded (OMP/OpenBLAS pinned to one thread; the kernels
are single-threaded; cKDTree queries use workers=1). Times are medians over ``--repeat`` runs.

    python benches/bench_kernels.py [--sizes 25000 100000 400000] [--repeat 3]
    python benches/bench_kernels.py --sizes 2000 --repeat 1          # smoke test

Steps and baselines:

* voxel_downsample (5 cm)         vs np.floor + np.unique(axis=0, return_inverse) + bincount centroids
* PointGrid build + nearest_within (20 cm, every point of a second frame), twice: against the first frame
  voxelised at 20 cm (what background matching searches: about one point per cell) and against the raw
  first frame (dense: the grid then scans every point within the radius, a tree prunes)
                                  vs cKDTree build + query(k=1, distance_upper_bound)
* PointGrid build + within (10 cm, 5000 queries)
                                  vs cKDTree build + query_ball_point
* BackgroundModel.process (second frame after initialising on the first; corr_dist 20 cm)
                                  vs Algorithm 1 on cKDTrees: the model's tree rebuilt per frame, all points
                                    queried at once, the unmatched ones handled greedily in input order
                                    (a point becomes new unless an earlier new point is within corr_dist),
                                    then a tree of the new points for the later points that match them
* BackgroundModel.process over an 8-frame recording (robot and person moving; both matchings, per-frame
  median with the model's buffers warm)
                                  vs the same cKDTree version chained over the frames
* grow_clusters (20 cm, on the cloud without the floor; foreground: robot + person + 100 stray points)
                                  vs breadth-first region growing on a cKDTree, one query_ball_point per
                                    frontier (level-synchronous, share checked per level)
* cluster_boxes (PCA, ~1 m cells as clusters)
                                  vs per-cluster NumPy PCA boxes (argsort grouping, 2x2 covariance)
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from rptrack import _core  # noqa: E402

F32 = np.float32
VOXEL = 0.05
CORR_DIST = 0.2
WITHIN_RADIUS = 0.1
N_WITHIN_QUERIES = 5000
GROW_RADIUS = 0.2
MIN_FG_SHARE = 0.5
BOX_CELL = 1.0

# ----------------------------------------------------------------------------------------------------------
# Scenes
# ----------------------------------------------------------------------------------------------------------

ROOM = (6.0, 5.0, 2.5)
SENSOR = np.array([0.2, 0.2, 2.3])


def _rect(rng, n, origin, u, v):
    """n points uniformly on the parallelogram origin + s*u + t*v."""
    s, t = rng.random((2, n))
    return np.asarray(origin) + s[:, None] * np.asarray(u) + t[:, None] * np.asarray(v)


def _box_faces(cx, cy, z0, lx, ly, lz, yaw):
    """The five visible faces (no bottom) of a yaw-rotated box as (origin, u, v)."""
    c, s = math.cos(yaw), math.sin(yaw)
    ex = np.array([c * lx, s * lx, 0.0])
    ey = np.array([-s * ly, c * ly, 0.0])
    ez = np.array([0.0, 0.0, lz])
    o = np.array([cx, cy, z0]) - ex / 2 - ey / 2
    return [(o + ez, ex, ey), (o, ex, ez), (o + ey, ex, ez), (o, ey, ez), (o + ex, ey, ez)]


def _cylinder(rng, n, cx, cy, r, h):
    a = rng.uniform(0, 2 * math.pi, n)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), rng.uniform(0, h, n)])


def room_frame(n: int, seed: int, robot=(2.5, 1.8, 0.4), person=(4.2, 3.0)):
    """One frame of about n points: (points float32 (n,3) in scan order, object id per point: 0 static,
    1 robot, 2 person)."""
    rng = np.random.default_rng(seed)
    w, d, h = ROOM
    surfaces = [  # (origin, u, v, object)
        ((0, 0, 0), (w, 0, 0), (0, d, 0), 0),  # floor
        ((0, 0, 0), (w, 0, 0), (0, 0, h), 0),  # walls
        ((0, d, 0), (w, 0, 0), (0, 0, h), 0),
        ((0, 0, 0), (0, d, 0), (0, 0, h), 0),
        ((w, 0, 0), (0, d, 0), (0, 0, h), 0),
    ]
    for cx, cy, z0, lx, ly, lz, yaw in [
        (1.0, 4.3, 0.0, 1.6, 0.8, 0.75, 0.0),  # table (as a block)
        (5.6, 1.0, 0.0, 0.6, 1.2, 1.9, 0.0),  # cabinet
        (3.5, 4.6, 0.0, 2.0, 0.5, 0.9, 0.0),  # sideboard
        (1.2, 1.5, 0.0, 0.5, 0.5, 0.45, 0.7),  # chair-sized crate
    ]:
        surfaces += [(o, u, v, 0) for o, u, v in _box_faces(cx, cy, z0, lx, ly, lz, yaw)]
    surfaces += [(o, u, v, 1) for o, u, v in _box_faces(robot[0], robot[1], 0.0, 0.36, 0.36, 0.35, robot[2])]
    areas = np.array([np.linalg.norm(np.cross(u, v)) for _, u, v, _ in surfaces])
    person_area = 2 * math.pi * 0.2 * 1.7
    total = areas.sum() + person_area
    counts = rng.multinomial(n, np.append(areas, person_area) / total)
    parts, ids = [], []
    for (o, u, v, obj), k in zip(surfaces, counts[:-1], strict=True):
        parts.append(_rect(rng, k, o, u, v))
        ids.append(np.full(k, obj, np.int8))
    parts.append(_cylinder(rng, counts[-1], person[0], person[1], 0.2, 1.7))
    ids.append(np.full(counts[-1], 2, np.int8))
    pts = np.concatenate(parts) + rng.normal(0.0, 0.01, (n, 3))
    ids = np.concatenate(ids)
    # Scan order: rows of elevation from the sensor, azimuth within a row (as a ToF image or a LiDAR ring).
    rel = pts - SENSOR
    az = np.arctan2(rel[:, 1], rel[:, 0])
    el = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    rows = np.floor(el / (np.ptp(el) / max(1.0, math.sqrt(n)) + 1e-12))
    order = np.lexsort((az, rows))
    return np.ascontiguousarray(pts[order], dtype=F32), ids[order]


# ----------------------------------------------------------------------------------------------------------
# Baselines (NumPy / SciPy)
# ----------------------------------------------------------------------------------------------------------


def np_voxel(points, leaf):
    keys = np.floor(points * (F32(1.0) / F32(leaf))).astype(np.int64)  # the kernel's voxel index, exactly
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    k = len(counts)
    sums = np.stack([np.bincount(inverse, weights=points[:, j], minlength=k) for j in range(3)], 1)
    return (sums / counts[:, None]).astype(F32)


def kd_nearest(points, queries, radius):
    tree = cKDTree(points)
    d, j = tree.query(queries, k=1, distance_upper_bound=radius, workers=1)
    j[~np.isfinite(d)] = -1
    return j, d


def kd_within(points, queries, radius):
    tree = cKDTree(points)
    return tree.query_ball_point(queries, radius, workers=1)


def kd_background(bg_pts, bg_prob, cloud, dt, corr=CORR_DIST, thr=0.5, fin=0.2, fout=0.1):
    """Algorithm 1 with cKDTrees, vectorised where the semantics allow (see the module docstring)."""
    fg = np.ones(len(cloud), bool)
    used = np.zeros(len(bg_pts), bool)
    d, j = cKDTree(bg_pts).query(cloud, distance_upper_bound=corr, workers=1)
    matched = d < corr
    fg[matched] = bg_prob[j[matched]] <= thr
    used[j[matched]] = True
    rest = np.flatnonzero(~matched)
    new_prob = np.zeros(0)
    new_pts = np.zeros((0, 3), F32)
    if len(rest):
        sub = cloud[rest]
        # Greedy, in input order: a point is new unless an earlier new point lies within corr_dist.
        neigh = cKDTree(sub).query_ball_point(sub, corr * (1 - 1e-7), workers=1)
        covered = np.zeros(len(sub), bool)
        is_new = np.zeros(len(sub), bool)
        for i in range(len(sub)):
            if not covered[i]:
                is_new[i] = True
                covered[neigh[i]] = True
        new_pts = sub[is_new]
        new_prob = np.full(len(new_pts), min(fin * dt, 1.0))
        later = ~is_new
        new_used = np.zeros(len(new_pts), bool)
        if later.any():
            _, k = cKDTree(new_pts).query(sub[later], workers=1)
            new_used[k] = True
            fg[rest[later]] = new_prob[k] <= thr
        new_prob = np.where(new_used, np.minimum(new_prob + fin * dt, 1.0), np.maximum(new_prob - fout * dt, 0.0))
    prob = np.where(used, np.minimum(bg_prob + fin * dt, 1.0), np.maximum(bg_prob - fout * dt, 0.0))
    pts = np.concatenate([bg_pts, new_pts])
    prob = np.concatenate([prob, new_prob])
    keep = prob > 0
    return fg, pts[keep], prob[keep]


def kd_grow(points, is_fg, radius=GROW_RADIUS, min_fg_share=MIN_FG_SHARE):
    tree = cKDTree(points)
    labels = np.full(len(points), -1, np.int32)
    valid = []
    for seed in np.flatnonzero(is_fg):
        if labels[seed] >= 0:
            continue
        k = len(valid)
        labels[seed] = k
        frontier = np.array([seed])
        n_fg, n_total, ok = 1, 1, True
        while len(frontier):
            hits = tree.query_ball_point(points[frontier], radius, workers=1)
            cand = np.unique(np.concatenate([np.asarray(h, np.int64) for h in hits]))
            cand = cand[labels[cand] < 0]
            labels[cand] = k
            n_total += len(cand)
            n_fg += int(np.count_nonzero(is_fg[cand]))
            if n_fg < min_fg_share * n_total:
                ok = False
                break
            frontier = cand
        valid.append(ok)
    return labels, np.array(valid, bool)


def np_boxes(points, labels, n_clusters):
    """Per-cluster PCA yaw boxes: (centers, dims, yaw) with NaN for empty clusters."""
    centers = np.full((n_clusters, 3), np.nan)
    dims = np.full((n_clusters, 3), np.nan)
    yaws = np.full(n_clusters, np.nan)
    ok = (labels >= 0) & (labels < n_clusters)
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(labels[idx], kind="stable")]
    lab = labels[order]
    cuts = np.flatnonzero(np.diff(lab)) + 1
    p64 = points.astype(np.float64)
    for group in np.split(order, cuts):
        if len(group) == 0:
            continue
        k = labels[group[0]]
        p = p64[group]
        m = p.mean(axis=0)
        q = p[:, :2] - m[:2]
        sxx, syy, sxy = (q[:, 0] ** 2).sum(), (q[:, 1] ** 2).sum(), (q[:, 0] * q[:, 1]).sum()
        yaw = 0.5 * math.atan2(2 * sxy, sxx - syy)
        c, s = math.cos(yaw), math.sin(yaw)
        u = c * p[:, 0] + s * p[:, 1]
        v = -s * p[:, 0] + c * p[:, 1]
        cu, cv = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2
        centers[k] = (c * cu - s * cv, s * cu + c * cv, (p[:, 2].min() + p[:, 2].max()) / 2)
        dims[k] = (np.ptp(u), np.ptp(v), np.ptp(p[:, 2]))
        yaws[k] = yaw
    return centers, dims, yaws


# ----------------------------------------------------------------------------------------------------------
# Harness
# ----------------------------------------------------------------------------------------------------------


@dataclass
class Row:
    kernel: str
    n: int
    ours_ms: float
    base_ms: float
    check: str

    @property
    def ratio(self) -> float:
        return self.base_ms / self.ours_ms if self.ours_ms > 0 else float("inf")


def timed(f: Callable, repeat: int, setup: Callable | None = None):
    """Median wall time of f(setup()) in ms over `repeat` runs, and the last result."""
    times = []
    out = None
    for _ in range(repeat):
        arg = setup() if setup is not None else None
        t0 = time.perf_counter()
        out = f(arg) if setup is not None else f()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def bench_size(n: int, repeat: int, seed: int = 0) -> list[Row]:
    f1, ids1 = room_frame(n, seed)
    f2, ids2 = room_frame(n, seed + 1, robot=(2.6, 1.85, 0.45), person=(4.1, 3.05))
    rows = []

    # Voxel downsampling.
    t_ours, ours = timed(lambda: _core.voxel_downsample(f1, VOXEL), repeat)
    t_base, base = timed(lambda: np_voxel(f1, VOXEL), repeat)
    rows.append(Row("voxel_downsample", n, t_ours, t_base, f"voxels {len(ours)} / {len(base)}"))

    # Nearest within corr_dist, every point of frame 2: against a voxelised model (the background model's
    # query) and against the raw first frame.
    model = _core.voxel_downsample(f1, CORR_DIST)
    for name, ref in (("nearest (voxel model)", model), ("nearest (raw cloud)", f1)):
        t_ours, (oi, _) = timed(lambda r=ref: _core.PointGrid(r, CORR_DIST).nearest_within(f2, CORR_DIST), repeat)
        t_base, (bi, _) = timed(lambda r=ref: kd_nearest(r, f2, CORR_DIST), repeat)
        rows.append(Row(name, n, t_ours, t_base, f"{len(ref)} points, same index {np.mean(oi == bi):.4f}"))

    # All within a radius, for a subset of queries.
    q = f2[np.random.default_rng(seed).choice(n, min(n, N_WITHIN_QUERIES), replace=False)]
    t_ours, (off, _) = timed(lambda: _core.PointGrid(f1, WITHIN_RADIUS).within(q, WITHIN_RADIUS), repeat)
    t_base, hits = timed(lambda: kd_within(f1, q, WITHIN_RADIUS), repeat)
    rows.append(Row("grid within", n, t_ours, t_base, f"pairs {off[-1]} / {sum(map(len, hits))}"))

    # Background update of a second frame (the model initialised from the first, untimed).
    def fresh_model():
        m = _core.BackgroundModel(corr_dist=CORR_DIST)
        m.process(f1, 0.0)
        return m

    t_ours, fg_ours = timed(lambda m: m.process(f2, 0.1), repeat, setup=fresh_model)
    init = fresh_model()
    bg_pts, bg_prob = init.points(), init.probabilities().astype(np.float64)
    t_base, (fg_base, _, _) = timed(lambda: kd_background(bg_pts, bg_prob, f2, 0.1), repeat)
    rows.append(Row("background process", n, t_ours, t_base, f"fg {fg_ours.mean():.3f} / {fg_base.mean():.3f}"))

    # The background model over a recording: 8 frames, 5 Hz, the robot and the person moving, per-frame
    # medians (frames 2 on) of both matchings against the cKDTree version chained over the same frames.
    # What the tracker's background stage runs every frame, with the model's buffers warm.
    seq = [room_frame(n, seed + 10 + k, robot=(1.5 + 0.1 * k, 1.8, 0.4), person=(4.2, 2.0 + 0.1 * k))[0]
           for k in range(8)]
    for matching in ("nearest", "reference"):
        m = _core.BackgroundModel(corr_dist=CORR_DIST, matching=matching)
        times, fgs = [], []
        for k, f in enumerate(seq):
            t0 = time.perf_counter()
            fgs.append(m.process(f, 0.2 * k))
            times.append((time.perf_counter() - t0) * 1e3)
        init = _core.BackgroundModel(corr_dist=CORR_DIST)
        init.process(seq[0], 0.0)
        pts, prob = init.points(), init.probabilities().astype(np.float64)
        base_times, base_fg = [], []
        for f in seq[1:]:
            t0 = time.perf_counter()
            fg, pts, prob = kd_background(pts, prob, f, 0.2)
            base_times.append((time.perf_counter() - t0) * 1e3)
            base_fg.append(fg)
        rows.append(Row(f"background seq ({matching[:3]})", n, statistics.median(times[1:]),
                        statistics.median(base_times),
                        f"fg {np.mean(np.concatenate(fgs[1:])):.3f} / {np.mean(np.concatenate(base_fg)):.3f}, "
                        f"{len(m)} model points"))

    # Region growing on the cloud without the floor: foreground = robot + person + 100 stray points.
    above = f2[:, 2] > 0.05
    ng, ng_ids = np.ascontiguousarray(f2[above]), ids2[above]
    is_fg = ng_ids > 0
    static = np.flatnonzero(ng_ids == 0)
    is_fg[np.random.default_rng(seed + 2).choice(static, min(100, len(static)), replace=False)] = True
    t_ours, (_, valid, _, _) = timed(lambda: _core.grow_clusters(ng, is_fg, GROW_RADIUS, MIN_FG_SHARE), repeat)
    t_base, (_, bvalid) = timed(lambda: kd_grow(ng, is_fg), repeat)
    rows.append(
        Row(
            "grow_clusters",
            len(ng),
            t_ours,
            t_base,
            f"valid {int(valid.sum())}/{len(valid)} / {int(bvalid.sum())}/{len(bvalid)}",
        )
    )

    # Boxes of many clusters (1 m cells of the cloud as clusters).
    cell = np.floor(f2[:, :2] / BOX_CELL).astype(np.int64)
    _, labels = np.unique(cell, axis=0, return_inverse=True)
    labels = labels.ravel().astype(np.int32)
    k = int(labels.max()) + 1
    t_ours, (oc, od, _, _, _) = timed(lambda: _core.cluster_boxes(f2, labels, k, "pca"), repeat)
    t_base, (bc, bd, _) = timed(lambda: np_boxes(f2, labels, k), repeat)
    err = np.nanmax(np.abs(np.sort(od[:, :2], 1) - np.sort(bd[:, :2], 1))) if k else 0.0
    rows.append(Row("cluster_boxes", n, t_ours, t_base, f"{k} boxes, max dims diff {err:.1e}"))
    return rows


def print_table(rows: list[Row], file=sys.stdout):
    head = f"{'kernel':<22} {'n':>8} {'ours ms':>10} {'baseline ms':>12} {'speed-up':>9}  check (ours / baseline)"
    print(head, file=file)
    print("-" * len(head), file=file)
    for r in rows:
        print(f"{r.kernel:<22} {r.n:>8} {r.ours_ms:>10.2f} {r.base_ms:>12.2f} {r.ratio:>8.1f}x  {r.check}", file=file)


def main(argv: list[str] | None = None) -> list[Row]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[25_000, 100_000, 400_000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs; single thread; median of {args.repeat}"
    )
    rows = []
    t0 = time.perf_counter()
    for n in args.sizes:
        rows += bench_size(n, args.repeat, args.seed)
    print_table(rows)
    print(f"total {time.perf_counter() - t0:.1f} s")
    return rows


if __name__ == "__main__":
    main()

"""Mesh benchmark: `rptrack._core.Mesh.closest` (an AABB tree in Rust) against a brute-force NumPy search
over every triangle, on robot-sized closed meshes.

The meshes are UV spheres squashed into a 0.36 x 0.354 x 0.354 m Turtlebot-like ellipsoid with a ripple
(so that triangles differ in size and slant), 10^4 and 10^5 triangles. The queries are what a model fit asks:
points near the surface (within about 3 cm, as a cluster's points lie after a first alignment) and, as a
harder case, points anywhere in a box twice the robot's size. Both sides run in the same process; the
brute force (vectorised over triangles, one query at a time) runs on a subset of the queries and its time
is given per query (one run) and scaled to the whole set. Distances of the two are compared on that subset.

    python benches/bench_mesh.py [--triangles 10000 100000] [--queries 10000] [--brute 300] [--repeat 3]
    python benches/bench_mesh.py --triangles 2000 --queries 500 --brute 50 --repeat 1   # smoke test
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from rptrack import _core  # noqa: E402

HALF = np.array([0.18, 0.177, 0.177])


def robot_mesh(n_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed rippled ellipsoid of about ``n_triangles`` triangles (rings x segments grid, fans at the poles)."""
    rings = max(3, int(round(np.sqrt(n_triangles / 4))))
    segs = max(3, int(round(n_triangles / (2 * rings))))
    th = np.pi * np.arange(1, rings) / rings
    ph = 2 * np.pi * np.arange(segs) / segs
    tt, pp = np.meshgrid(th, ph, indexing="ij")
    r = 1 + 0.08 * np.sin(5 * pp) * np.sin(3 * tt)
    ring = np.stack([r * np.sin(tt) * np.cos(pp), r * np.sin(tt) * np.sin(pp), r * np.cos(tt)], axis=-1)
    v = np.concatenate([[[0, 0, 1.0], [0, 0, -1.0]], ring.reshape(-1, 3)]) * HALF
    at = lambda i, j: 2 + (i - 1) * segs + j % segs  # noqa: E731
    tris = []
    for j in range(segs):
        tris += [[0, at(1, j), at(1, j + 1)], [1, at(rings - 1, j + 1), at(rings - 1, j)]]
        for i in range(1, rings - 1):
            tris += [[at(i, j), at(i + 1, j), at(i + 1, j + 1)], [at(i, j), at(i + 1, j + 1), at(i, j + 1)]]
    return v, np.array(tris, dtype=np.uint32)


def brute_distances(q: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Distance from each query to its nearest triangle, trying every triangle (NumPy over triangles)."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = b - a, c - a
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    det = g11 * g22 - g12 * g12
    segs = [(a, b - a), (b, c - b), (c, a - c)]
    out = np.empty(len(q))
    for k, p in enumerate(q):
        d = p - a
        r1, r2 = (d * e1).sum(1), (d * e2).sum(1)
        u, w = (r1 * g22 - r2 * g12) / det, (r2 * g11 - r1 * g12) / det
        inside = (u >= 0) & (w >= 0) & (u + w <= 1)
        foot = a + u[:, None] * e1 + w[:, None] * e2
        best = np.where(inside, np.linalg.norm(foot - p, axis=1), np.inf)
        for s0, seg in segs:
            t = np.clip(((p - s0) * seg).sum(1) / (seg * seg).sum(1), 0, 1)
            best = np.minimum(best, np.linalg.norm(s0 + t[:, None] * seg - p, axis=1))
        out[k] = best.min()
    return out


def median_time(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triangles", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--queries", type=int, default=10_000)
    ap.add_argument("--brute", type=int, default=300, help="queries the brute force is timed on")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} cores; "
          f"{args.queries} queries, brute force on {args.brute}, median of {args.repeat}")
    header = (f"{'triangles':>9} {'queries':>8} {'build ms':>8} {'tree ms':>8} {'2 thr ms':>8} "
              f"{'us/query':>8} {'brute us/q':>10} {'brute s (all)':>13} {'speed-up':>8} {'max |dd|':>9}")
    print(header)
    rows = []
    for n_tri in args.triangles:
        v, t = robot_mesh(n_tri)
        build = median_time(lambda v=v, t=t: _core.Mesh(v, t), args.repeat)
        mesh = _core.Mesh(v, t)
        assert mesh.closed
        near = v[rng.integers(0, len(v), args.queries)] * rng.uniform(0.85, 1.15, (args.queries, 1))
        near += rng.normal(0, 0.01, near.shape)
        anywhere = rng.uniform(-2 * HALF, 2 * HALF, (args.queries, 3))
        for label, q in (("near", near), ("box", anywhere)):
            _core.set_threads(1)
            tree = median_time(lambda q=q: mesh.closest(q), args.repeat)
            _core.set_threads(2)
            tree2 = median_time(lambda q=q: mesh.closest(q), args.repeat)
            _core.set_threads(1)
            sub = q[: args.brute]
            t0 = time.perf_counter()
            want = brute_distances(sub, v[t])
            brute = time.perf_counter() - t0
            err = float(np.abs(mesh.closest(sub)[2] - want).max())
            per_q = tree / len(q) * 1e6
            brute_q = brute / len(sub) * 1e6
            row = dict(triangles=len(t), queries=label, build_ms=build * 1e3, tree_ms=tree * 1e3,
                       tree2_ms=tree2 * 1e3, us_per_query=per_q, brute_us_per_query=brute_q,
                       brute_s_all=brute_q * len(q) * 1e-6, speedup=brute_q / per_q, max_err=err)
            rows.append(row)
            print(f"{len(t):>9} {label + ' ' + str(len(q)):>8} {build * 1e3:>8.1f} {tree * 1e3:>8.2f} "
                  f"{tree2 * 1e3:>8.2f} {per_q:>8.2f} {brute_q:>10.0f} {row['brute_s_all']:>13.1f} "
                  f"{row['speedup']:>7.0f}x {err:>9.1e}")
    return rows


if __name__ == "__main__":
    main()

"""Plots of a tracked trajectory against ground truth (PNG, no display needed).

A line is drawn only between samples that follow each other closely: where the robot was not tracked (or
the motion capture lost it) the plot shows a gap, not a straight line that looks like tracked motion.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rptrack.io.files import replacing

GAP_FACTOR = 2.5  # a step longer than this many typical steps is a gap in the plot


def with_gaps(t: np.ndarray, *columns: np.ndarray, factor: float = GAP_FACTOR) -> tuple[np.ndarray, ...]:
    """``t`` and ``columns`` with a nan row inserted wherever a step in ``t`` is longer than ``factor``
    times the median step, so that matplotlib breaks the line there."""
    t = np.asarray(t, np.float64)
    cols = [np.asarray(c, np.float64) for c in columns]
    if len(t) < 3:
        return (t, *cols)
    dt = np.diff(t)
    typical = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
    cut = np.flatnonzero(dt > factor * typical) + 1 if typical > 0 else np.zeros(0, int)
    if not len(cut):
        return (t, *cols)
    return (np.insert(t, cut, np.nan), *(np.insert(c, cut, np.nan, axis=0) for c in cols))


def plot_trajectory(est: np.ndarray, gt: np.ndarray, stamps: np.ndarray, errors: np.ndarray, path: str | Path,
                    title: str = "", robot: str = "", summary: str = ""):
    """Top view of ground truth and estimate, and the error over time, written to ``path`` (its suffix
    gives the format; an existing file is replaced only once the new one is complete).

    ``title`` heads the figure, with ``robot`` and ``summary`` (e.g. the RMSE) on the line below.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    est = np.asarray(est, np.float64).reshape(-1, np.shape(est)[-1] if np.ndim(est) == 2 else 4)
    gt = np.asarray(gt, np.float64)
    fig, (top, err) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1, 1.3]})
    _, gx, gy = with_gaps(gt[:, 0], gt[:, 1], gt[:, 2])
    top.plot(gx, gy, "-", color="0.3", lw=1.5, label="ground truth")
    if len(est):
        _, ex, ey = with_gaps(est[:, 0], est[:, 1], est[:, 2])
        top.plot(ex, ey, ".-", color="tab:red", ms=3, lw=0.7, label=robot or "rptrack")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("top view")
    top.legend(loc="best")
    top.grid(alpha=0.3)
    if len(errors):
        t, e = with_gaps(np.asarray(stamps) - gt[0, 0], 100 * np.asarray(errors))
        err.plot(t, e, ".-", color="tab:red", ms=3, lw=0.7)
    err.set_xlabel("time since the ground truth's first stamp (s)")
    err.set_ylabel("position error (cm)")
    err.set_title("error over time (gaps: not tracked)")
    err.grid(alpha=0.3)
    head = [line for line in (title, " - ".join(s for s in (robot, summary) if s)) if line]
    if head:
        fig.suptitle("\n".join(head), fontsize=11)
    fig.tight_layout()
    path = Path(path)
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)

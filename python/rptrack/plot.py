"""Plots of a tracked trajectory against ground truth (PNG, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_trajectory(est: np.ndarray, gt: np.ndarray, stamps: np.ndarray, errors: np.ndarray, path: str | Path,
                    title: str = ""):
    """Top view of ground truth and estimate, and the error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, err) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1, 1.3]})
    top.plot(gt[:, 1], gt[:, 2], "-", color="0.3", lw=1.5, label="ground truth")
    if len(est):
        top.plot(est[:, 1], est[:, 2], ".", color="tab:red", ms=3, label="rptrack")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("top view")
    top.legend(loc="best")
    top.grid(alpha=0.3)
    if len(errors):
        err.plot(stamps - gt[0, 0], 100 * errors, ".-", color="tab:red", ms=3, lw=0.7)
    err.set_xlabel("time (s)")
    err.set_ylabel("position error (cm)")
    err.set_title("error over time")
    err.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""Accuracy of an estimated trajectory against ground truth: association by stamp, then error statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def associate(est_stamps: np.ndarray, gt_stamps: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs each estimate with the nearest ground-truth stamp within ``tolerance`` (s).

    Returns index arrays (est, gt); every ground-truth stamp is used at most once (by its nearest
    estimate), so a dense estimate cannot count one truth sample twice.
    """
    est_stamps = np.asarray(est_stamps, np.float64)
    gt_stamps = np.asarray(gt_stamps, np.float64)
    if len(est_stamps) == 0 or len(gt_stamps) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.argsort(gt_stamps, kind="stable")
    g = gt_stamps[order]
    pos = np.clip(np.searchsorted(g, est_stamps), 1, len(g) - 1) if len(g) > 1 else np.zeros(len(est_stamps), int)
    left = np.maximum(pos - 1, 0)
    pick = np.where(np.abs(g[left] - est_stamps) <= np.abs(g[pos] - est_stamps), left, pos)
    dt = np.abs(g[pick] - est_stamps)
    ok = dt <= tolerance
    ei, gi, dt = np.flatnonzero(ok), order[pick[ok]], dt[ok]
    # Keep, for every truth sample, only its closest estimate.
    best = np.lexsort((dt, gi))
    first = np.ones(len(best), bool)
    first[1:] = gi[best][1:] != gi[best][:-1]
    keep = best[first]
    keep = keep[np.argsort(ei[keep], kind="stable")]
    return ei[keep], gi[keep]


def umeyama_alignment(src: np.ndarray, dst: np.ndarray, with_scale: bool = False) -> np.ndarray:
    """The 4x4 similarity (rigid unless ``with_scale``) minimising |T(src) - dst|² (Umeyama 1991), the
    alignment of ``evo_ape -a`` (``-as`` with scale)."""
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    if len(src) < 3:
        raise ValueError("alignment needs at least three matched poses")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1
    r = u @ s @ vt
    c = np.trace(np.diag(d) @ s) / xs.var(0).sum() if with_scale else 1.0
    t = np.eye(4)
    t[:3, :3] = c * r
    t[:3, 3] = mu_d - c * r @ mu_s
    return t


@dataclass
class Accuracy:
    """Error statistics of one trajectory (metres); ``errors`` per matched pose, 3-D."""

    n_gt: int
    n_est: int
    n_matched: int
    tracked_fraction: float
    rmse: float
    mean: float
    max: float
    rmse_xy: float
    rmse_z: float
    mean_offset: np.ndarray
    stamps: np.ndarray
    errors: np.ndarray

    def summary(self) -> str:
        return (f"{self.n_matched}/{self.n_gt} ground-truth stamps tracked ({100 * self.tracked_fraction:.1f}%), "
                f"RMSE {100 * self.rmse:.2f} cm (horizontal {100 * self.rmse_xy:.2f} cm, vertical "
                f"{100 * self.rmse_z:.2f} cm), mean {100 * self.mean:.2f} cm, max {100 * self.max:.2f} cm")


def evaluate(est: np.ndarray, gt: np.ndarray, tolerance: float = 0.02, gt_mask: np.ndarray | None = None,
             align: bool = False) -> Accuracy:
    """Compares ``est`` and ``gt`` rows of (t, x, y, z, ...).

    ``gt_mask`` limits the ground truth considered (e.g. the frames where the robot is visible and
    validated), which sets the denominator of the tracked fraction. ``align`` first moves the estimate by
    the rigid transform that fits it best to the ground truth (as ``evo_ape -a``), for estimates in another
    frame than the ground truth.
    """
    est = np.asarray(est, np.float64).reshape(-1, max(4, np.shape(est)[-1] if np.ndim(est) == 2 else 4))
    gt = np.asarray(gt, np.float64)
    if gt_mask is not None:
        gt = gt[np.asarray(gt_mask, bool)]
    ei, gi = associate(est[:, 0], gt[:, 0], tolerance)
    p = est[ei, 1:4]
    if align and len(ei) >= 3:
        t = umeyama_alignment(p, gt[gi, 1:4])
        p = p @ t[:3, :3].T + t[:3, 3]
    d = p - gt[gi, 1:4]
    e = np.linalg.norm(d, axis=1)

    def rms(x):
        return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")

    return Accuracy(
        n_gt=len(gt), n_est=len(est), n_matched=len(ei),
        tracked_fraction=len(ei) / len(gt) if len(gt) else float("nan"),
        rmse=rms(e), mean=float(e.mean()) if len(e) else float("nan"), max=float(e.max()) if len(e) else float("nan"),
        rmse_xy=rms(np.linalg.norm(d[:, :2], axis=1)), rmse_z=rms(d[:, 2]),
        mean_offset=d.mean(axis=0) if len(d) else np.full(3, np.nan),
        stamps=gt[gi, 0], errors=e,
    )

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


def period(stamps: np.ndarray) -> float:
    """The typical interval (s) between successive stamps: the median positive step (nan below two)."""
    dt = np.diff(np.sort(np.asarray(stamps, np.float64)))
    dt = dt[dt > 0]
    return float(np.median(dt)) if len(dt) else float("nan")


def tracked_share(est_stamps: np.ndarray, gt_stamps: np.ndarray, tolerance: float) -> float:
    """The share of the time the ground truth covers during which the robot was tracked.

    A ground-truth stamp counts as tracked when an estimate lies within half the estimate's own frame
    period of it (or ``tolerance``, when larger): each estimate stands for its frame, whatever the rate of
    the ground truth. Counting matched ground-truth stamps instead would make a 5 Hz estimate against
    100 Hz motion capture look 5 % tracked when it had a pose in every frame; and ground-truth stamps are
    where the truth has data, so its own gaps (the motion capture lost the robot) do not count. With the
    estimate and the truth at the same stamps this is the share of ground-truth stamps matched.
    """
    est = np.sort(np.asarray(est_stamps, np.float64))
    gt = np.asarray(gt_stamps, np.float64)
    if not len(gt):
        return float("nan")
    if not len(est):
        return 0.0
    p = period(est)
    reach = max(float(tolerance), 0.5 * p if np.isfinite(p) else 0.0) * (1 + 1e-9) + 1e-12
    pos = np.clip(np.searchsorted(est, gt), 1, len(est) - 1) if len(est) > 1 else np.zeros(len(gt), int)
    near = np.minimum(np.abs(est[pos] - gt), np.abs(est[np.maximum(pos - 1, 0)] - gt))
    return float(np.mean(near <= reach))


def yaws_of(rows: np.ndarray) -> np.ndarray | None:
    """The heading (yaw about z, rad) of each row: column 4 of (t, x, y, z, yaw) rows, or from the
    quaternion of TUM rows (t, x, y, z, qx, qy, qz, qw); None for rows of positions only."""
    rows = np.asarray(rows, np.float64)
    if rows.ndim != 2 or rows.shape[1] not in (5, 8):
        return None
    if rows.shape[1] == 5:
        return rows[:, 4]
    qx, qy, qz, qw = rows[:, 4], rows[:, 5], rows[:, 6], rows[:, 7]
    return np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def identity_rotations(rows: np.ndarray) -> np.ndarray:
    """Which TUM rows carry exactly the identity quaternion (rptrack's mark of a heading not observed)."""
    rows = np.asarray(rows, np.float64)
    if rows.ndim != 2 or rows.shape[1] != 8:
        return np.zeros(len(rows), bool)
    return (rows[:, 4] == 0) & (rows[:, 5] == 0) & (rows[:, 6] == 0) & (rows[:, 7] == 1)


def heading_errors(est_yaw: np.ndarray, gt_yaw: np.ndarray, symmetry_deg: float = 360.0) -> np.ndarray:
    """``est - gt`` (rad) wrapped to the nearest of the headings the robot's shape cannot tell apart:
    within +-180 deg for ``symmetry_deg`` 360 (every heading differs), +-90 for 180 (a box), +-45 for 90."""
    if not (np.isfinite(symmetry_deg) and 0 < symmetry_deg <= 360):
        raise ValueError(f"the heading symmetry must be in (0, 360] degrees, got {symmetry_deg}")
    s = np.radians(symmetry_deg)
    d = np.asarray(est_yaw, np.float64) - np.asarray(gt_yaw, np.float64)
    return (d + 0.5 * s) % s - 0.5 * s


@dataclass
class Accuracy:
    """Error statistics of one trajectory (metres); ``errors`` per matched pose, 3-D.

    ``tracked_fraction`` is the share of the ground truth's time with an estimate (:func:`tracked_share`);
    ``n_matched`` the poses paired with a ground-truth stamp for the errors. ``heading_*`` (radians) are nan
    and ``heading_n`` 0 where there is no heading to compare (a file without orientations, or none observed).
    """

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
    gt_span: float = float("nan")
    heading_rmse: float = float("nan")
    heading_max: float = float("nan")
    heading_n: int = 0
    heading_symmetry: float = 360.0
    heading_errors: np.ndarray | None = None

    def summary(self) -> str:
        text = (f"{self.n_matched} of {self.n_est} poses matched to the ground truth; tracked "
                f"{100 * self.tracked_fraction:.1f}% of the {self.gt_span:.1f} s it covers; "
                f"RMSE {100 * self.rmse:.2f} cm (horizontal {100 * self.rmse_xy:.2f} cm, vertical "
                f"{100 * self.rmse_z:.2f} cm), mean {100 * self.mean:.2f} cm, max {100 * self.max:.2f} cm")
        if self.heading_n:
            sym = f", modulo {self.heading_symmetry:g} deg" if self.heading_symmetry < 360 else ""
            text += (f"; heading RMSE {np.degrees(self.heading_rmse):.1f} deg, max "
                     f"{np.degrees(self.heading_max):.1f} deg over {self.heading_n} poses{sym}")
        return text


def evaluate(est: np.ndarray, gt: np.ndarray, tolerance: float = 0.02, gt_mask: np.ndarray | None = None,
             align: bool = False, heading_symmetry: float = 360.0,
             heading_mask: np.ndarray | None = None) -> Accuracy:
    """Compares ``est`` and ``gt`` rows of (t, x, y, z, ...).

    ``gt_mask`` limits the ground truth considered (e.g. the frames where the robot is visible and
    validated), which sets the denominator of the tracked fraction. ``align`` first moves the estimate by
    the rigid transform that fits it best to the ground truth (as ``evo_ape -a``), for estimates in another
    frame than the ground truth; the headings turn with it.

    Headings are compared where both carry one (rows of t, x, y, z, yaw or TUM rows with quaternions, the
    truth's not all the identity), modulo ``heading_symmetry`` degrees (:func:`heading_errors`), over the
    estimates ``heading_mask`` allows (by default all; rptrack marks an unobserved heading by the identity).
    """
    if not (np.isfinite(heading_symmetry) and 0 < heading_symmetry <= 360):
        raise ValueError(f"the heading symmetry must be in (0, 360] degrees, got {heading_symmetry}")
    est = np.asarray(est, np.float64).reshape(-1, max(4, np.shape(est)[-1] if np.ndim(est) == 2 else 4))
    gt = np.asarray(gt, np.float64)
    if gt_mask is not None:
        gt = gt[np.asarray(gt_mask, bool)]
    ei, gi = associate(est[:, 0], gt[:, 0], tolerance)
    p = est[ei, 1:4]
    rotation = np.eye(3)
    if align and len(ei) >= 3:
        t = umeyama_alignment(p, gt[gi, 1:4])
        rotation = t[:3, :3]
        p = p @ rotation.T + t[:3, 3]
    d = p - gt[gi, 1:4]
    e = np.linalg.norm(d, axis=1)

    def rms(x):
        return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")

    acc = Accuracy(
        n_gt=len(gt), n_est=len(est), n_matched=len(ei),
        tracked_fraction=tracked_share(est[:, 0], gt[:, 0], tolerance),
        rmse=rms(e), mean=float(e.mean()) if len(e) else float("nan"), max=float(e.max()) if len(e) else float("nan"),
        rmse_xy=rms(np.linalg.norm(d[:, :2], axis=1)), rmse_z=rms(d[:, 2]),
        mean_offset=d.mean(axis=0) if len(d) else np.full(3, np.nan),
        stamps=gt[gi, 0], errors=e, gt_span=float(np.ptp(gt[:, 0])) if len(gt) else 0.0,
        heading_symmetry=float(heading_symmetry),
    )
    est_yaw, gt_yaw = yaws_of(est), yaws_of(gt)
    if est_yaw is None or gt_yaw is None or identity_rotations(gt).all():
        return acc
    use = np.isfinite(est_yaw[ei]) & np.isfinite(gt_yaw[gi])
    if heading_mask is not None:
        use &= np.asarray(heading_mask, bool)[ei]
    if use.any():
        yaw = est_yaw[ei][use]
        turned = rotation @ np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
        h = heading_errors(np.arctan2(turned[1], turned[0]), gt_yaw[gi][use], heading_symmetry)
        acc.heading_errors, acc.heading_n = h, int(len(h))
        acc.heading_rmse, acc.heading_max = rms(h), float(np.abs(h).max())
    return acc

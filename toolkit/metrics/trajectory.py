"""Trajectory errors as evo computes them: ATE (absolute pose error, translation) and RPE.

* ``umeyama_alignment``: the least-squares SE(3) (or Sim(3)) transform mapping the estimate onto the
  ground truth (Umeyama 1991), as evo's ``align``;
* ``ate``: RMSE of the translation error after alignment (``align="se3"``), or with both trajectories
  expressed in their first frame (``align="origin"``, evo's ``--align_origin``), or as they are
  (``align="none"``);
* ``rpe``: relative pose error between frames ``delta`` apart (evo's ``rpe`` with ``--delta`` frames):
  RMSE of the translation (m) and rotation (deg) parts of ``(Q_i^-1 Q_j)^-1 (P_i^-1 P_j)``.
"""

from __future__ import annotations

import numpy as np

from toolkit.se3 import inv, rotation_angle


def umeyama_alignment(x: np.ndarray, y: np.ndarray, with_scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """(R, t, s) minimising sum ||y_i - (s R x_i + t)||^2 for point sets (n, 3)."""
    mx, my = x.mean(0), y.mean(0)
    xc, yc = x - mx, y - my
    cov = yc.T @ xc / len(x)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1
    R = U @ S @ Vt
    s = float(np.trace(np.diag(D) @ S) / (xc**2).sum(1).mean()) if with_scale else 1.0
    return R, my - s * R @ mx, s


def align(est: np.ndarray, gt: np.ndarray, mode: str = "se3") -> np.ndarray:
    """The estimate (n, 4, 4) aligned to the ground truth by ``mode``: se3 | sim3 | origin | none."""
    if mode == "none":
        return est
    if mode == "origin":
        return np.einsum("ij,njk->nik", gt[0] @ inv(est[0]), est)
    R, t, s = umeyama_alignment(est[:, :3, 3], gt[:, :3, 3], with_scale=mode == "sim3")
    out = est.copy()
    out[:, :3, :3] = np.einsum("ij,njk->nik", R, est[:, :3, :3])
    out[:, :3, 3] = s * est[:, :3, 3] @ R.T + t
    return out


def ate(est: np.ndarray, gt: np.ndarray, mode: str = "se3") -> dict[str, float]:
    """Translation ATE statistics (m) of matched pose arrays (n, 4, 4)."""
    if len(est) == 0:
        return {"rmse": float("nan"), "mean": float("nan"), "max": float("nan"), "n": 0}
    e = np.linalg.norm(align(est, gt, mode)[:, :3, 3] - gt[:, :3, 3], axis=1)
    return {
        "rmse": float(np.sqrt((e**2).mean())),
        "mean": float(e.mean()),
        "median": float(np.median(e)),
        "max": float(e.max()),
        "n": int(len(e)),
    }


def rpe(est: np.ndarray, gt: np.ndarray, delta: int = 1) -> dict[str, float]:
    """Relative pose error over ``delta`` frames: translation RMSE (m) and rotation RMSE (deg)."""
    if len(est) <= delta:
        return {"trans_rmse": float("nan"), "rot_rmse_deg": float("nan"), "n": 0}
    t_err, r_err = [], []
    for i in range(len(est) - delta):
        Q = inv(gt[i]) @ gt[i + delta]
        P = inv(est[i]) @ est[i + delta]
        E = inv(Q) @ P
        t_err.append(np.linalg.norm(E[:3, 3]))
        r_err.append(np.degrees(rotation_angle(E[:3, :3])))
    t_err, r_err = np.array(t_err), np.array(r_err)
    return {
        "trans_rmse": float(np.sqrt((t_err**2).mean())),
        "rot_rmse_deg": float(np.sqrt((r_err**2).mean())),
        "n": int(len(t_err)),
    }


def associate(t_est: np.ndarray, t_gt: np.ndarray, max_dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i_est, i_gt) of timestamps that match within ``max_dt`` seconds (nearest, one-to-one)."""
    order = np.argsort(t_gt)
    tg = t_gt[order]
    j = np.clip(np.searchsorted(tg, t_est), 1, len(tg) - 1) if len(tg) > 1 else np.zeros(len(t_est), int)
    left, right = tg[j - 1] if len(tg) > 1 else tg[j], tg[j]
    pick = np.where(np.abs(t_est - left) <= np.abs(t_est - right), j - 1, j) if len(tg) > 1 else j
    ok = np.abs(tg[pick] - t_est) <= max_dt
    return np.flatnonzero(ok), order[pick[ok]]

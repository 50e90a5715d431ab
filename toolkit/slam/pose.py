"""Camera pose from 3D-2D matches: PnP RANSAC (OpenCV or pycolmap) and ORB-SLAM's motion-only refinement."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from toolkit.se3 import exp_se3, orthonormalize
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.kernels import gauss_newton_system

CHI2_MONO = 5.991  # 95 % chi-square quantiles, 2 and 3 degrees of freedom (ORB-SLAM's thresholds)
CHI2_STEREO = 7.815


def pnp_ransac_opencv(
    points_w: np.ndarray,
    uv: np.ndarray,
    camera: PinholeCamera,
    T_cw_guess: np.ndarray | None = None,
    reproj_px: float = 4.0,
    iterations: int = 1000,
) -> tuple[np.ndarray | None, np.ndarray]:
    """OpenCV AP3P-RANSAC then an iterative refinement on the inliers: (T_camera_world or None, inlier mask)."""
    mask = np.zeros(len(uv), bool)
    if len(uv) < 6:
        return None, mask
    use_guess = T_cw_guess is not None
    rvec = cv2.Rodrigues(T_cw_guess[:3, :3])[0] if use_guess else None
    tvec = T_cw_guess[:3, 3].reshape(3, 1).copy() if use_guess else None
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        points_w.astype(np.float64),
        uv.astype(np.float64),
        camera.K,
        None,
        rvec=rvec,
        tvec=tvec,
        useExtrinsicGuess=use_guess,
        iterationsCount=iterations,
        reprojectionError=reproj_px,
        confidence=0.999,
        flags=cv2.SOLVEPNP_AP3P,
    )
    if not ok or inliers is None or len(inliers) < 6:
        return None, mask
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    mask[inliers.ravel()] = True
    return T, mask


def pnp_ransac_colmap(
    points_w: np.ndarray, uv: np.ndarray, camera: PinholeCamera, reproj_px: float = 4.0
) -> tuple[np.ndarray | None, np.ndarray]:
    """pycolmap's LO-RANSAC P3P with refinement: (T_camera_world or None, inlier mask)."""
    import pycolmap

    mask = np.zeros(len(uv), bool)
    if len(uv) < 6:
        return None, mask
    cam = pycolmap.Camera(
        model="PINHOLE",
        width=camera.width,
        height=camera.height,
        params=[camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5],
    )
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.ransac.max_error = reproj_px
    opts.ransac.random_seed = 0  # every call deterministic, whatever ran before (tracking must not depend on history)
    # pycolmap's pixel convention puts pixel centres at +0.5
    result = pycolmap.estimate_and_refine_absolute_pose(
        uv.astype(np.float64) + 0.5, points_w.astype(np.float64), cam, estimation_options=opts
    )
    if result is None:
        return None, mask
    T = np.eye(4)
    T[:3, :] = result["cam_from_world"].matrix()
    return T, np.asarray(result["inlier_mask"], bool)


@dataclass
class Observations:
    """3D-2D correspondences for pose refinement (u_right < 0 marks a monocular observation)."""

    points_w: np.ndarray  # (n, 3)
    uv: np.ndarray  # (n, 2)
    u_right: np.ndarray  # (n,) u - bf / depth, or -1
    sigma2: np.ndarray  # (n,) (scale ** octave) ** 2


def observations(
    points_w: np.ndarray,
    uv: np.ndarray,
    depth: np.ndarray,
    octave: np.ndarray,
    camera: PinholeCamera,
    scale_factor: float,
) -> Observations:
    ur = np.where(depth > 0, uv[:, 0] - camera.bf / np.maximum(depth, 1e-6), -1.0)
    return Observations(points_w, uv, ur, (scale_factor ** octave.astype(float)) ** 2)


def _residuals(T_cw: np.ndarray, obs: Observations, camera: PinholeCamera):
    pc = obs.points_w @ T_cw[:3, :3].T + T_cw[:3, 3]
    z = np.maximum(pc[:, 2], 1e-6)
    u = camera.fx * pc[:, 0] / z + camera.cx
    v = camera.fy * pc[:, 1] / z + camera.cy
    ur = u - camera.bf / z
    stereo = obs.u_right >= 0
    r = np.stack([u - obs.uv[:, 0], v - obs.uv[:, 1], np.where(stereo, ur - obs.u_right, 0.0)], 1)
    return pc, z, r, stereo


def refine_pose(
    T_cw: np.ndarray, obs: Observations, camera: PinholeCamera, rounds: int = 4, iterations: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """ORB-SLAM's PoseOptimization: Gauss-Newton on reprojection (+ right-image) errors with a Huber
    kernel, 4 rounds that reclassify outliers by chi-square. Returns (T_camera_world, inlier mask)."""
    n = len(obs.uv)
    inlier = np.ones(n, bool)
    if n < 3:
        return T_cw, np.zeros(n, bool)
    T = T_cw.copy()
    points, uv = np.ascontiguousarray(obs.points_w, np.float64), np.ascontiguousarray(obs.uv, np.float64)
    u_right, sigma2 = np.ascontiguousarray(obs.u_right, np.float64), np.ascontiguousarray(obs.sigma2, np.float64)
    for rnd in range(rounds):
        for _ in range(iterations):
            H, g = gauss_newton_system(
                T, points, uv, u_right, sigma2, inlier, camera.fx, camera.fy, camera.cx, camera.cy, camera.bf,
                rnd < 2, CHI2_MONO, CHI2_STEREO,
            )  # fmt: skip
            try:
                dx = -np.linalg.solve(H + 1e-9 * np.eye(6), g)
            except np.linalg.LinAlgError:
                break
            T = orthonormalize(exp_se3(dx) @ T)
            if np.linalg.norm(dx) < 1e-8:
                break
        _, _, r, stereo = _residuals(T, obs, camera)
        chi2 = (r**2).sum(1) / obs.sigma2
        inlier = (chi2 <= np.where(stereo, CHI2_STEREO, CHI2_MONO)) & (r.shape[0] > 0)
        if inlier.sum() < 10:
            break
    pc, _, _, _ = _residuals(T, obs, camera)
    inlier &= pc[:, 2] > 0
    return T, inlier

"""Export the keyframes and map points as a COLMAP model (pycolmap), to open the map in COLMAP.

One PINHOLE camera (COLMAP puts pixel centres at +0.5, so c = OpenCV's c + 0.5), one registered image
per keyframe (``cam_from_world`` = T_camera_world, its keypoints as points2D), and one 3D point per
map point seen by at least two keyframes, with the track of its observations. Given the keyframes'
image files, image names are their paths relative to the sequence folder (``rgb/<t>.png``, so
``colmap gui --import_path OUT/colmap --image_path SEQ`` shows them) and every point takes the mean
colour of its observations; points seen by a single keyframe (RGB-D makes them, with no
multi-view constraint) are left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pycolmap

from toolkit.slam.camera import PinholeCamera
from toolkit.slam.map import Map


def export_colmap(
    slam_map: Map,
    camera: PinholeCamera,
    out: str | Path,
    images: dict[float, Path] | None = None,
    root: str | Path | None = None,
) -> pycolmap.Reconstruction:
    """Write the model to ``out``. ``images``: keyframe timestamp -> its RGB file (colours and names);
    ``root``: the folder the names are relative to (the sequence)."""
    import cv2

    out = Path(out)
    images = images or {}
    out.mkdir(parents=True, exist_ok=True)
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera(
        model="PINHOLE",
        width=camera.width,
        height=camera.height,
        params=[camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5],
        camera_id=1,
    )
    rec.add_camera_with_trivial_rig(cam)
    image_ids, pixels = {}, {}
    for k in sorted(slam_map.keyframes):
        kf = slam_map.keyframes[k]
        image_id = len(image_ids) + 1
        path = images.get(round(kf.timestamp, 6))
        name = f"{kf.timestamp:.6f}.png"
        if path is not None:
            name = Path(path).relative_to(root).as_posix() if root is not None else Path(path).name
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is not None:
                uv = np.clip(np.round(kf.features.uv).astype(int), 0, [bgr.shape[1] - 1, bgr.shape[0] - 1])
                pixels[k] = bgr[uv[:, 1], uv[:, 0], ::-1]  # RGB of each keypoint
        image = pycolmap.Image(
            name=name,
            keypoints=kf.features.uv.astype(np.float64) + 0.5,
            camera_id=1,
            image_id=image_id,
        )
        T_cw = np.linalg.inv(kf.T_wc)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(T_cw[:3, :]))
        image_ids[k] = image_id
    for p in slam_map.points.values():
        seen = [(k, int(i)) for k, i in p.observations.items() if k in image_ids]
        if len(seen) < 2:
            continue
        elements = [pycolmap.TrackElement(image_ids[k], i) for k, i in seen]
        colours = [pixels[k][i] for k, i in seen if k in pixels]
        colour = np.mean(colours, axis=0).round().astype(np.uint8) if colours else np.zeros(3, np.uint8)
        rec.add_point3D(np.asarray(p.position, float), pycolmap.Track(elements), colour)
    rec.update_point_3d_errors()
    rec.write(str(out))
    return rec

"""Export the keyframes and map points as a COLMAP model (pycolmap), to open the map in COLMAP.

One PINHOLE camera (COLMAP puts pixel centres at +0.5, so c = OpenCV's c + 0.5), one registered image
per keyframe (``cam_from_world`` = T_camera_world, its keypoints as points2D), and one 3D point per
map point with a track of its keyframe observations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pycolmap

from toolkit.slam.camera import PinholeCamera
from toolkit.slam.map import Map


def export_colmap(slam_map: Map, camera: PinholeCamera, out: str | Path) -> pycolmap.Reconstruction:
    out = Path(out)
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
    image_ids = {}
    for k in sorted(slam_map.keyframes):
        kf = slam_map.keyframes[k]
        image_id = len(image_ids) + 1
        image = pycolmap.Image(
            name=f"{kf.timestamp:.6f}.png",
            keypoints=kf.features.uv.astype(np.float64) + 0.5,
            camera_id=1,
            image_id=image_id,
        )
        T_cw = np.linalg.inv(kf.T_wc)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(T_cw[:3, :]))
        image_ids[k] = image_id
    for p in slam_map.points.values():
        elements = [pycolmap.TrackElement(image_ids[k], int(i)) for k, i in p.observations.items() if k in image_ids]
        if elements:
            rec.add_point3D(np.asarray(p.position, float), pycolmap.Track(elements))
    rec.update_point_3d_errors()
    rec.write(str(out))
    return rec

"""Nav-SLAM parameters (ORB-SLAM2's defaults where it has one)."""

from __future__ import annotations

from pydantic import Field

from toolkit.config import StrictModel


class ORBConfig(StrictModel):
    n_features: int = Field(1000, ge=50, le=20000, description="features per frame (ORB-SLAM2: 1000)")
    scale_factor: float = Field(1.2, gt=1.0, description="pyramid scale between levels")
    n_levels: int = Field(8, ge=1, le=16, description="pyramid levels")
    ini_fast: int = Field(20, ge=1, description="FAST threshold (low_texture: frame only)")
    min_fast: int = Field(7, ge=1, description="FAST threshold where the first finds too little")
    cell_px: int = Field(40, ge=8, description="grid cell for spreading features evenly")
    low_texture: str = Field(
        "everywhere",
        pattern="^(everywhere|frame)$",
        description="everywhere: corners at min_fast in every grid cell, the cell's strongest kept (ORB-SLAM's "
        "per-cell retry in one pass); frame: min_fast only when the whole frame finds < n_features (session 5)",
    )


class TrackingConfig(StrictModel):
    min_depth: float = Field(0.1, gt=0, description="m; nearer depth, and depth at it (saturated), is invalid")
    virtual_baseline: float = Field(
        0.6,
        gt=0,
        description="m; depth enters as a virtual stereo coordinate u - b f / z (ORB-SLAM2's RGB-D "
        "trick), so b sets its weight: sigma_z = z^2 / (b f) per pixel of sigma (0.6 m: 2.8 mm at 1 m, 1.8 cm at "
        "2.5 m, right for rendered depth; ORB-SLAM2 uses 0.08 for a Kinect)",
    )
    max_depth: float = Field(
        10.0,
        gt=0,
        description="m; farther depth is treated as missing (10: the simulated camera's far plane; a wall across "
        "a long room is often the only texture in view, and dropping it lost the track in turns)",
    )
    init_min_features: int = Field(300, ge=10, description="features with depth needed to initialise")
    min_inliers: int = Field(30, ge=6, description="pose inliers for OK (ORB-SLAM's TrackLocalMap threshold)")
    lost_after: int = Field(3, ge=1, description="consecutive failed frames before LOST (earlier: RECENTLY_LOST)")
    relocalization_inliers: int = Field(50, ge=10, description="PnP inliers to accept a relocalisation")
    motion_radius_px: float = Field(
        7.0,
        gt=0,
        description="search radius around motion-model projections "
        "(ORB-SLAM2 RGB-D: 7 px, doubled once if too few matches)",
    )
    local_radius_px: float = Field(4.0, gt=0, description="search radius when tracking the local map")
    local_keyframes: int = Field(10, ge=1, description="covisible keyframes whose points form the local map")
    match_ratio: float = Field(0.8, gt=0, le=1, description="Lowe ratio for brute-force matching")
    vo_points: bool = Field(
        True,
        description="also match the last frame's unmapped keypoints with depth (ORB-SLAM2's RGB-D 'visual "
        "odometry' points): tracking survives a turn into a part of the room no keyframe has mapped yet",
    )
    new_map_after: int = Field(
        3,
        ge=0,
        le=1000,
        description="LOST frames with a trackable view (>= init_min_features with depth) where relocalisation "
        "failed before a new map starts there (ORB-SLAM3's Atlas; merged when a loop links it to the old one); "
        "0: stay LOST until relocalised (ORB-SLAM2)",
    )
    bridge_with_prior: bool = Field(
        True,
        description="with a motion prior (odometry), a RECENTLY_LOST frame's keypoints become VO points at its "
        "predicted pose, so a view that turns onto unmapped surfaces within one step is tracked from the next "
        "frame on; false: only tracked frames give VO points (ORB-SLAM2)",
    )
    max_jump_m: float = Field(0.15, gt=0, description="largest accepted deviation from the motion model, m")
    max_jump_deg: float = Field(20.0, gt=0, description="largest accepted deviation from the motion model, deg")
    pnp: str = Field(
        "colmap",
        pattern="^(colmap|opencv)$",
        description="PnP RANSAC: pycolmap's LO-RANSAC P3P, or OpenCV's AP3P RANSAC",
    )


class KeyframeConfig(StrictModel):
    max_frames: int = Field(8, ge=1, description="insert a keyframe at least every this many frames")
    ref_ratio: float = Field(
        0.6,
        gt=0,
        le=1,
        description="insert when inliers < ratio x the most tracked since "
        "the last keyframe (ORB-SLAM2 RGB-D: 0.75 of the reference keyframe's points)",
    )
    min_tracked: int = Field(15, ge=0, description="never insert with fewer inliers")
    min_visible_ratio: float = Field(
        0.7,
        ge=0,
        le=1,
        description="insert when fewer than this share of the reference keyframe's map points project into the "
        "frame (0: off): in a turn the view leaves the map before the inlier count falls below ref_ratio",
    )
    max_new_points: int = Field(
        1000,
        ge=0,
        description="new map points per keyframe (closest first; ORB-SLAM2 "
        "RGB-D creates every point with depth in the first keyframe and all close ones later)",
    )
    max_point_depth: float = Field(10.0, gt=0, description="m; farther keypoints create no map point")
    close_depth: float = Field(3.2, gt=0, description="m; ORB-SLAM's 'close' points (40 x the 0.08 m baseline)")
    culling: bool = Field(
        True,
        description="ORB-SLAM's keyframe culling: after local BA, a covisible keyframe whose map points are "
        "nearly all seen by other keyframes is removed, so a robot that keeps revisiting a room keeps a map the "
        "size of the room, not of its time there (local BA and loop closing stay bounded)",
    )
    culling_redundancy: float = Field(0.9, gt=0, le=1, description="share of its points that make a keyframe redundant")
    culling_observers: int = Field(3, ge=1, le=20, description="other keyframes that make a point redundant")


class BAConfig(StrictModel):
    window: int = Field(6, ge=2, le=100, description="keyframes optimised by local bundle adjustment")
    iterations: int = Field(5, ge=1, le=100, description="Levenberg-Marquardt iterations")
    pixel_sigma: float = Field(1.0, gt=0, description="px at octave 0 (scaled by 1.2^octave)")
    enabled: bool = True
    every: int = Field(
        1,
        ge=1,
        le=10,
        description="local bundle adjustment after every n-th keyframe (1: ORB-SLAM's, after each; its window "
        "holds the keyframes made since the last one too). ORB-SLAM aborts a local BA when the next keyframe "
        "comes; skipping a fixed share instead keeps runs deterministic",
    )
    worker: str = Field(
        "inline",
        pattern="^(inline|process|async)$",
        description="inline: each keyframe's bundle adjustment is solved and written into the map before the next "
        "frame; process: solved in a worker process while the next frames are tracked, written in before the next "
        "keyframe (deterministic: the same frames give the same trajectory; `safenav slam` uses it); async: in the "
        "worker as ORB-SLAM's local mapping runs, never waited for: written in at the first frame after it is "
        "solved, and a keyframe made while one is being solved has its adjustment started then, over the newest "
        "window (not deterministic: the result depends on the machine's timing)",
    )


class LoopConfig(StrictModel):
    enabled: bool = True
    min_keyframe_gap: int = Field(10, ge=1, description="candidates must be this many keyframes older")
    min_score: float = Field(0.05, ge=0, description="BoW L1 similarity needed to consider a candidate")
    min_inliers: int = Field(40, ge=10, description="PnP inliers to accept a loop")
    gate_matches: int = Field(
        0,
        ge=0,
        description="ratio-test matches a candidate keyframe's own points must give before its local map is matched "
        "and PnP run (0: off)",
    )
    max_drift_ratio: float = Field(
        0.1, gt=0, description="largest accepted correction per metre (and degree) travelled since the matched keyframe"
    )
    vocabulary: str | None = Field(None, description="DBoW2 text vocabulary; default: the shipped one")
    global_ba_iterations: int = Field(
        10,
        ge=0,
        le=1000,
        description="Levenberg-Marquardt iterations of the global bundle adjustment after a loop (0: off)",
    )


class NavMapConfig(StrictModel):
    enabled: bool = True
    resolution: float = Field(0.05, ge=0.01, le=1.0, description="m, octree and 2D grid")
    band: tuple[float, float] = Field((0.3, 1.2), description="obstacle heights, x camera height (paper: [0.3, 1.2])")
    camera_height: float = Field(0.45, gt=0, description="m above the floor")
    max_range: float = Field(4.0, gt=0, description="m, ray length inserted into the octree")
    pixel_stride: int = Field(4, ge=1, description="use every n-th depth pixel")
    size_m: float = Field(40.0, gt=1, le=500, description="side of the 2D grid, centred on the start")
    worker: str = Field(
        "inline",
        pattern="^(inline|process)$",
        description="inline: the nav map is updated on the tracking path; process: in a worker process, off it "
        "(the same map at every read: a read waits for the keyframes sent before it; `safenav slam` uses it)",
    )


class SlamConfig(StrictModel):
    backend: str = Field(
        "navslam",
        pattern="^(navslam|orbslam3)$",
        description="the SLAM in the navigation loop: navslam (this toolkit's) or orbslam3 (through pyorbslam3: its "
        "pose and tracking state; the nav map from its poses and the depth frames)",
    )
    orbslam3_vocabulary: str | None = Field(
        None,
        description="orbslam3: a DBoW2 text vocabulary of depth >= 4; default $PYORBSLAM3_VOCAB, else the shipped "
        "toolkit vocabulary (k10 L4, built from rendered apartment frames)",
    )
    orbslam3_map_every: int = Field(2, ge=1, description="orbslam3: integrate every n-th tracked depth frame")
    orb: ORBConfig = ORBConfig()
    tracking: TrackingConfig = TrackingConfig()
    keyframes: KeyframeConfig = KeyframeConfig()
    ba: BAConfig = BAConfig()
    loop: LoopConfig = LoopConfig()
    navmap: NavMapConfig = NavMapConfig()


OFFLINE_BA_WINDOW = 3  # measured on the bench sequences: the same ATE as 6 (within 0.1 mm), a quarter less BA
OFFLINE_LOOP_GATE = 20  # measured on the bench sequences: the same trajectories, byte for byte, a third less loop time


def offline_defaults(cfg: SlamConfig) -> SlamConfig:
    """What ``safenav slam`` and ``bench slam`` run where the config leaves it unset: the nav map and the bundle
    adjustment in worker processes (offline nothing reads the map per frame), a local BA window of
    ``OFFLINE_BA_WINDOW`` keyframes and the loop candidates' gate (docs/slam.md). The navigation loop keeps the
    model's defaults (inline, window 6, no gate), so committed evaluations stay what they were."""
    if "worker" not in cfg.navmap.model_fields_set:
        cfg.navmap.worker = "process"
    if "worker" not in cfg.ba.model_fields_set:
        cfg.ba.worker = "process"
    if "window" not in cfg.ba.model_fields_set:
        cfg.ba.window = OFFLINE_BA_WINDOW
    if "gate_matches" not in cfg.loop.model_fields_set:
        cfg.loop.gate_matches = OFFLINE_LOOP_GATE
    return cfg

"""The navigation stack's ground-truth-pose mode: the feature-count tracking proxy and the map frame."""

import math

import numpy as np

from toolkit.geometry import se2_to_matrix
from toolkit.planning.stack import NavStack, StackConfig
from toolkit.robot import RobotConfig
from toolkit.slam.system import TrackingState


def _obs(textured: bool, rng):
    rgb = (rng.integers(0, 256, (480, 640, 3)) if textured else np.full((480, 640, 3), 128)).astype(np.uint8)
    return {"rgb": rgb, "depth": np.full((480, 640), 2.0, np.float32)}


def test_proxy_reports_tracking_failure_after_three_featureless_frames():
    rng = np.random.default_rng(0)
    T_world_map = se2_to_matrix(1.0, 2.0, math.pi / 2)
    stack = NavStack(StackConfig(pose="ground_truth"), RobotConfig(), T_world_map, np.array([1.0, 0.0]))
    info = {"T_world_base": se2_to_matrix(1.0, 3.0, math.pi / 2)}  # 1 m ahead of the start
    p = stack.perceive(_obs(True, rng), info, 0.0)
    assert p.state == TrackingState.OK and p.n_features > 500
    assert np.allclose(p.pose, (1.0, 0.0, 0.0), atol=1e-9)  # the map frame is the start base frame
    states = [stack.perceive(_obs(False, rng), info, 0.5 * (i + 1)).state for i in range(3)]
    assert states == [TrackingState.OK, TrackingState.OK, TrackingState.LOST]
    assert stack.perceive(_obs(True, rng), info, 2.0).state == TrackingState.OK  # the run is broken
    assert "proxy" in stack.label and (stack.navmap.grid != -1).any()  # depth went into the nav map


def test_landmarks_are_the_frames_keypoints_with_depth_in_the_map_frame():
    rng = np.random.default_rng(1)
    obs = _obs(True, rng)
    obs["rgb"][:, 320:] = 128  # texture on the left half of the view only
    robot = RobotConfig()
    stack = NavStack(StackConfig(pose="ground_truth"), robot, np.eye(4), np.array([3.0, 0.0]))
    p = stack.perceive(obs, {"T_world_base": np.eye(4)}, 0.0)
    marks = stack.landmarks(p)
    assert len(marks) == int((p.features.depth > 0).sum()) > 100
    ahead = marks[:, 0] - robot.camera.mount_forward
    assert np.allclose(ahead, 2.0, atol=0.01) and (marks[:, 1] > -0.05).all()  # 2 m ahead, to the left


def test_blank_ahead_prices_the_cells_the_blank_view_looked_at_not_the_spot():
    """stack.blank_ahead: the disc that blank_cost covers sits that far ahead of the spot along its heading."""
    from toolkit.planning.local import NavMapView

    nav = NavMapView(np.zeros((40, 40), np.int8), (0.0, 0.0), 0.05)
    spot = [(1.0, 1.0, math.pi / 2), (1.0, 1.0, math.pi / 2)]  # facing +y; reported twice, priced once
    cfg = dict(pose="ground_truth", blank_cost=5.0, blank_radius=0.2)
    on = NavStack(StackConfig(**cfg), RobotConfig(), np.eye(4), np.array([1.0, 1.8]))._blank_costs(nav, spot)
    ahead = NavStack(StackConfig(**cfg, blank_ahead=0.5), RobotConfig(), np.eye(4), np.array([1.0, 1.8]))
    shifted = ahead._blank_costs(nav, spot)
    assert on[20, 20] == 5.0 and on[30, 20] == 0.0  # rows are y: (1.0, 1.0) is cell (20, 20), 1.5 is row 30
    assert shifted[20, 20] == 0.0 and shifted[30, 20] == 5.0 and shifted.max() == 5.0
    assert (shifted > 0).sum() == (on > 0).sum()
    assert ahead._blank_costs(nav, []) is None

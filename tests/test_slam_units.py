"""Nav-SLAM building blocks on synthetic data (fast)."""

import math
import time

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from toolkit.metrics.trajectory import align, ate, rpe, umeyama_alignment
from toolkit.scenes.textures import load_texture
from toolkit.se3 import exp_se3, inv, orthonormalize, rotation_angle, transform
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.features import ORBExtractor
from toolkit.slam.matching import hamming, hamming_matrix, rotation_consistent, search_by_projection
from toolkit.slam.pose import observations, pnp_ransac_colmap, pnp_ransac_opencv, refine_pose
from toolkit.slam.system import NavSLAM, SlamInputError, TrackingState
from toolkit.slam.tum import read_trajectory, write_trajectory
from toolkit.slam.vocabulary import Vocabulary

CAM = PinholeCamera(525.0, 525.0, 319.5, 239.5, 640, 480)


def random_trajectory(n=60, seed=0):
    rng = np.random.default_rng(seed)
    T, poses = np.eye(4), []
    for _ in range(n):
        T = T @ exp_se3(np.r_[rng.normal(0, 0.03, 3), rng.normal(0, 0.05, 3)])
        poses.append(T.copy())
    return np.array(poses)


def noisy(poses, seed=1, offset=True):
    rng = np.random.default_rng(seed)
    out = np.array([T @ exp_se3(np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.02, 3)]) for T in poses])
    if offset:  # a rigid offset that alignment must remove
        out = np.einsum("ij,njk->nik", exp_se3(np.array([0.1, -0.2, 0.3, 1.0, 2.0, -0.5])), out)
    return out


def evo_traj(poses):
    from evo.core.trajectory import PoseTrajectory3D

    return PoseTrajectory3D(poses_se3=list(poses), timestamps=np.arange(len(poses), dtype=float))


@pytest.mark.parametrize("mode", ["se3", "origin"])
def test_ate_equals_evo(mode):
    from evo.core import metrics, sync  # noqa: F401

    gt, est = random_trajectory(), noisy(random_trajectory())
    ref, e = evo_traj(gt), evo_traj(est)
    if mode == "se3":
        e.align(ref, correct_scale=False)
    else:
        e.align_origin(ref)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, e))
    assert ate(est, gt, mode)["rmse"] == pytest.approx(ape.get_statistic(metrics.StatisticsType.rmse), rel=1e-9)


def test_rpe_equals_evo():
    from evo.core import metrics

    gt, est = random_trajectory(), noisy(random_trajectory())
    r = metrics.RPE(metrics.PoseRelation.translation_part, delta=1, delta_unit=metrics.Unit.frames, all_pairs=False)
    r.process_data((evo_traj(gt), evo_traj(est)))
    assert rpe(est, gt)["trans_rmse"] == pytest.approx(r.get_statistic(metrics.StatisticsType.rmse), rel=1e-9)


def test_umeyama_recovers_a_known_transform():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(50, 3))
    R = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    R_est, t_est, s = umeyama_alignment(x, x @ R.T + [1, 2, 3])
    assert np.allclose(R_est, R) and np.allclose(t_est, [1, 2, 3]) and s == 1.0
    poses = random_trajectory()
    assert ate(align(noisy(poses, offset=True), poses), poses, "none")["rmse"] < 0.05


def test_tum_trajectory_roundtrip_and_evo_reads_it(tmp_path):
    from evo.tools import file_interface

    poses = random_trajectory(10)
    path = write_trajectory(tmp_path / "t.txt", np.arange(10) * 0.5, poses)
    t, back = read_trajectory(path)
    assert np.allclose(back, poses, atol=1e-8) and np.allclose(t, np.arange(10) * 0.5)
    traj = file_interface.read_tum_trajectory_file(str(path))
    assert np.allclose(traj.poses_se3[3], poses[3], atol=1e-8)


def textured_image(seed=0):
    img = load_texture("terrazzo/3")[:480, :640]
    return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)


def test_orb_features_are_spread_over_the_image():
    ex = ORBExtractor(n_features=1000)
    f = ex.detect(textured_image())
    assert 900 <= len(f) <= 1000 and f.desc.shape == (len(f), 32)
    cells = {(int(u) // 80, int(v) // 80) for u, v in f.uv}
    assert len(cells) >= 0.9 * (640 // 80) * (480 // 80)
    fpm = ex.feature_point_image(f, (480, 640))
    assert set(np.unique(fpm)) <= {0, 1} and fpm.sum() <= len(f) and fpm.sum() > 0.8 * len(f)


def test_plain_image_gives_no_features():
    assert len(ORBExtractor().detect(np.full((480, 640), 200, np.uint8))) == 0


def test_hamming_helpers_agree():
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, 256, (20, 32), dtype=np.uint8), rng.integers(0, 256, (30, 32), dtype=np.uint8)
    M = hamming_matrix(a, b)
    assert M[3, 7] == hamming(a[3:4], b[7:8])[0] == int(np.unpackbits(a[3] ^ b[7]).sum())
    rng = np.random.default_rng(1)
    true_diff = 10 + rng.uniform(-2, 2, 30)  # 30 matches rotated by about 10 degrees ...
    outlier_diff = np.array([100.0, 170, 250, 320])  # ... and 4 scattered wrong ones
    keep = rotation_consistent(np.r_[true_diff, outlier_diff], np.zeros(34))
    assert keep[:30].all() and not keep[30:].any()


def synthetic_scene(seed=0, n=300, outliers=0.3):
    rng = np.random.default_rng(seed)
    P = rng.uniform([-2, -1.5, 2], [2, 1.5, 6], (n, 3))
    T_cw = exp_se3(np.array([0.05, -0.1, 0.02, 0.2, -0.1, 0.3]))
    uv = CAM.project(transform(T_cw, P)) + rng.normal(0, 0.5, (n, 2))
    bad = rng.random(n) < outliers
    uv[bad] = rng.uniform([0, 0], [640, 480], (bad.sum(), 2))
    return P, uv, T_cw, bad


def test_opencv_and_pycolmap_pnp_agree():
    P, uv, T_cw, bad = synthetic_scene()
    T1, m1 = pnp_ransac_opencv(P, uv, CAM)
    T2, m2 = pnp_ransac_colmap(P, uv, CAM)
    for T in (T1, T2):
        assert (
            np.linalg.norm(T[:3, 3] - T_cw[:3, 3]) < 0.02
            and math.degrees(rotation_angle(T[:3, :3] @ T_cw[:3, :3].T)) < 0.3
        )
    assert np.linalg.norm(T1[:3, 3] - T2[:3, 3]) < 0.02
    assert (m1 & ~bad).sum() > 0.9 * (~bad).sum() and (m2 & bad).sum() < 0.05 * bad.sum() + 1


def test_motion_only_refinement_rejects_outliers_and_converges():
    P, uv, T_cw, bad = synthetic_scene(seed=1)
    depth = transform(T_cw, P)[:, 2]
    obs = observations(P, uv, depth, np.zeros(len(P), int), CAM, 1.2)
    start = exp_se3(np.array([0.01, 0.01, -0.01, 0.03, 0.02, -0.02])) @ T_cw
    T, inl = refine_pose(start, obs, CAM)
    assert np.linalg.norm(T[:3, 3] - T_cw[:3, 3]) < 0.01
    assert (inl & bad).sum() <= 2 and (inl & ~bad).sum() > 0.9 * (~bad).sum()


def test_orthonormalize_projects_onto_so3_and_keeps_rotations():
    T = exp_se3(np.array([0.3, -0.2, 0.1, 1.0, 2.0, 3.0]))
    assert np.allclose(orthonormalize(T), T)
    bent = T.copy()
    bent[:3, :3] *= np.array([1.02, 0.99, 1.0])  # what repeated composition in floating point drifts to
    fixed = orthonormalize(bent)
    assert np.allclose(fixed[:3, :3].T @ fixed[:3, :3], np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(fixed[:3, :3]), 1.0) and np.allclose(fixed[:3, 3], T[:3, 3])
    assert math.degrees(rotation_angle(fixed[:3, :3] @ T[:3, :3].T)) < 0.5


def test_refinement_returns_a_rotation_from_a_start_off_so3():
    """Regression: a start slightly off SO(3) (the motion model of a long run) used to stay off it; the
    optimiser cannot fix a scale in R, so it shifted the translation by centimetres instead."""
    P, uv, T_cw, _ = synthetic_scene(seed=3, outliers=0.0)
    depth = transform(T_cw, P)[:, 2]
    obs = observations(P, uv, depth, np.zeros(len(P), int), CAM, 1.2)
    start = T_cw.copy()
    start[:3, :3] *= 1.01
    T, inl = refine_pose(start, obs, CAM)
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    assert np.linalg.norm(T[:3, 3] - T_cw[:3, 3]) < 0.005 and inl.mean() > 0.9


def _synthetic_map(n_kf=4, n_points=400, seed=4):
    """Keyframes along a line looking at random points, with exact stereo-style observations."""
    from toolkit.slam.features import Features
    from toolkit.slam.map import KeyFrame, Map

    rng = np.random.default_rng(seed)
    m = Map()
    P = rng.uniform([-2, -1.5, 3], [2, 1.5, 6], (n_points, 3))
    poses = [exp_se3(np.r_[0.0, 0.02 * k, 0.0, 0.15 * k, 0.0, 0.1 * k]) for k in range(n_kf)]
    for k, T_wc in enumerate(poses):
        pc = transform(inv(T_wc), P)
        f = Features(
            CAM.project(pc).astype(np.float32),
            np.zeros(n_points, int),
            rng.integers(0, 256, (n_points, 32), dtype=np.uint8),
            pc[:, 2].astype(np.float32),
            np.zeros(n_points, np.float32),
        )
        m.keyframes[k] = KeyFrame(k, k, float(k), T_wc.copy(), f, np.full(n_points, -1), np.zeros((0, 3)))
    for j in range(n_points):
        p = m.new_point(P[j], m.keyframes[0].features.desc[j], m.keyframes[0], j)
        for k in range(1, n_kf):
            p.observations[k] = j
            m.keyframes[k].point_ids[j] = p.id
    return m, poses, P


def _perturbed_map(wrong_match: bool = True):
    """The synthetic map with keyframes 1-3 and every point moved off the truth (and one wrong match)."""
    m, poses, P = _synthetic_map()
    rng = np.random.default_rng(5)
    for k in (1, 2, 3):
        m.keyframes[k].T_wc = m.keyframes[k].T_wc @ exp_se3(np.r_[rng.normal(0, 0.004, 3), rng.normal(0, 0.02, 3)])
    for p in m.points.values():
        p.position = p.position + rng.normal(0, 0.01, 3)
    if wrong_match:
        m.keyframes[3].features.uv[7] += 40.0  # that observation must go
    return m, poses, P


def test_local_bundle_adjustment_corrects_a_perturbed_window_against_a_fixed_keyframe():
    """Keyframe 0 outside the window is held fixed (the case where a hard NonlinearEquality constraint
    made Levenberg-Marquardt give up and leave the window unchanged)."""
    from toolkit.slam.bundle_adjustment import apply_result, build_problem, solve

    m, poses, P = _perturbed_map(wrong_match=False)
    problem = build_problem(m, [1, 2, 3], CAM, 1.2, iterations=10)
    stats = apply_result(m, problem, solve(problem))
    assert stats["keyframes"] == 3 and stats["fixed"] == 1
    assert np.allclose(m.keyframes[0].T_wc, poses[0])
    for k in (1, 2, 3):
        assert np.linalg.norm(m.keyframes[k].T_wc[:3, 3] - poses[k][:3, 3]) < 1e-3
    err = np.array([m.points[j].position - P[j] for j in range(len(P))])
    assert np.median(np.linalg.norm(err, axis=1)) < 2e-3


def test_a_bundle_adjustment_solved_in_the_worker_process_is_the_one_solved_here():
    """slam.ba.worker: process sends the problem as arrays; the worker's answer is bit for bit this process's,
    and written into the map it removes the same outlier observations."""
    from toolkit.slam.ba_worker import BAProcess
    from toolkit.slam.bundle_adjustment import apply_result, build_problem, solve

    (here, _, _), (there, _, _) = _perturbed_map(), _perturbed_map()
    problem = build_problem(here, [1, 2, 3], CAM, 1.2, iterations=10)
    assert problem is not None and problem.fixed.sum() == 1 and len(problem.edge_point) == 4 * 400
    worker = BAProcess()
    try:
        assert not worker.ready()  # nothing asked: never waits, nothing to receive
        worker.submit(build_problem(there, [1, 2, 3], CAM, 1.2, iterations=10))
        for _ in range(500):  # async polls until the answer is in (ready() never blocks)
            if worker.ready():
                break
            time.sleep(0.01)
        assert worker.ready()  # stays ready until received
        remote = worker.result()
        assert not worker.ready()
    finally:
        worker.close()
    local = solve(problem)
    assert remote.status == local.status == "ok" and remote.iterations == local.iterations > 0
    assert np.array_equal(remote.poses, local.poses) and np.array_equal(remote.positions, local.positions)
    assert np.array_equal(remote.outliers, local.outliers) and local.outliers.any()
    a, b = apply_result(here, problem, local), apply_result(there, problem, remote)
    assert a == b and a["removed"] >= 1 and 3 not in here.points[7].observations
    assert here.keyframes[3].point_ids[7] == -1


def test_reused_factors_solve_to_the_same_numbers_and_the_cache_stays_bounded():
    """FactorCache: an edge's factor made once per (point, keyframe, keypoint) and reused by later problems."""
    from toolkit.slam.bundle_adjustment import FactorCache, build_problem, solve

    problem = build_problem(_perturbed_map()[0], [1, 2, 3], CAM, 1.2, iterations=10)
    cache = FactorCache()
    first, again, fresh = solve(problem, cache), solve(problem, cache), solve(problem)
    assert len(cache) == len(problem.edge_point)  # the second solve made none
    for r in (first, again):
        assert np.array_equal(r.poses, fresh.poses) and np.array_equal(r.positions, fresh.positions)
        assert np.array_equal(r.outliers, fresh.outliers)
    smaller = build_problem(_perturbed_map()[0], [3], CAM, 1.2, iterations=10)
    for _ in range(2):
        solve(smaller, cache)
    assert len(cache) <= 3 * len(smaller.edge_point)


def test_a_bundle_adjustment_for_keyframes_culled_meanwhile_skips_them():
    """A problem built at one keyframe is written in at the next; a keyframe culled in between is skipped."""
    from toolkit.slam.bundle_adjustment import apply_result, build_problem, solve

    m, _, _ = _perturbed_map()
    problem = build_problem(m, [1, 2, 3], CAM, 1.2, iterations=10)
    result = solve(problem)
    m.cull_keyframe(2, 1)
    stats = apply_result(m, problem, result)
    assert stats["keyframes"] == 2 and 2 not in m.keyframes
    assert np.array_equal(m.keyframes[3].T_wc, result.poses[list(problem.kf_ids).index(3)])


def test_a_bundle_adjustment_worker_that_died_is_reported_with_the_fix():
    from toolkit.slam.ba_worker import BAProcess, BAWorkerError

    worker = BAProcess()
    worker._worker._proc.kill()
    worker._worker._proc.join()
    with pytest.raises(BAWorkerError, match="ba.worker: inline"):
        worker.submit(None)


def test_search_by_projection_finds_the_true_keypoints():
    rng = np.random.default_rng(2)
    kp = rng.uniform([0, 0], [640, 480], (200, 2))
    desc = rng.integers(0, 256, (200, 32), dtype=np.uint8)
    proj = kp[:50] + rng.normal(0, 1.0, (50, 2))
    m = search_by_projection(proj, desc[:50], np.full(50, 5.0), kp, desc)
    assert len(m) >= 48 and (m[:, 0] == m[:, 1]).all()


def test_vocabulary_dbow2_text_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    docs = [rng.integers(0, 256, (200, 32), dtype=np.uint8) for _ in range(8)]
    voc = Vocabulary.build(docs, k=4, levels=3)
    path = voc.save(tmp_path / "voc.txt")
    text = path.read_text()
    lines = text.split("\n")
    assert lines[0] == "4 3 0 0" and not text.endswith("\n")
    assert all(len(ln.split()) == 35 for ln in lines[1:])
    back = Vocabulary.load(path)
    assert np.array_equal(back.words(docs[0]), voc.words(docs[0]))
    a = voc.transform(docs[0])
    assert Vocabulary.score(a, a) == pytest.approx(1.0)
    assert Vocabulary.score(a, voc.transform(docs[1])) < 0.9
    assert sum(a.values()) == pytest.approx(1.0)


# ---- bad input ----------------------------------------------------------------------------------------
def make_slam():
    return NavSLAM(CAM)


def good_depth():
    return np.full((480, 640), 2.0, np.float32)


@pytest.mark.parametrize("frame", ["black", "white", "noise"])
def test_degenerate_frames_never_give_nan_or_ok(frame):
    slam = make_slam()
    rng = np.random.default_rng(0)
    img = {
        "black": np.zeros((480, 640, 3), np.uint8),
        "white": np.full((480, 640, 3), 255, np.uint8),
        "noise": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
    }[frame]
    if frame == "noise":  # a view with 1000 features: a new map would start on it (the next test)
        slam.cfg.tracking.new_map_after = 0
    rgb = cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB)
    slam.track(rgb, good_depth(), 0.0)  # initialise on a textured frame
    states = []
    for i in range(5):
        r = slam.track(img, good_depth(), 1.0 + i)
        assert np.all(np.isfinite(r.T_world_camera))
        states.append(r.state)
    assert states[-1] == TrackingState.LOST and TrackingState.OK not in states[1:]


def test_a_trackable_view_the_map_never_saw_starts_a_new_map_on_the_third_lost_frame():
    """ORB-SLAM3's Atlas: relocalisation cannot place a view the map never saw (a noise texture here), so
    after ``new_map_after`` (3) LOST frames with a trackable view a second map starts at the predicted pose
    and tracks on; a blank view never starts one."""
    slam = make_slam()
    slam.track(cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB), good_depth(), 0.0)
    T0 = slam.frames[0].T_wc
    noise = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    states = [slam.track(noise, good_depth(), 1.0 + i).state.value for i in range(7)]
    assert states == ["RECENTLY_LOST", "RECENTLY_LOST", "LOST", "LOST", "OK", "OK", "OK"], states
    assert slam.maps_started == 2 and slam.frames[-1].map_id == 1 and slam.frames[1].map_id == 0
    assert np.allclose(slam.frames[-1].T_wc, T0, atol=1e-6)  # the camera never moved: the prediction is the start
    blank = make_slam()
    blank.track(cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB), good_depth(), 0.0)
    white = np.full((480, 640, 3), 255, np.uint8)
    assert [blank.track(white, good_depth(), 1.0 + i).state.value for i in range(7)][-1] == "LOST"
    assert blank.maps_started == 1


@pytest.mark.parametrize("depth", ["nan", "zero", "negative", "saturated"])
def test_invalid_depth_is_ignored_not_fatal(depth):
    slam = make_slam()
    d = {
        "nan": np.full((480, 640), np.nan, np.float32),
        "zero": np.zeros((480, 640), np.float32),
        "negative": np.full((480, 640), -1.0, np.float32),
        "saturated": np.full((480, 640), 0.1, np.float32),  # the sensor's minimum: a wall nearer than 0.1 m
    }[depth]
    rgb = cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB)
    r = slam.track(rgb, d, 0.0)
    assert r.state == TrackingState.NOT_INITIALIZED and np.all(np.isfinite(r.T_world_camera))


def test_wrong_sizes_and_time_order_raise_clear_errors():
    slam = make_slam()
    rgb = cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB)
    with pytest.raises(SlamInputError, match="camera is 640x480"):
        slam.track(rgb[:240, :320], good_depth()[:240, :320], 0.0)
    with pytest.raises(SlamInputError, match="depth must be"):
        slam.track(rgb, good_depth()[:240], 0.0)
    slam.track(rgb, good_depth(), 1.0)
    with pytest.raises(SlamInputError, match="not after the previous"):
        slam.track(rgb, good_depth(), 0.5)


def test_integer_depth_is_scaled():
    slam = make_slam()
    rgb = cv2.cvtColor(textured_image(), cv2.COLOR_GRAY2RGB)
    r = slam.track(rgb, np.full((480, 640), 10000, np.uint16), 0.0)  # 2 m at the TUM scale of 5000
    assert r.state == TrackingState.OK and abs(r.features.depth[r.features.depth > 0].mean() - 2.0) < 1e-6
    assert inv(r.T_world_camera).shape == (4, 4)


@pytest.mark.parametrize("worker", ["inline", "process"])
def test_navmap_rebuilds_after_a_loop_only_when_a_keyframe_moved_by_half_a_cell(worker):
    from types import SimpleNamespace

    from toolkit.geometry import T_world_camera_from_base
    from toolkit.slam.config import NavMapConfig
    from toolkit.slam.navmap import OCCUPIED, NavMap
    from toolkit.slam.navmap_worker import NavMapProcess

    T0 = T_world_camera_from_base(np.eye(4), 0.45)  # camera at the robot's mount, looking along +x
    v, u = np.mgrid[-0.2:0.2:0.02, -1.0:1.0:0.02]
    wall = np.stack([u.ravel(), v.ravel(), np.full(u.size, 2.02)], 1)  # a wall 2 m ahead (mid-cell), camera frame
    kfs = [SimpleNamespace(id=k, T_wc=T0.copy(), depth_cloud=wall) for k in range(2)]
    nav = (NavMap if worker == "inline" else NavMapProcess)(NavMapConfig(worker=worker), T0)
    for kf in kfs:
        nav.insert(kf)
    before = nav.grid.copy()
    wall_cols = np.unique(np.nonzero(before == OCCUPIED)[1])
    kfs[1].T_wc = T0 @ exp_se3(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 0.01])  # 1 cm: well inside a cell
    assert not nav.rebuild(kfs) and np.array_equal(nav.grid, before)
    for kf in kfs:  # the loop moved both keyframes 20 cm back: the wall moves 4 cells in the map
        kf.T_wc = T0 @ exp_se3(np.r_[0.0, 0.0, 0.0, 0.0, 0.0, -0.2])
    assert nav.rebuild(kfs)
    assert np.array_equal(np.unique(np.nonzero(nav.grid == OCCUPIED)[1]), wall_cols - 4)
    if worker == "process":
        nav.close()


def test_a_navmap_worker_that_died_is_reported_with_the_fix():
    from types import SimpleNamespace

    from toolkit.geometry import T_world_camera_from_base
    from toolkit.slam.config import NavMapConfig
    from toolkit.slam.navmap_worker import NavMapProcess, NavMapWorkerError

    nav = NavMapProcess(NavMapConfig(worker="process"), T_world_camera_from_base(np.eye(4), 0.45))
    assert (nav.grid == -1).all()
    nav._worker._proc.kill()
    nav._worker._proc.join()
    with pytest.raises(NavMapWorkerError, match="worker: inline"):
        nav.insert(SimpleNamespace(T_wc=np.eye(4), depth_cloud=np.zeros((1, 3))))


def test_camera_from_a_tum_style_text_file_or_yaml_and_a_clear_error_otherwise(tmp_path):
    from toolkit.errors import DataError
    from toolkit.slam.run import load_camera

    txt = tmp_path / "camera.txt"
    txt.write_text("# fx fy cx cy width height\n517.3 516.5 318.6 255.3 640 480\n")
    cam = load_camera(tmp_path, str(txt))
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height) == (517.3, 516.5, 318.6, 255.3, 640, 480)
    yml = tmp_path / "camera.yaml"
    yml.write_text(cam.to_yaml())
    assert load_camera(tmp_path, str(yml)) == cam
    bad = tmp_path / "bad.txt"
    bad.write_text("517.3 516.5 318.6\n")
    with pytest.raises(DataError, match="fx fy cx cy width height"):
        load_camera(tmp_path, str(bad))


def test_initialisation_after_moving_anchors_at_the_odometry_pose():
    """Frames without texture first, while the robot drives 0.1 m: the first keyframe sits where the motion
    prior says the camera is, not at frame 0's pose."""
    cam = PinholeCamera(500.0, 500.0, 319.5, 239.5, 640, 480)
    slam = NavSLAM(cam)
    step = np.eye(4)
    step[2, 3] = 0.05  # 5 cm along the optical axis per frame
    blank = np.full((480, 640, 3), 128, np.uint8)
    depth = np.full((480, 640), 2.0, np.float32)
    for k in range(2):
        r = slam.track(blank, depth, float(k), None if k == 0 else step)
        assert r.state == TrackingState.NOT_INITIALIZED
    tex = np.ascontiguousarray(load_texture("terrazzo/3")[:480, :640])
    r = slam.track(tex, depth, 2.0, step)
    assert r.state == TrackingState.OK and np.allclose(r.T_world_camera[:3, 3], [0, 0, 0.1])


def test_json_outputs_never_hold_nan(tmp_path):
    """Non-finite numbers are written as null with a reason beside them: a bare NaN is not JSON."""
    import json
    import math

    from toolkit.errors import DataError
    from toolkit.io import json_text
    from toolkit.slam.run import run_slam
    from toolkit.slam.tum import SequenceWriter

    assert json.loads(json_text({"a": float("nan"), "b": [1.0, float("inf")], "c": (2,), "d": -math.inf})) == {
        "a": None,
        "a_null_reason": "the value was not a number (NaN)",
        "b": [1.0, None],
        "c": [2],
        "d": None,
        "d_null_reason": "the value was -infinity",
    }
    # an empty sequence is refused before anything is written (it used to give exit 0 and a metrics.json of zeros)
    seq = SequenceWriter(tmp_path / "empty", PinholeCamera(500.0, 500.0, 319.5, 239.5, 640, 480)).close()
    with pytest.raises(DataError, match="lists no frames"):
        run_slam(seq, tmp_path / "out")
    assert not (tmp_path / "out" / "metrics.json").exists()


@pytest.mark.parametrize(
    "content, says",
    [
        ("", "lists no frames"),
        ("# only a comment\n", "lists no frames"),
        ("1.0 rgb/a.png 1.0\n", ":1: malformed line"),
        ("t0 rgb/a.png 1.0 depth/a.png\n", ":1: malformed line"),
        (b"\xff\xfe\x00binary", "is not a text file"),
    ],
)
def test_malformed_or_empty_associations_are_one_clear_error(tmp_path, content, says):
    from toolkit.errors import DataError
    from toolkit.slam.tum import read_sequence

    path = tmp_path / "associations.txt"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(DataError, match=says):
        read_sequence(tmp_path)


@pytest.mark.parametrize(
    "name, content, says",
    [
        ("camera.yaml", b"\xff\xfe\x00binary", "not a readable YAML text file"),
        ("camera.yaml", b"[500, 500, 320, 240]", "is not a mapping"),
        ("camera.yaml", b"fx: 500\nfy: 500\ncx: 320\n", "is not a mapping"),
        ("camera.yaml", b"fx: 500\nfy: 500\ncx: 320\ncy: 240\nwidth: 640\nheight: 480\nfocal: 1\n", "unknown keys"),
        ("camera.yaml", b"fx: big\nfy: 500\ncx: 320\ncy: 240\nwidth: 640\nheight: 480\n", "not a finite number"),
        ("camera.yaml", b"fx: 500\nfy: 500\ncx: 320\ncy: 240\nwidth: 640\nheight: .inf\n", "not a finite number"),
        ("camera.yaml", b"fx: .nan\nfy: 500\ncx: 320\ncy: 240\nwidth: 640\nheight: 480\n", "must be finite"),
        ("camera.yaml", b"fx: 500\nfy: 500\ncx: .inf\ncy: 240\nwidth: 640\nheight: 480\n", "must be finite"),
        ("camera.yaml", b"fx: [1\n", "not a readable YAML"),
        ("camera.txt", b"\xff\xfe\x00binary", "not a text file"),
        ("camera.txt", b"500 500 320 240 -640 480\n", "6 numbers"),
        ("camera.txt", b"500 500 320\n", "6 numbers"),
    ],
)
def test_a_malformed_camera_file_is_one_clear_error(tmp_path, name, content, says):
    """``--camera FILE`` of `safenav slam` and a sequence's camera.yaml: a DataError naming the file and what it
    must hold, never a TypeError or UnicodeDecodeError traceback."""
    from toolkit.errors import DataError

    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(DataError, match=says) as info:
        PinholeCamera.from_file(path)
    assert str(path) in str(info.value)
    path.write_bytes(b"fx: 500\nfy: 500\ncx: 319.5\ncy: 239.5\nwidth: 640\nheight: 480\n")
    if name.endswith(".yaml"):
        assert PinholeCamera.from_file(path).width == 640


def test_offline_defaults_fill_only_what_the_config_leaves_unset():
    """`safenav slam` and `bench slam`: workers and a local BA window of 3 unless the config says otherwise; the
    navigation loop's defaults (inline, window 6) are the model's."""
    from toolkit.slam.config import OFFLINE_BA_WINDOW, OFFLINE_LOOP_GATE, SlamConfig, offline_defaults

    loop = SlamConfig()
    assert (loop.ba.worker, loop.navmap.worker, loop.ba.window) == ("inline", "inline", 6)
    off = offline_defaults(SlamConfig())
    assert (off.ba.worker, off.navmap.worker, off.ba.window) == ("process", "process", OFFLINE_BA_WINDOW)
    assert loop.loop.gate_matches == 0 and off.loop.gate_matches == OFFLINE_LOOP_GATE
    given = offline_defaults(SlamConfig(ba={"window": 6, "worker": "inline"}))
    assert (given.ba.worker, given.navmap.worker, given.ba.window) == ("inline", "process", 6)

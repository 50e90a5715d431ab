"""Nav-SLAM end to end on rendered sequences (SAPIEN on the CPU): marked slow."""

import json

import numpy as np
import pytest

from toolkit.record.sequences import render_sequence
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import SlamConfig
from toolkit.slam.run import run_slam
from toolkit.slam.tum import read_sequence, read_trajectory

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    root = tmp_path_factory.mktemp("seq")
    return {
        name: render_sequence(name, root / name)
        for name in ("rotation", "featureless_turn", "zigzag", "loop", "far_wall", "featureless_return")
    }


def test_sequences_are_tum_folders_with_camera_and_groundtruth(sequences):
    seq = sequences["rotation"]
    frames = read_sequence(seq)
    t, T = read_trajectory(seq / "groundtruth.txt")
    assert len(frames) == len(t) >= 30
    rgb, depth = frames[0].load()
    assert rgb.shape == (480, 640, 3) and depth.dtype == np.float32 and 0.3 < np.median(depth[depth > 0]) < 6
    cam = PinholeCamera.from_yaml(seq / "camera.yaml")
    assert cam.cx == 319.5 and abs(cam.fx - 589.37) < 0.01
    # a pure rotation: the camera stays put
    assert np.ptp(T[:, :3, 3], axis=0).max() < 1e-6


def test_pure_rotation_tracks_without_loss(sequences, tmp_path, capsys):
    m = run_slam(sequences["rotation"], tmp_path / "out", SlamConfig())
    # not a terminal: plain progress lines (first and last at least), never a silent minute
    progress = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("slam rotation:")]
    assert progress[0].startswith("slam rotation: 0/") and f"{m['frames']}/{m['frames']} (100 %)" in progress[-1]
    assert m["lost_frames"] == 0 and m["states"]["OK"] == m["frames"]
    assert m["ate_rmse_m"] < 0.03
    # the per-frame cost by quarter of the sequence (flat in map size: bench slam's long_loop)
    assert len(m["ms_per_frame_quarters"]) == 4 and m["last_over_first_quarter"] > 0
    for name in (
        "trajectory.txt",
        "keyframes.txt",
        "frames.csv",
        "navmap.npy",
        "navmap.png",
        "navmap.yaml",
        "navmap.bt",
        "metrics.json",
    ):
        assert (tmp_path / "out" / name).is_file()
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["frames"] == m["frames"]
    import pycolmap

    rec = pycolmap.Reconstruction(str(tmp_path / "out" / "colmap"))  # the map opens as a COLMAP model
    assert rec.num_images() == m["keyframes"] and rec.num_points3D() > 1000
    assert rec.compute_mean_reprojection_error() < 2.0
    # image names resolve against the sequence folder; points carry the colours of their keyframe pixels
    assert all((sequences["rotation"] / img.name).is_file() for img in rec.images.values())
    assert next(iter(rec.images.values())).name.startswith("rgb/")
    colours = np.array([p.color for p in rec.points3D.values()])
    tracks = [p.track.length() for p in rec.points3D.values()]
    assert min(tracks) >= 2 and colours.max() > 0 and len(np.unique(colours, axis=0)) > 50
    grid = np.load(tmp_path / "out" / "navmap.npy")
    assert (grid == 0).sum() > 500 and (grid == 100).sum() > 100  # free floor and walls were mapped


def test_turning_to_a_white_wall_is_reported_lost_quickly_and_never_wrong(sequences, tmp_path):
    m = run_slam(sequences["featureless_turn"], tmp_path / "out", SlamConfig())
    rows = [r.split(",") for r in (tmp_path / "out" / "frames.csv").read_text().splitlines()[1:]]
    featureless = next(i for i, r in enumerate(rows) if int(r[2]) < 20)
    lost = next(i for i, r in enumerate(rows) if r[1] == "LOST")
    assert 0 <= lost - featureless <= 2  # LOST within 3 frames of the view becoming featureless
    assert m["max_error_while_ok_m"] < 0.3


def test_turns_that_reverse_every_step_keep_tracking(sequences, tmp_path):
    """The constant-velocity prediction is two turns (24 deg) off every frame; the descriptor PnP finds
    the pose, which must not be thrown away as implausible (it is one step from the last pose)."""
    m = run_slam(sequences["zigzag"], tmp_path / "out", SlamConfig())
    assert m["states"]["OK"] == m["frames"] == 21
    assert m["ate_rmse_m"] < 0.01 and m["local_ba"]["stalled"] == 0


def _drifting() -> SlamConfig:
    """Tracking against the local map alone, keyframes by inlier count only: the loop drifts ~1.3 cm, enough
    for the closure to have something to correct (with the defaults the open loop drifts 0.8 cm)."""
    cfg = SlamConfig()
    cfg.tracking.vo_points, cfg.keyframes.min_visible_ratio = False, 0.0
    return cfg


def test_loop_closure_corrects_the_drift_of_the_loop(sequences, tmp_path):
    closed = run_slam(sequences["loop"], tmp_path / "closed", _drifting())
    cfg = _drifting()
    cfg.loop.enabled = False
    open_ = run_slam(sequences["loop"], tmp_path / "open", cfg)
    assert closed["loop_closures"] >= 1 and open_["loop_closures"] == 0
    assert closed["states"]["OK"] == closed["frames"]
    # every local BA moved its window (fixed keyframes as hard NonlinearEquality constraints made LM stall)
    assert closed["local_ba"]["stalled"] == 0 and closed["local_ba"]["runs"] > 40
    assert closed["ate_rmse_m"] < 0.7 * open_["ate_rmse_m"] and closed["ate_origin_rmse_m"] < open_["ate_origin_rmse_m"]


def test_orbslam3_peer_tracks_the_rotation_with_the_same_camera_and_orb_settings(sequences, tmp_path):
    pytest.importorskip("pyorbslam3")
    from toolkit.slam.orbslam3 import run_orbslam3, settings_yaml
    from toolkit.slam.vocab_build import build_vocabulary

    seq = sequences["rotation"]
    cam = PinholeCamera.from_yaml(seq / "camera.yaml")
    text = settings_yaml(cam, SlamConfig().orb)
    assert f"Camera1.fx: {cam.fx:.6f}" in text and "ORBextractor.nFeatures: 1000" in text and "Camera.fps: 10" in text
    voc = build_vocabulary([seq], tmp_path / "voc.txt", k=4, levels=4)  # ORB-SLAM3 needs depth >= 4
    m = run_orbslam3(seq, tmp_path / "orb", cam, str(tmp_path / "voc.txt"))
    assert voc.levels == 4 and m["frames"] == 31 and (tmp_path / "orb" / "trajectory.txt").is_file()
    assert sum(m["states"].values()) == 31 and m["states"]["OK"] >= 15 and np.isfinite(m["ate_rmse_m"])
    # reported as Nav-SLAM's: per map its OK frames, which add up to every OK frame with a pose
    assert m["ate_frames"] <= 31 and sum(v["frames"] for v in m["ate_ok_per_map"].values()) <= m["states"]["OK"]
    assert m["ate_ok_per_map"]["0"]["frames"] >= m["ate_ok_frames"]
    # no accuracy bound: threaded ORB-SLAM3 sometimes closes a wrong loop at the end of the turn (1.8 m off)


def _lazy_keyframes(vo_points: bool) -> SlamConfig:
    """Keyframes only when the map-point inliers run out: the map lags behind the view in every turn."""
    cfg = SlamConfig()
    cfg.keyframes.min_visible_ratio, cfg.keyframes.ref_ratio, cfg.keyframes.max_frames = 0.0, 0.05, 1000
    cfg.tracking.vo_points = vo_points
    return cfg


def test_last_frame_points_carry_tracking_through_a_turn_the_map_has_not_seen(sequences, tmp_path):
    """ORB-SLAM2's RGB-D visual-odometry points: with keyframes that lag behind a 12 deg-per-frame turn,
    the local map alone loses the track; the last frame's unmapped keypoints (with depth) keep it."""
    without = run_slam(sequences["rotation"], tmp_path / "without", _lazy_keyframes(False))
    with_vo = run_slam(sequences["rotation"], tmp_path / "with", _lazy_keyframes(True))
    assert without["states"]["OK"] < without["frames"]
    assert with_vo["states"]["OK"] == with_vo["frames"] and with_vo["ate_rmse_m"] < 0.03


def test_keyframes_follow_a_turn_before_the_view_leaves_the_map(sequences, tmp_path):
    """A keyframe is inserted once less than min_visible_ratio of the reference keyframe's points are in
    view: a 360 deg turn of 12 deg frames needs one at least every 2-3 frames (57 deg field of view)."""
    cfg = SlamConfig()
    cfg.tracking.vo_points = False
    m = run_slam(sequences["rotation"], tmp_path / "out", cfg)
    assert m["states"]["OK"] == m["frames"] and m["keyframes"] >= m["frames"] // 3


def test_a_textured_wall_nine_metres_away_is_tracked(sequences, tmp_path):
    """The only texture in view is 9.3 m ahead: within the camera's 10 m range it initialises and tracks
    the approach; depth cut at 8 m (the old default) leaves nothing to start from."""
    m = run_slam(sequences["far_wall"], tmp_path / "out", SlamConfig())
    # depth at 9 m weighs little (sigma_z = z^2 / (b f) ~ 0.23 m per pixel), so the approach is known to cm
    assert m["states"]["OK"] == m["frames"] >= 12 and m["ate_rmse_m"] < 0.08
    near = SlamConfig()
    near.tracking.max_depth = 8.0
    assert run_slam(sequences["far_wall"], tmp_path / "near", near)["states"]["OK"] == 0


def test_late_initialisation_anchors_the_map_at_the_frame_that_initialises(sequences, tmp_path):
    """The featureless turn played backwards: it starts at a plain white wall (nothing to initialise on)
    and turns to texture; the map is anchored at the ground truth of the frame that initialises it (not
    frame 0's, 60+ deg away), and the frames before it are reported but not scored."""
    from toolkit.slam.tum import SequenceWriter

    seq = sequences["featureless_turn"]
    frames, (_, T) = read_sequence(seq), read_trajectory(seq / "groundtruth.txt")
    writer = SequenceWriter(tmp_path / "backwards", PinholeCamera.from_yaml(seq / "camera.yaml"))
    for k, (f, T_k) in enumerate(zip(frames[::-1], T[::-1], strict=True)):
        writer.add(0.5 * k, *f.load(), T_k)
    m = run_slam(writer.close(), tmp_path / "out", SlamConfig())
    late = m["states"]["NOT_INITIALIZED"]
    assert late >= 2 and m["ate_frames"] == m["frames"] - late
    assert m["ate_origin_rmse_m"] < 0.02 and m["ate_ok_frames"] >= m["frames"] - late - 1


def _track_with_odometry(seq, indices: list[int], cfg: SlamConfig, slam_out: list | None = None) -> list[str]:
    """Nav-SLAM over the frames ``indices`` of a sequence with the ground-truth motion between them as the
    motion prior (what the navigation loop gives it from the commanded actions); the tracking states (and the
    NavSLAM appended to ``slam_out``)."""
    from toolkit.se3 import inv
    from toolkit.slam.system import NavSLAM

    frames, (_, T) = read_sequence(seq), read_trajectory(seq / "groundtruth.txt")
    slam = NavSLAM(PinholeCamera.from_yaml(seq / "camera.yaml"), cfg, T_world_camera0=T[indices[0]])
    states, prev = [], None
    for k in indices:
        rgb, depth = frames[k].load()
        prior = None if prev is None else inv(T[prev]) @ T[k]
        states.append(slam.track(rgb, depth, 0.5 * len(states), prior).state.value)
        prev = k
    if slam_out is not None:
        slam_out.append(slam)
    return states


def test_a_view_that_swaps_to_unmapped_surfaces_is_bridged_by_odometry(sequences):
    """The rotation's frames 0-5, then a 60 deg jump to frame 10 (the 57 deg view shares nothing with frame
    5's), then frames 11-14 (12 deg steps, nothing the map saw). With the motion prior, frame 10's keypoints
    become VO points at its predicted pose and frame 11 tracks on them; without bridging (ORB-SLAM2) frames
    11 and 12 find no mapped point and the track is LOST."""
    indices = [0, 1, 2, 3, 4, 5, 10, 11, 12, 13, 14]
    bridged = _track_with_odometry(sequences["rotation"], indices, SlamConfig())
    plain = SlamConfig()
    plain.tracking.bridge_with_prior = False
    unbridged = _track_with_odometry(sequences["rotation"], indices, plain)
    assert bridged[6] == "RECENTLY_LOST" and bridged[7:] == ["OK"] * 4, bridged
    assert "LOST" in unbridged[6:], unbridged


def test_keyframe_culling_keeps_the_map_of_a_room_revisited_the_size_of_one_visit(sequences):
    """Four turns on the spot (the rotation's frames, four times): every view of the second to fourth
    turns is one the map already has. With culling, keyframes whose points other keyframes all see are
    removed and the map stops growing (37 keyframes after three turns and after four, 28 culled); without,
    it keeps growing (49, then 65), and local BA and loop closing with it. The track is the same."""
    from toolkit.metrics.trajectory import ate

    seq = sequences["rotation"]
    n = len(read_sequence(seq))
    laps = list(range(n)) * 4
    _, T = read_trajectory(seq / "groundtruth.txt")
    runs = {}
    for culling in (True, False):
        cfg, got = SlamConfig(), []
        cfg.keyframes.culling = culling
        states = _track_with_odometry(seq, laps, cfg, got)
        slam = got[0]
        _, est, _ = slam.trajectory()
        runs[culling] = (states, len(slam.map.keyframes), slam.culled_keyframes, ate(est, T[laps], "se3")["rmse"])
    (states, kfs, culled, err), (states_off, kfs_off, _, err_off) = runs[True], runs[False]
    assert states.count("OK") == states_off.count("OK") >= len(laps) - 3
    assert culled > 0 and kfs < 0.7 * kfs_off, (kfs, culled, kfs_off)
    assert err < 0.02 and err_off < 0.02


def test_after_a_loss_a_new_map_starts_on_a_view_never_seen_and_a_loop_merges_it(sequences, tmp_path):
    """The featureless turn turned on past the white wall to a wall never seen, then back to the first one.
    Relocalisation has nothing to find there: with ``new_map_after`` (ORB-SLAM3's Atlas) a new map starts
    within 3 trackable frames, and when the view returns to the first wall a loop merges the two maps; each
    map's frames are accurate on their own and together after the merge. With 0 (ORB-SLAM2) the track stays
    LOST until the first wall comes back into view (relocalised)."""
    seq = sequences["featureless_return"]
    m = run_slam(seq, tmp_path / "atlas", SlamConfig())
    states = [ln.split(",")[1] for ln in (tmp_path / "atlas" / "frames.csv").read_text().splitlines()[1:]]
    first_lost = states.index("LOST")
    assert "OK" in states[first_lost:] and m["maps"] == {"started": 2, "merged": 1}, (states, m["maps"])
    per_map = m["ate_ok_per_map"]
    assert set(per_map) == {"0", "1"} and all(v["rmse_m"] < 0.03 and v["frames"] >= 5 for v in per_map.values())
    assert m["ate_ok_frames_rmse_m"] < 0.05
    cfg = SlamConfig()
    cfg.tracking.new_map_after = 0
    m0 = run_slam(seq, tmp_path / "no-atlas", cfg)
    states0 = [ln.split(",")[1] for ln in (tmp_path / "no-atlas" / "frames.csv").read_text().splitlines()[1:]]
    # without it the whole unseen wall is LOST; only the first wall's return relocalises
    assert m0["maps"] == {"started": 1, "merged": 0} and states0.count("LOST") >= 10 > states.count("LOST")
    assert "OK" in states0[states0.index("LOST") :], "the first wall's return must relocalise the one map"


def test_the_nav_map_in_a_worker_process_is_the_inline_one(sequences, tmp_path):
    """slam.navmap.worker: process takes the nav map off the tracking path and changes nothing: the loop
    sequence (with its closure's rebuild) gives the same trajectory, nav map and octree."""
    inline = run_slam(sequences["loop"], tmp_path / "inline", SlamConfig())
    worker = run_slam(sequences["loop"], tmp_path / "process", SlamConfig(navmap={"worker": "process"}))
    assert inline["loop_closures"] == worker["loop_closures"] >= 1
    for name in ("trajectory.txt", "navmap.npy", "navmap.bt"):
        assert (tmp_path / "inline" / name).read_bytes() == (tmp_path / "process" / name).read_bytes(), name


def test_bundle_adjustment_in_a_worker_process_is_deterministic_and_agrees_with_inline(sequences, tmp_path):
    """slam.ba.worker: process solves each keyframe's bundle adjustment beside the next frames and writes it in
    at fixed points (the next keyframe, a loop correction, the end): two runs give the same bytes, whatever the
    timing; against inline the frames differ only by tracking before their keyframe's adjustment (a frame that
    becomes a keyframe is refined again on the adjusted map first: without that, 2.7 cm off inline here)."""
    seq = sequences["rotation"]
    cfg = SlamConfig(ba={"worker": "process"})
    a, b = run_slam(seq, tmp_path / "a", cfg), run_slam(seq, tmp_path / "b", cfg)
    assert a["states"] == b["states"] and a["local_ba"] == b["local_ba"]
    inline = run_slam(seq, tmp_path / "inline", SlamConfig())
    assert (tmp_path / "a" / "trajectory.txt").read_bytes() == (tmp_path / "b" / "trajectory.txt").read_bytes()
    assert a["ba_worker"] == "process" and inline["ba_worker"] == "inline"
    assert a["local_ba"]["runs"] >= 5 and a["states"] == inline["states"]
    _, Ta = read_trajectory(tmp_path / "a" / "trajectory.txt")
    _, Ti = read_trajectory(tmp_path / "inline" / "trajectory.txt")
    assert np.abs(Ta[:, :3, 3] - Ti[:, :3, 3]).max() < 0.005  # measured 1.3 mm at most
    assert a["ate_rmse_m"] < 0.01 and abs(a["ate_rmse_m"] - inline["ate_rmse_m"]) < 0.002  # 0.49 / 0.48 cm


def test_bundle_adjustment_never_waited_for_agrees_with_the_deterministic_worker(sequences, tmp_path, monkeypatch):
    """slam.ba.worker: async (ORB-SLAM's local-mapping timing): an adjustment is written in at the first frame after
    the worker solved it, and the keyframes made while it was busy join the next window. Here the worker is made to
    look busy for two polls after each submission, so keyframes are deferred whatever the machine's speed: the same
    tracking states as the deterministic worker, its frames a median 1 mm from it (measured 0.7 mm; one frame tracked
    on a map three frames stale 1.7 cm), its ATE within 2 mm (0.60 against 0.49 cm), less waiting."""
    from toolkit.slam.ba_worker import BAProcess

    polls = {"n": 0}
    ready, submit = BAProcess.ready, BAProcess.submit

    def slow_ready(self):
        polls["n"] += 1
        return polls["n"] > 2 and ready(self)

    def counted_submit(self, problem):
        polls["n"] = 0
        submit(self, problem)

    monkeypatch.setattr(BAProcess, "ready", slow_ready)
    monkeypatch.setattr(BAProcess, "submit", counted_submit)
    seq = sequences["rotation"]
    det = run_slam(seq, tmp_path / "process", SlamConfig(ba={"worker": "process"}))
    asy = run_slam(seq, tmp_path / "async", SlamConfig(ba={"worker": "async"}))
    assert asy["ba_worker"] == "async" and asy["states"] == det["states"]
    assert asy["local_ba"]["deferred"] > 0 and asy["local_ba"]["runs"] >= 3
    assert asy["ms_per_frame"].get("ba_wait", 0.0) < det["ms_per_frame"]["ba_wait"]
    _, Td = read_trajectory(tmp_path / "process" / "trajectory.txt")
    _, Ta = read_trajectory(tmp_path / "async" / "trajectory.txt")
    apart = np.linalg.norm(Ta[:, :3, 3] - Td[:, :3, 3], axis=1)
    assert np.median(apart) < 0.002 and apart.max() < 0.03
    assert asy["ate_rmse_m"] < 0.01 and abs(asy["ate_rmse_m"] - det["ate_rmse_m"]) < 0.002


def test_local_bundle_adjustment_every_second_keyframe_halves_the_runs_and_keeps_the_accuracy(sequences, tmp_path):
    """slam.ba.every: 2 adjusts after every other keyframe (its window of 6 holds the one skipped): half the
    solves, ATE within 2 mm of every keyframe's here (measured 0.48 / 0.50 cm)."""
    seq = sequences["rotation"]
    each = run_slam(seq, tmp_path / "each", SlamConfig())
    second = run_slam(seq, tmp_path / "second", SlamConfig(ba={"every": 2}))
    assert second["states"] == each["states"] and second["keyframes"] == each["keyframes"]
    assert abs(second["local_ba"]["runs"] - each["local_ba"]["runs"] / 2) <= 1
    assert second["ate_rmse_m"] < 0.01 and abs(second["ate_rmse_m"] - each["ate_rmse_m"]) < 0.002


def test_the_loop_gate_turns_candidates_away_and_keeps_the_trajectory(sequences, tmp_path):
    """slam.loop.gate_matches: a candidate whose own keyframe gives fewer ratio matches is not matched against its
    local map; on the loop the same loop closes and the trajectory is the same, byte for byte."""
    seq = sequences["loop"]
    plain = run_slam(seq, tmp_path / "plain", SlamConfig())
    gated = run_slam(seq, tmp_path / "gated", SlamConfig(loop={"gate_matches": 20}))
    assert (tmp_path / "plain" / "trajectory.txt").read_bytes() == (tmp_path / "gated" / "trajectory.txt").read_bytes()
    assert gated["loop_closures"] == plain["loop_closures"] >= 1 and plain["loop_gated"] == 0
    assert gated["loop_verifications"] == plain["loop_verifications"] > gated["loop_gated"] > 0


@pytest.mark.parametrize("workers", ["inline", "process", "async"])
def test_bench_slam_prints_each_sequence_with_how_its_stages_ran(sequences, monkeypatch, workers):
    """`safenav bench slam --workers`: inline runs every stage in one thread (the tracking thread's own speed),
    process as `safenav slam` runs (workers, reading ahead); the peer's ratio is left out where it does not run."""
    import argparse

    from toolkit.bench import slam as bench

    monkeypatch.setattr(bench, "_orbslam3_vocabulary", lambda root, args: "not installed (test)")
    root = sequences["far_wall"].parent
    given = ["ba.window=2"] if workers == "inline" else []  # --set: a SLAM value over the offline defaults
    repeat = 2 if workers == "inline" else 1  # --repeat: the run of median FPS, every run's FPS beside it
    args = argparse.Namespace(
        sequences=str(root), names=["far_wall"], vocabulary=None, workers=workers, set=given, repeat=repeat
    )
    r = bench.run(args)
    assert r["ba_worker"] == workers and r["read_ahead"] == (workers != "inline")
    assert r["navmap_worker"] == ("inline" if workers == "inline" else "process")
    e = r["sequences"]["far_wall"]
    assert e["ba_window"] == (2 if given else 3) and r.get("slam_overrides") == (given or None)
    assert e["frames"] == 13 and e["states"]["OK"] == 13 and e["ate_rmse_m"] < 0.06
    assert e["tracking_fps"] > 0 and "fps_over_orbslam3" not in e and r["orbslam3"] == "not installed (test)"
    if workers != "async":  # async waits only where a loop correction or the end needs the map adjusted
        assert ("ba_wait" in e["ms_per_frame"]) == (workers == "process" and e["local_ba"]["runs"] > 0)
    if repeat > 1:
        assert len(e["fps_runs"]) == repeat and e["fps"] in e["fps_runs"]


def test_point_culling_on_the_touched_points_leaves_none_the_whole_map_would_cull(sequences, tmp_path, monkeypatch):
    """Point culling tests only the points whose test may have changed since they last passed (the map's
    ``touched``); after every keyframe no point of the whole map fails the test, as with a scan of it all."""
    from toolkit.slam.system import NavSLAM, fails_culling

    cull, checked = NavSLAM._cull_points, []

    def cull_and_check(self, kf):
        cull(self, kf)
        assert not [pid for pid, p in self.map.points.items() if fails_culling(p, kf.id)]
        checked.append(len(self.map.touched) < len(self.map.points))

    monkeypatch.setattr(NavSLAM, "_cull_points", cull_and_check)
    run_slam(sequences["loop"], tmp_path / "out", SlamConfig())
    assert len(checked) > 20 and sum(checked) > 0.8 * len(checked)

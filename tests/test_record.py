"""Recorded datasets: TUM layout + frames.parquet, manifest and verify, resume after a kill, Ray, reading."""

import contextlib
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import kill_and_check_workers, kill_at_random_points, make_tiny_dataset, temporaries

from toolkit.config import validate_model
from toolkit.record.frames import SCHEMA
from toolkit.record.manifest import verify
from toolkit.record.reader import FrameDataset, RecordedDataset
from toolkit.record.recorder import RecordConfig, record

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_tiny_dataset(tmp_path_factory.mktemp("rec"), max_geodesic=3.0)


def _cfg(dataset, out, **kw) -> dict:
    return {
        "name": "rec",
        "dataset": str(dataset),
        "split": "test",
        "output_dir": str(out),
        "planner": "oracle",
        "slam": True,
        "workers": 1,
        "env": {"max_episode_steps": 12},
        **kw,
    }


@pytest.fixture(scope="module")
def recorded(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("recorded") / "ds"
    record(validate_model(_cfg(dataset, out), RecordConfig))
    return out


def test_episode_folders_are_tum_and_frames_follow_the_schema(recorded):
    from evo.tools import file_interface

    from toolkit.slam.tum import read_sequence

    eps = sorted((recorded / "episodes").iterdir())
    assert len(eps) == 2
    for ep in eps:
        table = pq.read_table(ep / "frames.parquet")
        assert table.schema.remove_metadata().equals(SCHEMA)
        info = json.loads((ep / "episode.json").read_text())
        assert info["frames"] == table.num_rows == len(read_sequence(ep))
        points = np.load(ep / "map_points.npy")  # Nav-SLAM's map points, map frame
        assert points.dtype == np.float32 and points.shape[1] == 3 and len(points) > 50
        assert np.abs(points[:, 2]).max() < 5  # an apartment: metres, not pixels
        assert info["outcome"]["outcome"] in {"success", "collision", "tracking_failure", "timeout"}
        # and it agrees with the run: the step limit (12), and only it, makes a timeout
        assert (info["outcome"]["outcome"] == "timeout") == (info["outcome"]["steps"] == 12), info["outcome"]
        gt = file_interface.read_tum_trajectory_file(str(ep / "groundtruth.txt"))
        est = file_interface.read_tum_trajectory_file(str(ep / "estimated.txt"))
        assert gt.num_poses == est.num_poses == table.num_rows
        frames = table.to_pandas()
        assert (frames["n_features"] > 0).all() and set(frames["tracking_state"]) <= {
            "NOT_INITIALIZED",
            "OK",
            "RECENTLY_LOST",
            "LOST",
        }
        assert frames["action"].iloc[-1] == -1 and (frames["action"].iloc[:-1] >= 0).all()
        assert np.allclose(frames[["gt_tx", "gt_ty", "gt_tz"]].to_numpy(), gt.positions_xyz)
        assert (ep / "navmap.npy").is_file() and (ep / "navmap.yaml").is_file()
        # the world-frame estimate needs no alignment: evo's unaligned APE is the SLAM's error (cm)
        from evo.core import metrics, sync

        world = file_interface.read_tum_trajectory_file(str(ep / "estimated_world.txt"))
        ref, est_w = sync.associate_trajectories(gt, world)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((ref, est_w))
        unaligned = ape.get_statistic(metrics.StatisticsType.rmse)
        assert unaligned < 0.05, unaligned
        assert info["ate"]["origin_rmse_m"] == pytest.approx(unaligned, abs=1e-4)
        assert info["ate"]["rmse_m"] <= info["ate"]["origin_rmse_m"] + 1e-6
        assert info["ate"]["frames"] == table.num_rows and 0 < info["ate"]["ok_frames"] <= table.num_rows
    card = (recorded / "README.md").read_text()
    assert card.count("![") == 2 and "Trajectory error (ATE RMSE" in card


def test_verify_detects_a_flipped_byte_and_a_missing_file(recorded, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(recorded, copy)
    assert verify(copy) == []
    png = sorted((copy / "episodes").glob("*/rgb/*.png"))[3]
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0x01
    png.write_bytes(bytes(data))
    (sorted((copy / "episodes").glob("*/depth.txt"))[0]).unlink()
    problems = verify(copy)
    assert any("corrupt" in p and png.name in p for p in problems)
    assert any(p.startswith("missing:") and p.endswith("depth.txt") for p in problems)
    assert "manifest.json is missing" in verify(tmp_path / "nothing")[0]


def test_resume_after_a_kill_mid_episode_loses_and_duplicates_nothing(dataset, recorded, tmp_path):
    out = tmp_path / "killed"
    cfg_path = tmp_path / "rec.yaml"
    cfg_path.write_text(yaml.safe_dump(_cfg(dataset, out, workers=2)))  # one episode per worker
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "toolkit.cli", "record", str(cfg_path)], stdout=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline:  # kill once an episode is half written
        partial = list((out / "episodes").glob(".partial-*/rgb/*.png")) if (out / "episodes").exists() else []
        if len(partial) >= 4:
            break
        time.sleep(0.2)
    half = time.monotonic() - t0
    kill_and_check_workers(proc)
    assert not (out / "manifest.json").exists()
    # then killed again at random points (up to start-up and about an episode's time)
    kills = kill_at_random_points(["record", str(cfg_path)], 5, 2, (0.5, 2.0 * half))
    result = record(validate_model(_cfg(dataset, out, workers=2), RecordConfig))  # at once, as a user would
    assert not list((out / "episodes").glob(".partial-*")) and not temporaries(out)
    assert result["episodes"] == 2 and result["recorded_now"] + result["skipped_done"] == 2, kills
    a = json.loads((recorded / "manifest.json").read_text())
    b = json.loads((out / "manifest.json").read_text())
    for m in (a, b):  # what legitimately differs between the two runs: where and how long
        m.pop("run")
        m["config"].pop("output_dir")
    assert a == b, f"after the kills {kills}"  # same files, same bytes: nothing lost or duplicated


def test_ray_executor_records_the_same_data(dataset, recorded, tmp_path):
    pytest.importorskip("ray")
    import ray

    out = tmp_path / "ray"
    try:
        record(validate_model(_cfg(dataset, out, executor="ray"), RecordConfig))
    finally:
        ray.shutdown()  # no Ray processes left behind for the rest of the session
    a = json.loads((recorded / "manifest.json").read_text())["files"]
    b = json.loads((out / "manifest.json").read_text())["files"]
    assert a == b


def test_reading_api_and_torch_dataset(recorded):
    ds = RecordedDataset(recorded)
    ep = ds.episodes[0]
    assert ep.rgb(0).shape == (480, 640, 3) and ep.depth(0).dtype == np.float32
    assert 0.1 < float(np.median(ep.depth(0)[ep.depth(0) > 0])) < 10
    frames = FrameDataset(ds, fields=("rgb", "depth", "n_features"))
    item = frames[len(frames) - 1]
    assert item["rgb"].shape == (3, 480, 640) and item["depth"].shape == (1, 480, 640)
    assert len(frames) == len(ds.frames())
    from toolkit.errors import DataError

    with pytest.raises(DataError, match="unknown frame fields"):
        FrameDataset(ds, fields=("rgb", "nope"))


def test_view_saves_a_rerun_recording(recorded, tmp_path):
    from toolkit.viz.view import view

    msg = view(recorded, save=tmp_path / "ep.rrd")
    assert (tmp_path / "ep.rrd").stat().st_size > 10_000 and "wrote" in msg
    assert Path(tmp_path / "ep.rrd").read_bytes()[:4] == b"RRF2"
    # what the file holds, as Rerun's own CLI reads it: rows per entity over all chunks
    out = subprocess.run(
        [str(Path(sys.executable).parent / "rerun"), "rrd", "print", str(tmp_path / "ep.rrd")],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    rows: dict[str, int] = {}
    for n, entity in re.findall(r"with (\d+) rows .*? - (/\S+) - ", out):
        rows[entity] = rows.get(entity, 0) + int(n)
    episode = sorted((recorded / "episodes").iterdir())[0]
    frames = pq.read_table(episode / "frames.parquet").num_rows
    # the estimated camera and its trajectory so far, the depth points and the images: one row a frame
    for entity in ("/world/estimate_camera", "/world/estimate", "/world/points", "/camera/rgb", "/map/robot"):
        assert rows.get(entity) == frames, (entity, rows.get(entity), frames)
    assert 2 <= rows["/map"] <= frames  # the nav map as it grows (every 5 frames, then the final map)
    assert rows["/map/path"] == rows["/map"]  # the A* path replanned on each of those maps
    assert rows["/world/ground_truth"] == 1  # static
    assert rows["/world/map_points"] == 1  # Nav-SLAM's 3D map points at the end of the episode (static)


def test_docs_list_every_frames_column():
    from toolkit.record.frames import COLUMNS

    doc = (Path(__file__).parents[1] / "docs" / "datasets.md").read_text()
    assert all(f"`{name}`" in doc for name, _, _ in COLUMNS)


def test_verify_refuses_manifest_entries_outside_the_dataset_and_malformed_manifests(recorded, tmp_path):
    import json
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(recorded, copy)
    (tmp_path / "secret").write_text("not yours")
    m = json.loads((copy / "manifest.json").read_text())
    m["files"]["../secret"] = "0" * 64
    m["episodes"].append("../../etc")
    (copy / "manifest.json").write_text(json.dumps(m))
    problems = verify(copy)
    assert "outside the dataset (refused, not read): ../secret" in problems
    assert any("episode name outside the dataset" in p for p in problems)
    # an interrupted writer's leftovers are problems, not a clean dataset
    clean = tmp_path / "clean"
    shutil.copytree(recorded, clean)
    assert verify(clean) == []
    (clean / "episodes" / ".partial-x-0").mkdir()
    (clean / "episodes" / ".partial-x-0" / "frames.parquet").write_bytes(b"half")
    (clean / ".README.md.tmp-abc123").write_text("half")
    problems = verify(clean)
    assert "partial episode (an interrupted recording): episodes/.partial-x-0" in problems
    assert "temporary file of an interrupted write: .README.md.tmp-abc123" in problems
    assert any("rerun the same `safenav record`" in p for p in problems)
    for bad in (b"\xff\xfe binary", b"[1, 2]", json.dumps({"format": m["format"]}).encode()):
        (copy / "manifest.json").write_bytes(bad)
        [problem] = verify(copy)
        assert "manifest" in problem or "JSON" in problem


def test_episodes_per_scene_takes_the_first_episodes_of_every_apartment(dataset, tmp_path):
    from toolkit.episodes.dataset import load_split
    from toolkit.record.recorder import _jobs, prepared

    episodes, _ = load_split(dataset, "test")
    cfg = prepared(validate_model(_cfg(dataset, tmp_path / "x", episodes_per_scene=1), RecordConfig))
    jobs, done = _jobs(cfg, tmp_path / "x")
    assert done == 0 and [e["episode_id"] for _, eps in jobs for e in eps] == [episodes[0].episode_id]


def test_skip_per_scene_records_the_episodes_a_first_recording_left_out(dataset, tmp_path):
    from toolkit.episodes.dataset import load_split
    from toolkit.episodes.episode import group_by_scene
    from toolkit.record.recorder import _jobs, prepared

    by_scene = group_by_scene(load_split(dataset, "test")[0])
    cfg = _cfg(dataset, tmp_path / "x", skip_per_scene=1, episodes_per_scene=1)
    jobs, _ = _jobs(prepared(validate_model(cfg, RecordConfig)), tmp_path / "x")
    assert [e["episode_id"] for _, eps in jobs for e in eps] == [eps[1].episode_id for eps in by_scene.values()]
    jobs, _ = _jobs(
        prepared(validate_model(_cfg(dataset, tmp_path / "y", skip_per_scene=1), RecordConfig)), tmp_path / "y"
    )
    assert [e["episode_id"] for _, eps in jobs for e in eps] == [
        e.episode_id for eps in by_scene.values() for e in eps[1:]
    ]


def test_scenes_keeps_only_those_apartments_and_names_an_unknown_one(dataset, tmp_path):
    from toolkit.episodes.dataset import load_split
    from toolkit.errors import ConfigError
    from toolkit.record.recorder import _jobs, prepared

    episodes, scenes = load_split(dataset, "test")
    scene = sorted(scenes)[0]
    cfg = prepared(validate_model(_cfg(dataset, tmp_path / "x", scenes=[scene]), RecordConfig))
    jobs, _ = _jobs(cfg, tmp_path / "x")
    picked = [e["episode_id"] for _, eps in jobs for e in eps]
    assert picked == [e.episode_id for e in episodes if e.scene_id == scene] and picked
    cfg = prepared(validate_model(_cfg(dataset, tmp_path / "y", scenes=["test_999"]), RecordConfig))
    with pytest.raises(ConfigError, match="test_999.*generate them first"):
        _jobs(cfg, tmp_path / "y")


@pytest.mark.parametrize(
    "frames, info, says",
    [
        (b"garbage", b'{"outcome": {}}', "not a readable parquet file"),
        (None, b'{"outcome": {}}', "not a frames table"),
        ("ok", b"{trunc", "not valid JSON"),
        ("ok", b"[1, 2]", "no outcome object"),
        ("ok", b"\xff\xfe", "not valid JSON"),
    ],
)
def test_a_damaged_or_foreign_episode_folder_is_one_clear_error(tmp_path, frames, info, says):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from toolkit.errors import DataError
    from toolkit.record.reader import RecordedEpisode
    from toolkit.viz.view import view

    folder = tmp_path / "ep"
    folder.mkdir()
    if frames is None:  # a parquet file of another schema
        pq.write_table(pa.table({"a": [1, 2]}), folder / "frames.parquet")
    elif frames == "ok":
        pq.write_table(pa.table({"frame": [0], "timestamp": [0.0]}), folder / "frames.parquet")
    else:
        (folder / "frames.parquet").write_bytes(frames)
    (folder / "episode.json").write_bytes(info)
    ep = RecordedEpisode(folder)
    with pytest.raises(DataError, match=says):
        ep.frames if frames != "ok" else ep.info  # noqa: B018 (reading is the test)
    with pytest.raises(DataError, match=says):
        view(folder, save=tmp_path / "x.rrd")


def test_view_serves_a_recording_in_the_web_viewer_and_never_writes_into_a_dataset(tmp_path, monkeypatch):
    import subprocess
    import sys
    import time
    import urllib.request

    import rerun as rr

    from toolkit.errors import DataError
    from toolkit.viz.view import stop_group, view

    rrd = tmp_path / "run.rrd"
    rec = rr.RecordingStream("safenav-test")
    rec.save(str(rrd))
    rec.log("world/points", rr.Points3D([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    rec.flush()
    del rec
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(DataError, match="--web"):
        view(rrd)  # no display: says what to do, opens nothing
    with pytest.raises(DataError, match="port in 1-65534"):
        view(rrd, web=65535)  # its data port would not exist
    folder = tmp_path / "ds" / "episodes" / "e"
    folder.mkdir(parents=True)
    (folder / "frames.parquet").write_bytes(b"")
    with pytest.raises(DataError, match="--save FILE.rrd.*--web"):
        view(tmp_path / "ds")
    assert sorted(p.name for p in folder.iterdir()) == ["frames.parquet"]  # nothing written into the dataset
    cmd = [sys.executable, "-m", "toolkit.cli", "view", str(rrd), "--web", "--port", "9137"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        page, t0 = b"", time.time()
        while not page and time.time() - t0 < 60:
            try:
                page = urllib.request.urlopen("http://127.0.0.1:9137", timeout=2).read()
            except OSError:
                time.sleep(0.5)
        assert b"Rerun" in page and b"<html" in page.lower()
    finally:
        stop_group(proc)
    assert b"serving" in proc.stdout.read()


@pytest.mark.skipif(shutil.which("chromium") is None, reason="`make test` installs Debian's chromium")
def test_headless_chromium_shows_a_served_episode_in_rerun_s_web_viewer(recorded, tmp_path):
    """`safenav view DATASET --web` as a user runs it, the printed page opened in headless Chromium: the
    viewer must connect to the served recording and paint its entities - the ORB keypoints over the RGB
    image (orange points) and the robot on the nav map (a blue dot). The viewer draws everything, text
    included, into one WebGL canvas, so the entities are found by their colours in the screenshot, and their
    paths in what the served data port sends."""
    sys.path.insert(0, str(Path(__file__).parent / "helpers"))
    from chromium import screenshot_when

    from toolkit.viz.view import stop_group, web_url

    def pixels_near(image: np.ndarray, rgb: tuple[int, int, int]) -> int:
        return int((np.abs(image.astype(int) - rgb).sum(-1) < 30).sum())

    def shows_the_episode(image: np.ndarray) -> bool:
        return pixels_near(image, (255, 80, 0)) >= 100 and pixels_near(image, (0, 120, 255)) >= 30

    port = 9152
    cmd = [sys.executable, "-m", "toolkit.cli", "view", str(recorded), "--web", "--port", str(port)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        printed = []  # progress lines of building the recording come first, then the page
        while len(printed) < 20 and not (printed and web_url(port) in printed[-1]):
            printed.append(proc.stdout.readline())
        assert web_url(port) in printed[-1], printed  # the page it prints is the page that shows the run
        image = screenshot_when(web_url(port), shows_the_episode, seconds=240)
        # the entity paths of what the page's data server sends: a second client (Rerun's own `download`,
        # which streams until stopped) saves the stream, and Rerun's CLI lists its entities
        data_url = f"rerun+http://127.0.0.1:{port + 1}/proxy"
        rerun_cli = str(Path(sys.executable).parent / "rerun")
        with contextlib.suppress(subprocess.TimeoutExpired):
            subprocess.run([rerun_cli, "download", data_url, "-o", str(tmp_path)], capture_output=True, timeout=30)
    finally:
        stop_group(proc)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 500  # a rendered viewer, not a blank page
    [served] = tmp_path.glob("*.rrd")
    printed = subprocess.run([rerun_cli, "rrd", "print", str(served)], capture_output=True, text=True, timeout=120)
    entities = set(re.findall(r" - (/\S+) - ", printed.stdout))
    for entity in ("/camera/rgb", "/camera/rgb/keypoints", "/map", "/map/robot", "/map/path", "/world/estimate"):
        assert entity in entities, (entity, sorted(entities))


def test_the_readmes_python_snippets_run_as_written(dataset, recorded):
    """Every ```python block of README.md, executed with the demo paths pointing at this module's tiny
    dataset and recording (same layout, generated here) and the shipped checkpoint."""
    import re

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert len(blocks) >= 2
    for code in blocks:
        code = code.replace('"data/record-demo"', repr(str(recorded))).replace('"data/demo"', repr(str(dataset)))
        code = code.replace('"train")', '"test")')  # the tiny dataset has one split
        namespace: dict = {}
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 (the documentation is the test)
    assert len(namespace["frames"]) > 0 and next(iter(namespace["loader"]))["rgb"].shape[0] >= 1


def test_near_obstacle_starts_record_episodes_that_begin_at_an_obstacle(dataset, tmp_path):
    from toolkit.episodes.dataset import load_split

    source = {e.episode_id: e for e in load_split(dataset, "test")[0]}
    out = tmp_path / "near"
    kw = {
        "near_obstacle_starts": {"gap_m": [0.03, 0.12], "facing_deg": 20},
        "slam": False,
        "env": {"max_episode_steps": 3},
    }
    summary = record(validate_model(_cfg(dataset, out, **kw), RecordConfig))
    assert summary["episodes"] == len(source)
    for ep in RecordedDataset(out).episodes:
        assert ep.id.removesuffix("-near") in source
        # the camera sits 0.15 m ahead of the centre: a gap of at most 0.12 m, faced within 20 deg, is near
        assert ep.frames.iloc[0]["depth_min"] < 0.35, ep.id

"""`safenav export habitat`: habitat-lab's PointNav-v1 layout, y-up, with scene meshes, read back by
habitat-lab's own ``PointNavDatasetV1``."""

from __future__ import annotations

import gzip
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_tiny_dataset

from toolkit.episodes.dataset import load_split
from toolkit.habitat_export import export_habitat, to_habitat_rotation
from toolkit.scenes.spec import SceneSpec

HABITAT_LAB = "habitat-lab==0.3.320260507"
HABITAT_VENV = Path.home() / ".cache" / "safenav" / "habitat-venv"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("habitat")
    dataset = make_tiny_dataset(root, episodes=2, scenes=2)
    summary = export_habitat(dataset, root / "out")
    return dataset, root / "out", summary


def _doc(path: Path) -> dict:
    with gzip.open(path, "rt") as f:
        return json.load(f)


def test_the_layout_is_habitats_and_the_episodes_are_y_up(exported):
    dataset, out, summary = exported
    episodes, scenes = load_split(dataset, "test")
    assert summary["splits"] == {"test": {"episodes": 4, "scenes": 2}} and summary["meshes"] == 2
    split = out / "datasets" / "pointnav" / "tiny" / "v1" / "test"
    assert _doc(split / "test.json.gz") == {"episodes": []}  # content/ holds them: listed once
    exported_eps = {e["episode_id"]: e for s in scenes for e in _doc(split / "content" / f"{s}.json.gz")["episodes"]}
    assert sorted(exported_eps) == sorted(e.episode_id for e in episodes)
    for ep in episodes:
        h = exported_eps[ep.episode_id]
        x, y, z = ep.start_position
        assert h["start_position"] == pytest.approx([x, z, -y], abs=1e-6)
        assert h["scene_id"] == f"data/scene_datasets/tiny/{ep.scene_id}.glb"
        # habitat's agent looks along -z: rotated by start_rotation it must look along the episode's heading
        qx, qy, qz, qw = h["start_rotation"]
        phi = 2 * math.atan2(qy, qw)
        forward = np.array([-math.sin(phi), 0.0, -math.cos(phi)])  # R_y(phi) @ (0, 0, -1)
        yaw = ep.start_yaw
        assert forward == pytest.approx([math.cos(yaw), 0.0, -math.sin(yaw)], abs=1e-6)
        assert h["goals"][0]["position"] == pytest.approx([ep.goal.position[0], 0.0, -ep.goal.position[1]], abs=1e-6)
    assert to_habitat_rotation(math.pi / 2) == pytest.approx([0.0, 0.0, 0.0, 1.0])  # facing +y: identity


def test_the_scene_meshes_are_the_rendered_boxes_y_up_and_textured(exported):
    import trimesh

    dataset, out, _ = exported
    _, scenes = load_split(dataset, "test")
    for scene_id, path in scenes.items():
        spec = SceneSpec.load(path)
        mesh = trimesh.load(out / "scene_datasets" / "tiny" / f"{scene_id}.glb")
        corners = []
        for b in spec.boxes:
            c, h = np.array(b.center), np.array(b.half_size)
            r = max(h[0], h[1]) * math.sqrt(2)  # a yawed box reaches at most this far in x / y
            corners += [c - [r, r, h[2]], c + [r, r, h[2]]]
        lo, hi = np.min(corners, 0), np.max(corners, 0)
        (x0, y0, z0), (x1, y1, z1) = mesh.bounds
        assert y0 == pytest.approx(lo[2], abs=1e-3) and y1 == pytest.approx(hi[2], abs=1e-3)  # heights on +y
        assert lo[0] - 1e-3 <= x0 and x1 <= hi[0] + 1e-3 and -hi[1] - 1e-3 <= z0 and z1 <= -lo[1] + 1e-3
        textured = [g for g in mesh.geometry.values() if getattr(g.visual.material, "baseColorTexture", None)]
        assert len(textured) >= 1 and len(mesh.geometry) == len({b.material for b in spec.boxes})


def test_a_folder_that_is_not_a_dataset_names_the_fix(tmp_path):
    from toolkit.errors import DataError

    with pytest.raises(DataError, match="not a generated dataset.*safenav generate"):
        export_habitat(tmp_path, tmp_path / "out")


def _habitat_python() -> Path:
    """habitat-lab with its pinned dependencies (numpy 1.26, gym 0.22) in a venv of its own, made once."""
    python = HABITAT_VENV / "bin" / "python"
    if not python.is_file():
        subprocess.run([sys.executable, "-m", "venv", str(HABITAT_VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", HABITAT_LAB], check=True, timeout=900)
    return python


@pytest.mark.slow
def test_habitat_labs_own_loader_reads_every_episode_once_and_filters_by_scene(exported):
    dataset, out, _ = exported
    episodes, scenes = load_split(dataset, "test")
    data_path = str(out / "datasets" / "pointnav" / "tiny" / "v1" / "{split}" / "{split}.json.gz")
    helper = Path(__file__).parent / "helpers" / "habitat_load.py"

    def load(*scene_filter: str) -> dict:
        cmd = [str(_habitat_python()), str(helper), data_path, "test", str(out / "scene_datasets"), *scene_filter]
        return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=300).stdout)

    every = load()
    ids = [e["episode_id"] for e in every["episodes"]]
    assert sorted(ids) == sorted(e.episode_id for e in episodes)  # each once
    for e in every["episodes"]:
        assert Path(e["scene_id"]).is_file()  # resolved against scenes_dir: the mesh habitat-sim loads
    first = sorted(scenes)[0]
    only = load(first)
    assert sorted(e["episode_id"] for e in only["episodes"]) == sorted(
        e.episode_id for e in episodes if e.scene_id == first
    )

"""``safenav export habitat DATASET --out DIR``: a generated dataset in habitat-lab's PointNav-v1 layout.

habitat-lab's ``PointNavDatasetV1`` reads ``{split}.json.gz`` and, when a ``content/`` folder sits beside
it, one ``content/{scene}.json.gz`` per scene (its ``content_scenes`` filter picks the files); the
top-level file then holds no episodes (``{"episodes": []}``), else every episode is loaded twice. It
is y-up (x right, y up, z backwards: an agent looks along -z), and episodes name their scene by a
mesh path under ``data/scene_datasets/``. So the export writes::

    DIR/datasets/pointnav/<name>/v1/<split>/<split>.json.gz            {"episodes": []}
    DIR/datasets/pointnav/<name>/v1/<split>/content/<scene>.json.gz    the scene's episodes, y-up
    DIR/scene_datasets/<name>/<scene>.glb                              the scene's boxes, textured

Positions map (x, y, z) -> (x, z, -y); a heading yaw about +z becomes a rotation about +y by
yaw - 90 deg (habitat's agent faces -z at identity). The meshes are the renderer's own (the same
faces, UVs and textures as :func:`toolkit.sim.builder.material_mesh`), y-up as glTF is, so
habitat-sim loads them as the stage of each episode.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from toolkit.episodes.dataset import SPLITS, load_split
from toolkit.episodes.episode import PointNavEpisode, group_by_scene
from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes, gzip_bytes
from toolkit.progress import progress
from toolkit.scenes.spec import SceneSpec

SCENE_PREFIX = "data/scene_datasets/"  # habitat-lab strips it and joins the rest to its scenes_dir

# z-up world -> habitat's y-up world
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def to_habitat_position(p) -> list[float]:
    """A z-up position (x, y, z) in habitat's y-up frame."""
    return [round(float(v), 6) for v in Z_UP_TO_Y_UP @ np.asarray(p, float)]


def to_habitat_rotation(yaw: float) -> list[float]:
    """The agent rotation [x, y, z, w] for a z-up heading ``yaw`` (0 = facing +x)."""
    phi = yaw - math.pi / 2
    return [0.0, round(math.sin(phi / 2), 9), 0.0, round(math.cos(phi / 2), 9)]


def habitat_episode(ep: PointNavEpisode, name: str) -> dict:
    """One episode as habitat-lab's ``NavigationEpisode`` JSON."""
    return {
        "episode_id": ep.episode_id,
        "scene_id": f"{SCENE_PREFIX}{name}/{ep.scene_id}.glb",
        "start_position": to_habitat_position(ep.start_position),
        "start_rotation": to_habitat_rotation(ep.start_yaw),
        "info": {
            "geodesic_distance": ep.info.geodesic_distance,
            "euclidean_distance": ep.info.euclidean_distance,
        },
        "goals": [{"position": to_habitat_position(g.position), "radius": g.radius} for g in ep.goals],
        "shortest_paths": None,
        "start_room": None,
    }


def scene_glb(spec: SceneSpec) -> bytes:
    """The scene's boxes as one binary glTF, y-up, a textured (or plain) material per scene material."""
    import trimesh
    from PIL import Image

    from toolkit.scenes.textures import load_texture
    from toolkit.sim.builder import material_mesh

    by_material: dict[str, list] = {}
    for box in spec.boxes:
        by_material.setdefault(box.material, []).append(box)
    scene = trimesh.Scene()
    for name in sorted(by_material):
        material = spec.material(name)
        vertices, triangles, normals, uvs = material_mesh(by_material[name], material)
        colour = [*(int(round(255 * c)) for c in material.color), 255]
        image = Image.fromarray(load_texture(material.texture)) if material.texture is not None else None
        pbr = trimesh.visual.material.PBRMaterial(
            name=name,
            baseColorFactor=colour,
            baseColorTexture=image,
            roughnessFactor=material.roughness,
            metallicFactor=0.0,
        )
        mesh = trimesh.Trimesh(
            vertices=np.asarray(vertices, float) @ Z_UP_TO_Y_UP.T,
            faces=np.asarray(triangles, np.int64),
            vertex_normals=np.asarray(normals, float) @ Z_UP_TO_Y_UP.T,
            visual=trimesh.visual.TextureVisuals(uv=np.asarray(uvs, float), material=pbr),
            process=False,
        )
        scene.add_geometry(mesh, geom_name=name)
    buf = io.BytesIO()
    scene.export(buf, file_type="glb")
    return buf.getvalue()


def export_habitat(dataset_dir: str | Path, out: str | Path, name: str | None = None) -> dict:
    """Write the habitat-lab layout of every split of a generated dataset; returns counts per split."""
    dataset_dir, out = Path(dataset_dir), Path(out)
    if not (dataset_dir / "dataset.json").is_file():
        raise DataError(f"{dataset_dir} is not a generated dataset (no dataset.json); make one with `safenav generate`")
    if name is None:
        try:
            name = json.loads((dataset_dir / "dataset.json").read_text())["config"]["name"]
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(
                f"{dataset_dir}/dataset.json is unreadable ({exc}); regenerate with `safenav generate`"
            ) from exc
    summary: dict[str, dict] = {}
    meshes: dict[str, Path] = {}
    splits = [s for s in SPLITS if (dataset_dir / "episodes" / s / f"{s}.json.gz").is_file()]
    loaded = {s: load_split(dataset_dir, s) for s in splits}
    n_scenes = len({e.scene_id for episodes, _ in loaded.values() for e in episodes})
    with progress() as bar:
        task = bar.add_task(f"exporting {name} for habitat-lab (scenes)", total=n_scenes)
        for split, (episodes, scenes) in loaded.items():
            root = out / "datasets" / "pointnav" / name / "v1" / split
            for scene_id, eps in group_by_scene(episodes).items():
                doc = {"episodes": [habitat_episode(e, name) for e in eps]}
                atomic_write_bytes(root / "content" / f"{scene_id}.json.gz", _gz_json(doc))
                if scene_id not in meshes:  # about 13 s a scene
                    glb = out / "scene_datasets" / name / f"{scene_id}.glb"
                    atomic_write_bytes(glb, scene_glb(SceneSpec.load(scenes[scene_id])))
                    meshes[scene_id] = glb
                    bar.advance(task)
            atomic_write_bytes(root / f"{split}.json.gz", _gz_json({"episodes": []}))
            summary[split] = {"episodes": len(episodes), "scenes": len(group_by_scene(episodes))}
    if not summary:
        raise DataError(f"{dataset_dir} has no episode splits yet; run `safenav generate` to the end first")
    return {"out": str(out), "name": name, "splits": summary, "meshes": len(meshes)}


def _gz_json(doc: dict) -> bytes:
    return gzip_bytes(json.dumps(doc, sort_keys=True).encode())

"""Build a SceneSpec into a ManiSkill3 / SAPIEN scene.

All boxes that share a material are merged into one static triangle mesh whose UVs are world
coordinates divided by the material's tile size, so a texture repeats at its physical scale along
a whole wall (SAPIEN's box visual would stretch one image over each face) and a scene costs one
draw call per material rather than one per box.
"""

from __future__ import annotations

import math
import zlib
from collections import defaultdict

import numpy as np
import sapien

from toolkit.scenes.spec import Box, Material, SceneSpec
from toolkit.scenes.textures import load_texture

# The six faces of a unit box: (normal axis, sign); corners are listed counter-clockwise seen from outside.
_FACES = [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)]


def box_faces(box: Box) -> list[tuple[np.ndarray, np.ndarray]]:
    """(4 corners in world coordinates, outward normal) for each face of ``box``."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    h = np.asarray(box.half_size)
    centre = np.asarray(box.center)
    faces = []
    for axis, sign in _FACES:
        a, b = [(axis + 1) % 3, (axis + 2) % 3]
        corners = []
        for ua, ub in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = np.zeros(3)
            p[axis], p[a], p[b] = sign * h[axis], ua * h[a], ub * h[b]
            corners.append(p)
        corners = np.array(corners)
        if sign < 0:
            corners = corners[::-1]
        n = np.zeros(3)
        n[axis] = sign
        faces.append((corners @ R.T + centre, R @ n))
    return faces


def _uv_offset(name: str, face: int) -> np.ndarray:
    """A fixed pseudo-random texture offset per face: neighbouring surfaces do not share one tiling phase."""
    h = zlib.crc32(f"{name}/{face}".encode())
    return np.array([(h & 0xFFFF) / 0xFFFF, (h >> 16) / 0xFFFF])


def _face_uv(corners: np.ndarray, normal: np.ndarray, material: Material, offset: np.ndarray) -> np.ndarray:
    if abs(normal[2]) > 0.5:  # floor, ceiling, table tops: world x, y
        u, v = corners[:, 0], corners[:, 1]
    else:  # vertical faces: along the face horizontally, and height (image up = world up)
        tangent = np.array([-normal[1], normal[0], 0.0])
        u, v = corners @ tangent, -corners[:, 2]
    uv = np.stack([u, v], axis=1)
    if material.mapping == "fit":  # the whole image once per face, upright
        span = np.maximum(np.ptp(uv, axis=0), 1e-9)
        return ((uv - uv.min(axis=0)) / span).astype(np.float32)
    return (uv / material.tile_m + offset).astype(np.float32)


def material_mesh(boxes: list[Box], material: Material) -> tuple[np.ndarray, ...]:
    """Merged (vertices, triangles, normals, uvs) of all faces of ``boxes``."""
    verts, norms, uvs, tris = [], [], [], []
    for box in boxes:
        for face, (corners, normal) in enumerate(box_faces(box)):
            base = len(verts) * 4
            verts.append(corners)
            norms.append(np.repeat(normal[None], 4, axis=0))
            uvs.append(_face_uv(corners, normal, material, _uv_offset(box.name, face)))
            tris.append(np.array([[0, 1, 2], [0, 2, 3]]) + base)
    return (
        np.concatenate(verts).astype(np.float32),
        np.concatenate(tris).astype(np.uint32),
        np.concatenate(norms).astype(np.float32),
        np.concatenate(uvs).astype(np.float32),
    )


def render_material(material: Material) -> sapien.render.RenderMaterial:
    """SAPIEN material: plain colour, or an RGBA texture (with mipmaps, repeat addressing) times the tint."""
    m = sapien.render.RenderMaterial(base_color=[*material.color, 1.0], roughness=material.roughness)
    if material.texture is not None:
        rgb = load_texture(material.texture)
        rgba = np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=2)
        levels = max(1, int(math.log2(min(rgba.shape[:2]))) - 2)
        m.base_color_texture = sapien.render.RenderTexture2D(
            np.ascontiguousarray(rgba),
            "R8G8B8A8Unorm",
            mipmap_levels=levels,
            srgb=True,
            address_mode="repeat" if material.mapping == "tile" else "edge",
        )
    return m


def build_scene(scene, spec: SceneSpec) -> None:
    """Add the static geometry and lights of ``spec`` to a ManiSkill scene."""
    by_material: dict[str, list[Box]] = defaultdict(list)
    for box in spec.boxes:
        by_material[box.material].append(box)
    builder = scene.create_actor_builder()
    for name in sorted(by_material):
        material = spec.material(name)
        vertices, triangles, normals, uvs = material_mesh(by_material[name], material)
        # ManiSkill attaches "procedural shapes" to the actor's render component (as its repeated-plane
        # floor does); SAPIEN's builder itself only takes primitives and mesh files.
        builder._procedural_shapes.append(
            sapien.render.RenderShapeTriangleMesh(vertices, triangles, normals, uvs, render_material(material))
        )
    builder.initial_pose = sapien.Pose()
    builder.build_static(name=f"scene_{spec.scene_id}")


def add_lights(scene, spec: SceneSpec) -> None:
    scene.set_ambient_light(list(spec.ambient_light))
    for light in spec.lights:
        scene.add_point_light(list(light.position), list(light.color), shadow=False)

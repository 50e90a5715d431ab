"""``SceneSpec``: a complete, renderer-independent description of one indoor scene.

A scene is a set of boxes (walls, floors, ceiling, furniture parts, posters), each with a
material referenced by name, plus lights and the room layout. The JSON written by
:meth:`SceneSpec.dump` is canonical (sorted keys, rounded floats), so the same generator config
and seed give byte-identical files, and :func:`toolkit.sim.builder.build_scene` rebuilds the
identical SAPIEN scene from it.
"""

from __future__ import annotations

import json
import math
from enum import Enum
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from toolkit.errors import DataError

SCENE_SPEC_VERSION = 1


class Role(str, Enum):
    """What a box is; decides whether it is an obstacle and which featureless knob paints it."""

    WALL = "wall"
    FLOOR = "floor"
    CEILING = "ceiling"
    FURNITURE = "furniture"
    POSTER = "poster"


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Material(_Spec):
    """A surface look: a named texture tiled every ``tile_m`` metres, or a plain colour."""

    name: str
    texture: str | None = Field(None, description="texture name (see toolkit.scenes.textures); None = plain")
    color: tuple[float, float, float] = Field((1.0, 1.0, 1.0), description="RGB in [0, 1]; tints a texture")
    tile_m: float = Field(1.0, gt=0, description="physical size of one texture tile, metres")
    mapping: str = Field(
        "tile",
        pattern="^(tile|fit)$",
        description="'tile': repeat every tile_m in world coordinates; 'fit': once per face",
    )
    roughness: float = Field(0.9, ge=0, le=1)

    @property
    def featureless(self) -> bool:
        """A plain-coloured material gives ORB nothing to detect."""
        return self.texture is None


class Box(_Spec):
    """An oriented box: centre (m), half extents (m), yaw about z (rad)."""

    name: str
    role: Role
    material: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw: float = 0.0

    @property
    def z_range(self) -> tuple[float, float]:
        return self.center[2] - self.half_size[2], self.center[2] + self.half_size[2]


class Light(_Spec):
    """A point light (position in m, colour scaled by intensity)."""

    position: tuple[float, float, float]
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)


class Room(_Spec):
    """An axis-aligned room or corridor, bounds ``(x0, y0, x1, y1)`` on the wall centre lines."""

    name: str
    kind: str = Field(description="'room' or 'corridor'")
    bounds: tuple[float, float, float, float]


class Door(_Spec):
    """A doorway: its centre, width (m) and the axis of the wall it cuts ('x': wall along x)."""

    center: tuple[float, float]
    width: float
    wall_axis: str


class SceneSpec(_Spec):
    """One scene, canonical and self-contained."""

    version: int = SCENE_SPEC_VERSION
    scene_id: str
    seed: int
    generator: dict = Field(default_factory=dict, description="the generator parameters that made it")
    bounds: tuple[float, float, float, float] = Field(description="x0, y0, x1, y1 of the whole scene, m")
    wall_height: float
    rooms: list[Room]
    doors: list[Door] = Field(default_factory=list)
    materials: list[Material]
    boxes: list[Box]
    lights: list[Light]
    ambient_light: tuple[float, float, float] = (0.35, 0.35, 0.35)
    featureless: dict[str, float] = Field(
        default_factory=dict, description="achieved share of plain surface area per role"
    )

    def material(self, name: str) -> Material:
        for m in self.materials:
            if m.name == name:
                return m
        raise DataError(f"scene {self.scene_id}: box refers to unknown material '{name}'")

    def obstacles(self, height: float) -> list[Box]:
        """Boxes that a robot of ``height`` metres standing on the floor can touch."""
        return [
            b
            for b in self.boxes
            if b.role in (Role.WALL, Role.FURNITURE) and b.z_range[0] < height and b.z_range[1] > 0.01
        ]

    def dumps(self) -> str:
        """Canonical JSON text: sorted keys, floats rounded to 0.1 mm, one trailing newline."""
        return json.dumps(_rounded(self.model_dump(mode="json")), sort_keys=True, indent=1) + "\n"

    def dump(self, path: str | Path) -> None:
        from toolkit.io import atomic_write_text

        atomic_write_text(path, self.dumps())

    @classmethod
    def load(cls, path: str | Path) -> SceneSpec:
        path = Path(path)
        if not path.is_file():
            raise DataError(f"scene file not found: {path} (generate scenes with `safenav generate CONFIG`)")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}: corrupt scene JSON ({exc}); regenerate it with `safenav generate`") from exc
        if data.get("version") != SCENE_SPEC_VERSION:
            raise DataError(
                f"{path}: SceneSpec version {data.get('version')} != {SCENE_SPEC_VERSION}; "
                "regenerate the dataset with this toolkit version"
            )
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise DataError(f"{path}: not a valid SceneSpec: {exc}") from exc


def _rounded(obj, digits: int = 4):
    if isinstance(obj, float):
        r = round(obj, digits)
        return 0.0 if r == 0 or math.isnan(r) else r
    if isinstance(obj, dict):
        return {k: _rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_rounded(v, digits) for v in obj]
    return obj

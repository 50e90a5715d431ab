"""Procedural apartments: rooms split by binary space partitioning, corridors, doors, furniture, textures.

What is randomised (all from one seed): the apartment's outline, how it is split into rooms, which
splits become corridors (0.8-1.2 m wide), where the doors are (every split gets one, some get a
second, which creates loops), the furniture in each room (cabinets, shelves, sofas, tables with legs,
chairs, beds, stacked crates), posters on textured walls, and every material. The *featureless*
levels decide which share of the wall, floor and furniture surface is painted a plain colour; they are
inputs, so a dataset can span feature-rich to largely featureless scenes.

Guarantees: the free space (for a robot of ``robot_clearance`` radius plus margin) is one connected
region, so every start can reach every goal; the same config and seed give a byte-identical
:class:`~toolkit.scenes.spec.SceneSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
from pydantic import Field
from scipy import ndimage

from toolkit.config import StrictModel
from toolkit.errors import SafeNavError
from toolkit.scenes.occupancy import OccupancyGrid, box_footprint_aabb, box_footprint_distance
from toolkit.scenes.spec import Box, Door, Light, Material, Role, Room, SceneSpec
from toolkit.scenes.textures import FLOOR_PHOTOS, FURNITURE_PHOTOS, WALL_PHOTOS

Metres100 = Annotated[float, Field(ge=1.0, le=100.0)]  # an apartment side: a 400 m one renders for hours
RoomCount = Annotated[int, Field(ge=1, le=40)]

FURNITURE_KINDS = ("cabinet", "shelf", "sofa", "table", "chair", "bed", "crates")


class ApartmentConfig(StrictModel):
    """Outline, rooms, corridors and doors."""

    size_x: tuple[Metres100, Metres100] = Field((8.0, 12.0), description="apartment extent along x, m (min, max)")
    size_y: tuple[Metres100, Metres100] = Field((6.0, 9.0), description="apartment extent along y, m (min, max)")
    rooms: tuple[RoomCount, RoomCount] = Field((3, 6), description="number of rooms incl. corridors (min, max)")
    min_room_size: float = Field(2.4, gt=1.0, le=50.0, description="smallest room side, m")
    corridor_prob: float = Field(0.5, ge=0, le=1, description="chance that a split becomes a corridor")
    corridor_width: tuple[float, float] = Field((0.8, 1.2), description="corridor width range, m")
    door_width: tuple[float, float] = Field((0.8, 1.0), description="door width range, m")
    extra_door_prob: float = Field(0.3, ge=0, le=1, description="chance of a second door on a split (loops)")
    wall_height: float = Field(2.5, gt=1.0, le=20.0, description="m")
    wall_thickness: float = Field(0.1, gt=0, le=1.0, description="m")
    door_height: float = Field(2.05, gt=0.5, description="m")


class FurnitureConfig(StrictModel):
    """How much furniture, and of which kinds."""

    density: float = Field(0.18, ge=0, le=5.0, description="pieces per square metre of room floor")
    max_per_room: int = Field(6, ge=0, le=100)
    kinds: list[str] = Field(list(FURNITURE_KINDS), description=f"subset of {FURNITURE_KINDS}")
    tries: int = Field(40, ge=1, le=10000, description="placement attempts per piece")


class SceneGenConfig(StrictModel):
    """Everything the apartment generator needs besides the seed and the featureless levels."""

    apartment: ApartmentConfig = ApartmentConfig()
    furniture: FurnitureConfig = FurnitureConfig()
    posters_per_wall: float = Field(0.35, ge=0, le=20.0, description="expected posters per textured wall piece")
    robot_clearance: float = Field(0.23, gt=0, description="radius + margin that must fit everywhere, m")
    grid_resolution: float = Field(0.05, ge=0.01, le=0.5, description="connectivity-check grid, m")
    max_attempts: int = Field(20, ge=1, le=1000, description="layouts tried before giving up")


@dataclass(frozen=True)
class FeaturelessLevels:
    """Share (0-1) of each surface kind painted a plain colour."""

    walls: float = 0.0
    floor: float = 0.0
    furniture: float = 0.0


class GenerationError(SafeNavError):
    """No valid apartment found for this config and seed; relax the config (bigger rooms, fewer pieces)."""


@dataclass
class _Rect:
    x0: float
    y0: float
    x1: float
    y1: float
    kind: str = "room"

    @property
    def w(self) -> float:
        return self.x1 - self.x0

    @property
    def h(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.w * self.h


@dataclass
class _Joint:
    """A partition line between two sides of a split (axis 'x': the line runs along x at y=coord)."""

    axis: str
    coord: float
    lo: float
    hi: float
    side_a: _Rect
    side_b: _Rect
    doors: list[tuple[float, float]] = field(default_factory=list)  # (centre along the line, width)


# --------------------------------------------------------------------------------------------------
# layout
# --------------------------------------------------------------------------------------------------
def _split_layout(cfg: ApartmentConfig, rng: np.random.Generator) -> tuple[list[_Rect], list[_Joint], _Rect]:
    outline = _Rect(0.0, 0.0, float(rng.uniform(*cfg.size_x)), float(rng.uniform(*cfg.size_y)))
    target = int(rng.integers(cfg.rooms[0], cfg.rooms[1] + 1))
    leaves, joints = [outline], []
    m = cfg.min_room_size
    while len(leaves) < target:
        splittable = [r for r in leaves if r.kind == "room" and max(r.w, r.h) >= 2 * m]
        if not splittable:
            break
        rect = max(splittable, key=lambda r: r.area)
        leaves.remove(rect)
        vertical = rect.w >= rect.h  # split across the longer side
        lo, hi = (rect.x0, rect.x1) if vertical else (rect.y0, rect.y1)
        cw = float(rng.uniform(*cfg.corridor_width))
        corridor = len(leaves) + 3 <= target + 1 and hi - lo >= 2 * m + cw and rng.random() < cfg.corridor_prob
        if corridor:
            c = float(rng.uniform(lo + m, hi - m - cw))
            parts = [(lo, c, "room"), (c, c + cw, "corridor"), (c + cw, hi, "room")]
        else:
            c = float(rng.uniform(lo + m, hi - m))
            parts = [(lo, c, "room"), (c, hi, "room")]
        rects = [
            _Rect(a, rect.y0, b, rect.y1, k) if vertical else _Rect(rect.x0, a, rect.x1, b, k) for a, b, k in parts
        ]
        for left, right in zip(rects[:-1], rects[1:], strict=True):
            if vertical:
                joints.append(_Joint("y", left.x1, rect.y0, rect.y1, left, right))
            else:
                joints.append(_Joint("x", left.y1, rect.x0, rect.x1, left, right))
        leaves.extend(rects)
    return leaves, joints, outline


def _touching(leaves: list[_Rect], side: _Rect, joint: _Joint) -> list[tuple[float, float]]:
    """Intervals of the joint line covered by leaves inside ``side`` that have an edge on the line."""
    eps = 1e-6
    out = []
    for r in leaves:
        if r.x0 < side.x0 - eps or r.x1 > side.x1 + eps or r.y0 < side.y0 - eps or r.y1 > side.y1 + eps:
            continue
        if joint.axis == "y" and (abs(r.x0 - joint.coord) < eps or abs(r.x1 - joint.coord) < eps):
            out.append((r.y0, r.y1))
        elif joint.axis == "x" and (abs(r.y0 - joint.coord) < eps or abs(r.y1 - joint.coord) < eps):
            out.append((r.x0, r.x1))
    return out


def _place_doors(leaves: list[_Rect], joints: list[_Joint], cfg: ApartmentConfig, rng: np.random.Generator) -> bool:
    corner = 0.2 + cfg.wall_thickness / 2  # keep a door this far from a wall junction
    for j in joints:
        spans = [
            (max(a0, b0), min(a1, b1))
            for a0, a1 in _touching(leaves, j.side_a, j)
            for b0, b1 in _touching(leaves, j.side_b, j)
        ]
        width = float(rng.uniform(*cfg.door_width))
        spans = [(a, b) for a, b in spans if b - a >= width + 2 * corner]
        if not spans:
            return False
        n_doors = 2 if rng.random() < cfg.extra_door_prob else 1
        for _ in range(n_doors):
            a, b = spans[int(rng.integers(len(spans)))]
            centre = float(rng.uniform(a + corner + width / 2, b - corner - width / 2))
            if all(abs(centre - c) > (width + w) / 2 + 0.5 for c, w in j.doors):
                j.doors.append((centre, width))
    return True


# --------------------------------------------------------------------------------------------------
# materials
# --------------------------------------------------------------------------------------------------
class _MaterialPool:
    """Creates named materials on demand; textured ones drawn from photo and procedural families."""

    def __init__(self) -> None:
        self.materials: dict[str, Material] = {}

    def _add(self, m: Material) -> str:
        self.materials.setdefault(m.name, m)
        return m.name

    def plain(self, kind: str, rng: np.random.Generator) -> str:
        if kind == "wall":
            palette = [
                (0.95, 0.95, 0.93),
                (0.93, 0.91, 0.86),
                (0.86, 0.90, 0.93),
                (0.92, 0.88, 0.90),
                (0.88, 0.93, 0.88),
            ]
        elif kind == "floor":
            palette = [(0.80, 0.78, 0.74), (0.72, 0.74, 0.76), (0.85, 0.83, 0.80)]
        else:
            palette = [(0.97, 0.97, 0.97), (0.85, 0.87, 0.90), (0.90, 0.86, 0.80), (0.80, 0.84, 0.82)]
        i = int(rng.integers(len(palette)))
        return self._add(Material(name=f"plain_{kind}_{i}", texture=None, color=palette[i], roughness=0.95))

    def textured(self, kind: str, rng: np.random.Generator) -> str:
        tint = tuple(float(v) for v in rng.uniform(0.75, 1.0, 3))
        if kind == "wall":
            options = [f"photo/{p}" for p in WALL_PHOTOS] + ["terrazzo/*", "terrazzo/*", "tiles/*"]
        elif kind == "floor":
            options = [f"photo/{p}" for p in FLOOR_PHOTOS] + ["wood/*", "tiles/*", "terrazzo/*"]
        else:
            options = [f"photo/{p}" for p in FURNITURE_PHOTOS] + ["wood/*", "fabric/*", "noise/*"]
        texture = options[int(rng.integers(len(options)))]
        if texture.endswith("*"):
            texture = texture[:-1] + str(int(rng.integers(0, 8)))
        # large tiles: a repeat period shorter than the view invites false matches one period away
        tile = {"wall": (1.5, 2.5), "floor": (1.2, 2.0), "furniture": (0.5, 1.0)}[kind]
        tile_m = round(float(rng.uniform(*tile)), 2)
        name = f"{kind}_{texture.replace('/', '_')}_{int(tile_m * 100)}"
        return self._add(Material(name=name, texture=texture, color=tint, tile_m=tile_m))

    def poster(self, rng: np.random.Generator) -> str:
        key = int(rng.integers(0, 32))
        return self._add(Material(name=f"poster_{key}", texture=f"poster/{key}", mapping="fit"))


def _assign_plain(areas: list[float], fraction: float, rng: np.random.Generator) -> list[bool]:
    """Mark surfaces plain, in random order, until their area reaches ``fraction`` of the total."""
    total = sum(areas)
    plain = [False] * len(areas)
    if total <= 0 or fraction <= 0:
        return plain
    covered = 0.0
    for i in rng.permutation(len(areas)):
        if covered >= fraction * total - 1e-9:
            break
        # take a surface if doing so lands closer to the target than skipping it
        if abs(covered + areas[i] - fraction * total) <= abs(covered - fraction * total) or covered == 0:
            plain[i] = True
            covered += areas[i]
    return plain


# --------------------------------------------------------------------------------------------------
# furniture
# --------------------------------------------------------------------------------------------------
def _part(
    name: str,
    local: tuple[float, float, float],
    half: tuple[float, float, float],
    x: float,
    y: float,
    yaw: float,
    material: str,
) -> Box:
    c, s = math.cos(yaw), math.sin(yaw)
    return Box(
        name=name,
        role=Role.FURNITURE,
        material=material,
        center=(x + c * local[0] - s * local[1], y + s * local[0] + c * local[1], local[2]),
        half_size=half,
        yaw=yaw,
    )


def _furniture_parts(kind: str, rng: np.random.Generator) -> tuple[tuple[float, float], list[tuple]]:
    """Footprint (width along local x, depth along local y) and parts as (local centre, half size).

    Local frame: origin at the footprint centre, +y towards the back (the wall side).
    """
    u = rng.uniform
    if kind == "cabinet":
        w, d, h = u(0.6, 1.2), u(0.4, 0.6), u(0.6, 1.0)
        return (w, d), [((0, 0, h / 2), (w / 2, d / 2, h / 2))]
    if kind == "shelf":
        w, d, h, t = u(0.6, 1.2), u(0.3, 0.4), u(1.4, 2.0), 0.025
        parts = [
            ((-w / 2 + t / 2, 0, h / 2), (t / 2, d / 2, h / 2)),
            ((w / 2 - t / 2, 0, h / 2), (t / 2, d / 2, h / 2)),
            ((0, d / 2 - t / 2, h / 2), (w / 2, t / 2, h / 2)),
        ]
        n = int(rng.integers(3, 6))
        for k in range(n):
            z = 0.05 + k * (h - 0.1) / (n - 1)
            parts.append(((0, 0, z), (w / 2 - t, d / 2, t / 2)))
        return (w, d), parts
    if kind == "sofa":
        w, d = u(1.4, 2.2), u(0.8, 0.95)
        return (w, d), [
            ((0, -0.1, 0.21), (w / 2 - 0.15, d / 2 - 0.1, 0.21)),
            ((0, d / 2 - 0.1, 0.4), (w / 2, 0.1, 0.4)),
            ((-w / 2 + 0.075, -0.1, 0.3), (0.075, d / 2 - 0.1, 0.3)),
            ((w / 2 - 0.075, -0.1, 0.3), (0.075, d / 2 - 0.1, 0.3)),
        ]
    if kind == "table":
        w, d, h, leg = u(0.8, 1.6), u(0.6, 1.0), u(0.70, 0.76), 0.025
        parts = [((0, 0, h - 0.015), (w / 2, d / 2, 0.015))]
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(((sx * (w / 2 - 0.06), sy * (d / 2 - 0.06), (h - 0.03) / 2), (leg, leg, (h - 0.03) / 2)))
        return (w, d), parts
    if kind == "chair":
        w = d = u(0.42, 0.5)
        leg = 0.02
        parts = [((0, 0, 0.45), (w / 2, d / 2, 0.02)), ((0, d / 2 - 0.02, 0.7), (w / 2, 0.02, 0.25))]
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(((sx * (w / 2 - 0.03), sy * (d / 2 - 0.03), 0.215), (leg, leg, 0.215)))
        return (w, d), parts
    if kind == "bed":
        w, d = u(1.0, 1.8), u(1.9, 2.1)
        return (w, d), [((0, 0, 0.25), (w / 2, d / 2, 0.25)), ((0, d / 2 - 0.04, 0.5), (w / 2, 0.04, 0.5))]
    if kind == "crates":
        s = u(0.35, 0.6)
        parts, z = [], 0.0
        for _ in range(int(rng.integers(1, 4))):
            hs = s * u(0.7, 1.0) / 2
            parts.append(((u(-0.04, 0.04), u(-0.04, 0.04), z + hs), (hs, hs, hs)))
            z += 2 * hs
        return (s + 0.1, s + 0.1), parts
    raise SafeNavError(f"unknown furniture kind '{kind}'; use one of {FURNITURE_KINDS}")


def _obb_overlap(a: Box, b: Box, pad: float) -> bool:
    """Separating-axis test of two boxes' 2D footprints, each grown by ``pad``."""

    def axes(box: Box):
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        return np.array([[c, s], [-s, c]])

    def corners(box: Box):
        ax = axes(box)
        hx, hy = box.half_size[0] + pad, box.half_size[1] + pad
        ctr = np.array(box.center[:2])
        return np.array([ctr + sx * hx * ax[0] + sy * hy * ax[1] for sx in (-1, 1) for sy in (-1, 1)])

    ca, cb = corners(a), corners(b)
    for axis in np.vstack([axes(a), axes(b)]):
        pa, pb = ca @ axis, cb @ axis
        if pa.max() < pb.min() or pb.max() < pa.min():
            return False
    return True


class _FreeSpace:
    """Incremental connectivity check of the robot's free space while furniture is added."""

    def __init__(
        self,
        walls: list[Box],
        floors: list[Box],
        bounds: tuple[float, float, float, float],
        clearance: float,
        resolution: float,
        robot_height: float,
    ):
        x0, y0, x1, y1 = bounds
        cols, rows = int(math.ceil((x1 - x0) / resolution)), int(math.ceil((y1 - y0) / resolution))
        self.grid = OccupancyGrid(np.full((rows, cols), np.inf, np.float32), resolution, (x0, y0))
        self.xs, self.ys = self.grid.cell_centers()
        self.clearance, self.robot_height = clearance, robot_height
        self.inside = np.zeros((rows, cols), bool)
        for f in floors:
            self.inside |= box_footprint_distance(f, self.xs, self.ys) <= 0
        self.blocked = ~self.inside
        for w in walls:
            if w.z_range[0] < robot_height:
                self.blocked |= box_footprint_distance(w, self.xs, self.ys) < clearance

    def _blocked_by(self, parts: list[Box]) -> np.ndarray:
        extra = np.zeros_like(self.blocked)
        for p in parts:
            if p.z_range[0] >= self.robot_height:
                continue
            x0, y0, x1, y1 = box_footprint_aabb(p)
            r0, c0 = self.grid.world_to_cell(x0 - self.clearance, y0 - self.clearance)
            r1, c1 = self.grid.world_to_cell(x1 + self.clearance, y1 + self.clearance)
            r0, c0 = max(r0, 0), max(c0, 0)
            r1, c1 = min(r1 + 1, self.blocked.shape[0]), min(c1 + 1, self.blocked.shape[1])
            if r0 >= r1 or c0 >= c1:
                continue
            d = box_footprint_distance(p, self.xs[:, c0:c1], self.ys[r0:r1, :])
            extra[r0:r1, c0:c1] |= d < self.clearance
        return extra

    def connected(self, blocked: np.ndarray) -> bool:
        _, n = ndimage.label(~blocked, structure=np.ones((3, 3)))
        return n == 1

    def try_add(self, parts: list[Box]) -> bool:
        candidate = self.blocked | self._blocked_by(parts)
        if not self.connected(candidate):
            return False
        self.blocked = candidate
        return True


def _furnish(
    room: _Rect,
    doors: list[Door],
    cfg: SceneGenConfig,
    rng: np.random.Generator,
    placed: list[Box],
    free: _FreeSpace,
    materials: list[str],
    index: int,
) -> list[list[Box]]:
    """Place furniture pieces in ``room``; returns the pieces (each a list of part boxes)."""
    t = cfg.apartment.wall_thickness / 2
    ix0, iy0, ix1, iy1 = room.x0 + t, room.y0 + t, room.x1 - t, room.y1 - t
    n = min(cfg.furniture.max_per_room, int(rng.poisson(cfg.furniture.density * room.area)))
    keepout = []
    for d in doors:  # a clear zone 0.9 m deep on both sides of every door
        half_w = d.width / 2 + 0.2
        hx, hy = (half_w, 0.9) if d.wall_axis == "x" else (0.9, half_w)
        keepout.append(
            Box(name="keepout", role=Role.WALL, material="-", center=(*d.center, 0.5), half_size=(hx, hy, 0.5))
        )
    pieces = []
    kinds = cfg.furniture.kinds
    for _ in range(n):
        kind = kinds[int(rng.integers(len(kinds)))]
        (w, d), parts = _furniture_parts(kind, rng)
        for _attempt in range(cfg.furniture.tries):
            if kind in ("table", "crates") and rng.random() < 0.6:
                yaw = float(rng.integers(0, 4)) * math.pi / 2 + float(rng.uniform(-0.3, 0.3))
                x, y = rng.uniform(ix0 + 0.4, ix1 - 0.4), rng.uniform(iy0 + 0.4, iy1 - 0.4)
            else:  # back against a wall, facing the room
                side = int(rng.integers(4))
                along = rng.uniform(0, 1)
                gap = 0.01 + d / 2
                if side == 0:
                    x, y, yaw = ix0 + along * (ix1 - ix0), iy0 + gap, math.pi
                elif side == 1:
                    x, y, yaw = ix0 + along * (ix1 - ix0), iy1 - gap, 0.0
                elif side == 2:
                    x, y, yaw = ix0 + gap, iy0 + along * (iy1 - iy0), math.pi / 2
                else:
                    x, y, yaw = ix1 - gap, iy0 + along * (iy1 - iy0), -math.pi / 2
            footprint = Box(
                name="fp",
                role=Role.FURNITURE,
                material="-",
                center=(float(x), float(y), 0.5),
                half_size=(w / 2, d / 2, 0.5),
                yaw=yaw,
            )
            fx0, fy0, fx1, fy1 = box_footprint_aabb(footprint)
            if fx0 < ix0 - 1e-3 or fy0 < iy0 - 1e-3 or fx1 > ix1 + 1e-3 or fy1 > iy1 + 1e-3:
                continue
            if any(_obb_overlap(footprint, o, 0.05) for o in placed + keepout):
                continue
            material = materials[len(pieces) % len(materials)]
            boxes = [
                _part(f"room{index}_{kind}{len(pieces)}_{k}", loc, half, float(x), float(y), yaw, material)
                for k, (loc, half) in enumerate(parts)
            ]
            if not free.try_add(boxes):
                continue
            placed.append(footprint)
            pieces.append(boxes)
            break
    return pieces


# --------------------------------------------------------------------------------------------------
# assembly
# --------------------------------------------------------------------------------------------------
def _walls(joints: list[_Joint], outline: _Rect, cfg: ApartmentConfig) -> tuple[list[tuple], list[tuple]]:
    """Wall pieces and door lintels as (axis, coord, a, b, z0, z1) intervals along their lines."""
    lines = [(j.axis, j.coord, j.lo, j.hi, j.doors) for j in joints]
    lines += [
        ("x", outline.y0, outline.x0, outline.x1, []),
        ("x", outline.y1, outline.x0, outline.x1, []),
        ("y", outline.x0, outline.y0, outline.y1, []),
        ("y", outline.x1, outline.y0, outline.y1, []),
    ]
    t = cfg.wall_thickness
    pieces, lintels = [], []
    for axis, coord, lo, hi, doors in lines:
        cuts = sorted((c - w / 2, c + w / 2) for c, w in doors)
        start = lo - t / 2
        for a, b in cuts:
            pieces.append((axis, coord, start, a, 0.0, cfg.wall_height))
            lintels.append((axis, coord, a, b, cfg.door_height, cfg.wall_height))
            start = b
        pieces.append((axis, coord, start, hi + t / 2, 0.0, cfg.wall_height))
    return [p for p in pieces if p[3] - p[2] > 0.02], lintels


def _interval_box(name: str, iv: tuple, thickness: float, material: str) -> Box:
    axis, coord, a, b, z0, z1 = iv
    mid, half = (a + b) / 2, (b - a) / 2
    centre = (mid, coord, (z0 + z1) / 2) if axis == "x" else (coord, mid, (z0 + z1) / 2)
    half_size = (half, thickness / 2, (z1 - z0) / 2) if axis == "x" else (thickness / 2, half, (z1 - z0) / 2)
    return Box(name=name, role=Role.WALL, material=material, center=centre, half_size=half_size)


def _posters(
    wall: Box, rng: np.random.Generator, pool: _MaterialPool, expected: float, rooms: list[_Rect]
) -> list[Box]:
    out = []
    along_x = wall.half_size[0] > wall.half_size[1]
    length = 2 * (wall.half_size[0] if along_x else wall.half_size[1])
    for k in range(int(rng.poisson(expected))):
        size = float(rng.uniform(0.4, 0.9))
        if length < size + 0.4:
            break
        offset = float(rng.uniform(-length / 2 + size / 2 + 0.2, length / 2 - size / 2 - 0.2))
        side = 1 if rng.random() < 0.5 else -1
        normal_off = side * (wall.half_size[1] if along_x else wall.half_size[0]) + side * 0.005
        cx = wall.center[0] + (offset if along_x else normal_off)
        cy = wall.center[1] + (normal_off if along_x else offset)
        if not any(r.x0 < cx < r.x1 and r.y0 < cy < r.y1 for r in rooms):
            continue  # that face of the wall looks outside the apartment
        z = float(rng.uniform(0.7, 1.4))
        half = (size / 2, 0.005, size / 2) if along_x else (0.005, size / 2, size / 2)
        out.append(
            Box(
                name=f"{wall.name}_poster{k}",
                role=Role.POSTER,
                material=pool.poster(rng),
                center=(cx, cy, z),
                half_size=half,
            )
        )
    return out


GENERATOR_STAGES = ("layout", "walls", "floors", "furniture_materials", "furniture", "furniture_plain", "posters")


def stage_rngs(seed: int) -> dict[str, np.random.Generator]:
    """One independent random stream per generation stage, spawned from the scene seed: a change in how
    one stage draws (more furniture, another palette) leaves every other stage's draws as they were."""
    children = np.random.SeedSequence(seed).spawn(len(GENERATOR_STAGES))
    return {name: np.random.default_rng(ss) for name, ss in zip(GENERATOR_STAGES, children, strict=True)}


def generate_scene(
    cfg: SceneGenConfig, seed: int, scene_id: str, featureless: FeaturelessLevels, robot_height: float = 0.55
) -> SceneSpec:
    """Generate one apartment. Raises :class:`GenerationError` if no valid layout is found."""
    rng = stage_rngs(seed)
    ap = cfg.apartment
    for _attempt in range(cfg.max_attempts):
        leaves, joints, outline = _split_layout(ap, rng["layout"])
        if _place_doors(leaves, joints, ap, rng["layout"]):
            break
    else:
        raise GenerationError(
            f"{scene_id}: no door layout found in {cfg.max_attempts} attempts "
            "(increase apartment.min_room_size or decrease apartment.door_width)"
        )
    pool = _MaterialPool()
    pieces, lintels = _walls(joints, outline, ap)
    wall_areas = [(p[3] - p[2]) * (p[5] - p[4]) for p in pieces]
    wall_rng = rng["walls"]
    wall_plain = _assign_plain(wall_areas, featureless.walls, wall_rng)
    boxes: list[Box] = []
    for k, (iv, plain) in enumerate(zip(pieces, wall_plain, strict=True)):
        boxes.append(
            _interval_box(
                f"wall{k}",
                iv,
                ap.wall_thickness,
                pool.plain("wall", wall_rng) if plain else pool.textured("wall", wall_rng),
            )
        )
    lintel_material = pool.plain("wall", wall_rng)
    boxes += [_interval_box(f"lintel{k}", iv, ap.wall_thickness, lintel_material) for k, iv in enumerate(lintels)]

    floor_rng = rng["floors"]
    floor_plain = _assign_plain([r.area for r in leaves], featureless.floor, floor_rng)
    floors = []
    for k, (r, plain) in enumerate(zip(leaves, floor_plain, strict=True)):
        floors.append(
            Box(
                name=f"floor{k}",
                role=Role.FLOOR,
                material=pool.plain("floor", floor_rng) if plain else pool.textured("floor", floor_rng),
                center=((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2, -0.025),
                half_size=(r.w / 2, r.h / 2, 0.025),
            )
        )
    boxes += floors
    ceiling_material = pool._add(Material(name="ceiling", texture=None, color=(0.97, 0.97, 0.97)))
    boxes.append(
        Box(
            name="ceiling",
            role=Role.CEILING,
            material=ceiling_material,
            center=(outline.w / 2, outline.h / 2, ap.wall_height + 0.025),
            half_size=(outline.w / 2 + 0.1, outline.h / 2 + 0.1, 0.025),
        )
    )

    doors = [
        Door(center=((c, j.coord) if j.axis == "x" else (j.coord, c)), width=w, wall_axis=j.axis)
        for j in joints
        for c, w in j.doors
    ]
    walls = [b for b in boxes if b.role == Role.WALL]
    free = _FreeSpace(
        walls,
        floors,
        (outline.x0 - 0.2, outline.y0 - 0.2, outline.x1 + 0.2, outline.y1 + 0.2),
        cfg.robot_clearance,
        cfg.grid_resolution,
        robot_height,
    )
    if not free.connected(free.blocked):
        raise GenerationError(
            f"{scene_id}: empty apartment is not connected for clearance {cfg.robot_clearance} m "
            "(widen apartment.door_width / corridor_width)"
        )
    placed: list[Box] = []
    all_pieces: list[list[Box]] = []
    for k, room in enumerate(leaves):
        if room.kind != "room":
            continue
        mats = [pool.textured("furniture", rng["furniture_materials"]) for _ in range(3)]
        all_pieces += _furnish(room, doors, cfg, rng["furniture"], placed, free, mats, k)
    piece_areas = [
        sum(4 * p.half_size[0] * p.half_size[1] + 4 * p.half_size[2] * (p.half_size[0] + p.half_size[1]) for p in piece)
        for piece in all_pieces
    ]
    plain_rng = rng["furniture_plain"]
    furniture_plain = _assign_plain(piece_areas, featureless.furniture, plain_rng)
    for piece, plain in zip(all_pieces, furniture_plain, strict=True):
        material = pool.plain("furniture", plain_rng) if plain else piece[0].material
        boxes += [b.model_copy(update={"material": material}) for b in piece]

    for wall in [
        b
        for b in boxes
        if b.role == Role.WALL and not pool.materials[b.material].featureless and b.name.startswith("wall")
    ]:
        boxes += _posters(wall, rng["posters"], pool, cfg.posters_per_wall, leaves)

    lights = [
        Light(position=((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2, ap.wall_height - 0.3), color=(1.0 + 0.25 * r.area,) * 3)
        for r in leaves
    ]
    achieved = {
        "walls": _plain_share(boxes, pool, Role.WALL, lambda b: b.half_size[2] * max(b.half_size[0], b.half_size[1])),
        "floor": _plain_share(boxes, pool, Role.FLOOR, lambda b: b.half_size[0] * b.half_size[1]),
        "furniture": _plain_share(
            boxes, pool, Role.FURNITURE, lambda b: b.half_size[0] * b.half_size[1] + b.half_size[2]
        ),
    }
    spec = SceneSpec(
        scene_id=scene_id,
        seed=seed,
        generator=cfg.model_dump(mode="json") | {"featureless_target": featureless.__dict__},
        bounds=(outline.x0, outline.y0, outline.x1, outline.y1),
        wall_height=ap.wall_height,
        rooms=[Room(name=f"{r.kind}{k}", kind=r.kind, bounds=(r.x0, r.y0, r.x1, r.y1)) for k, r in enumerate(leaves)],
        doors=doors,
        materials=sorted(pool.materials.values(), key=lambda m: m.name),
        boxes=boxes,
        lights=lights,
        featureless=achieved,
    )
    return SceneSpec.model_validate_json(spec.dumps())  # canonical: equal to what a reload gives


def _plain_share(boxes: list[Box], pool: _MaterialPool, role: Role, area) -> float:
    total = plain = 0.0
    for b in boxes:
        if b.role == role:
            a = area(b)
            total += a
            plain += a if pool.materials[b.material].featureless else 0.0
    return plain / total if total else 0.0

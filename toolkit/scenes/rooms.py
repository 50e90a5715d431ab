"""Hand-built single rooms with exactly known geometry, for SLAM test sequences and unit tests."""

from __future__ import annotations

from toolkit.scenes.spec import Box, Light, Material, Role, Room, SceneSpec

MATERIALS = [
    Material(name="brick", texture="photo/brick", tile_m=2.0, color=(0.85, 0.55, 0.45)),
    Material(name="gravel", texture="photo/gravel", tile_m=2.0),
    Material(name="terrazzo", texture="terrazzo/3", tile_m=2.0),
    Material(name="terrazzo2", texture="terrazzo/5", tile_m=2.0),
    Material(name="tiles", texture="photo/floor_tiles", tile_m=1.6),
    Material(name="wood", texture="wood/2", tile_m=1.6),
    Material(name="white", texture=None, color=(0.95, 0.95, 0.94)),
    Material(name="plain_floor", texture=None, color=(0.8, 0.8, 0.78)),
]


def box_room(
    width: float = 4.0,
    depth: float = 3.0,
    t: float = 0.1,
    height: float = 2.5,
    walls: tuple[str, str, str, str] = ("brick", "brick", "brick", "brick"),
    floor: str = "tiles",
    block: tuple[float, float] | None = None,
    block_material: str = "wood",
    scene_id: str = "box_room",
) -> SceneSpec:
    """A rectangular room [0, width] x [0, depth] (wall centre lines).

    ``walls`` are the materials of the south (y=0), north (y=depth), west (x=0) and east (x=width)
    walls; ``block`` adds a central box of that (x, y) size, 1 m tall.
    """
    spans = [
        ((width / 2, 0.0), (width / 2 + t / 2, t / 2)),
        ((width / 2, depth), (width / 2 + t / 2, t / 2)),
        ((0.0, depth / 2), (t / 2, depth / 2 + t / 2)),
        ((width, depth / 2), (t / 2, depth / 2 + t / 2)),
    ]
    boxes = [
        Box(name=f"wall{k}", role=Role.WALL, material=m, center=(x, y, height / 2), half_size=(hx, hy, height / 2))
        for k, (((x, y), (hx, hy)), m) in enumerate(zip(spans, walls, strict=True))
    ]
    boxes.append(
        Box(
            name="floor",
            role=Role.FLOOR,
            material=floor,
            center=(width / 2, depth / 2, -0.025),
            half_size=(width / 2, depth / 2, 0.025),
        )
    )
    boxes.append(
        Box(
            name="ceiling",
            role=Role.CEILING,
            material="white",
            center=(width / 2, depth / 2, height + 0.025),
            half_size=(width / 2, depth / 2, 0.025),
        )
    )
    if block is not None:
        boxes.append(
            Box(
                name="room_block0_0",
                role=Role.FURNITURE,
                material=block_material,
                center=(width / 2, depth / 2, 0.5),
                half_size=(block[0] / 2, block[1] / 2, 0.5),
            )
        )
    used = {b.material for b in boxes}
    return SceneSpec(
        scene_id=scene_id,
        seed=0,
        bounds=(0.0, 0.0, width, depth),
        wall_height=height,
        rooms=[Room(name="room0", kind="room", bounds=(0.0, 0.0, width, depth))],
        materials=[m for m in MATERIALS if m.name in used],
        boxes=boxes,
        lights=[Light(position=(width / 2, depth / 2, height - 0.3), color=(1.0 + 0.25 * width * depth,) * 3)],
    )

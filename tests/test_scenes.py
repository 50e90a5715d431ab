import numpy as np
import pytest
from scipy import ndimage

from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene
from toolkit.scenes.occupancy import OccupancyGrid, box_footprint_distance, compute_occupancy
from toolkit.scenes.spec import Box, Role, SceneSpec
from toolkit.scenes.textures import load_texture

CFG = SceneGenConfig()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_seed_gives_byte_identical_scene_and_grid(seed, tmp_path):
    a = generate_scene(CFG, seed, "s", FeaturelessLevels(0.4, 0.2, 0.2))
    b = generate_scene(CFG, seed, "s", FeaturelessLevels(0.4, 0.2, 0.2))
    assert a.dumps() == b.dumps()
    compute_occupancy(a, 0.55).save(tmp_path / "a")
    compute_occupancy(b, 0.55).save(tmp_path / "b")
    for ext in ("npy", "png"):
        assert (tmp_path / f"a.{ext}").read_bytes() == (tmp_path / f"b.{ext}").read_bytes()


def test_different_seeds_differ():
    assert (
        generate_scene(CFG, 0, "s", FeaturelessLevels()).dumps()
        != generate_scene(CFG, 1, "s", FeaturelessLevels()).dumps()
    )


def test_scene_json_roundtrip(tmp_path):
    spec = generate_scene(CFG, 5, "s", FeaturelessLevels(0.5, 0.5, 0.5))
    spec.dump(tmp_path / "scene.json")
    assert SceneSpec.load(tmp_path / "scene.json").dumps() == spec.dumps()


@pytest.mark.parametrize("seed", range(8))
def test_apartment_is_connected_for_the_robot(seed):
    spec = generate_scene(CFG, seed, "s", FeaturelessLevels(0.3, 0.3, 0.3))
    grid = compute_occupancy(spec, 0.55)
    # the generator keeps the free space for its robot_clearance (0.23 m) in one piece
    _, n = ndimage.label(grid.navigable(CFG.robot_clearance - 1e-4), structure=np.ones((3, 3)))
    assert n == 1
    assert len(spec.rooms) >= 3 and len(spec.doors) >= len(spec.rooms) - 1
    kinds = {b.name.split("_")[1].rstrip("0123456789") for b in spec.boxes if b.role == Role.FURNITURE}
    assert kinds  # some furniture was placed


def test_corridors_and_composite_furniture_appear_across_seeds():
    specs = [generate_scene(CFG, s, "s", FeaturelessLevels()) for s in range(12)]
    assert any(r.kind == "corridor" for sp in specs for r in sp.rooms)
    widths = [
        r.bounds[2] - r.bounds[0]
        if r.bounds[2] - r.bounds[0] < r.bounds[3] - r.bounds[1]
        else r.bounds[3] - r.bounds[1]
        for sp in specs
        for r in sp.rooms
        if r.kind == "corridor"
    ]
    assert all(0.8 - 1e-6 <= w <= 1.2 + 1e-6 for w in widths)
    names = {b.name for sp in specs for b in sp.boxes if b.role == Role.FURNITURE}
    assert any("table" in n for n in names) and any("shelf" in n for n in names)


@pytest.mark.parametrize("level", [0.0, 0.5, 0.9])
def test_featureless_knob_controls_plain_share(level):
    shares = [generate_scene(CFG, s, "s", FeaturelessLevels(level, level, level)).featureless for s in range(4)]
    for key in ("walls", "floor"):
        assert abs(np.mean([s[key] for s in shares]) - level) < 0.2, (key, shares)


def test_plain_materials_have_no_texture_and_textured_ones_do():
    spec = generate_scene(CFG, 3, "s", FeaturelessLevels(0.5, 0.5, 0.5))
    plain = [m for m in spec.materials if m.featureless]
    textured = [m for m in spec.materials if not m.featureless]
    assert plain and textured
    for m in textured:
        img = load_texture(m.texture)
        assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 5


def test_greyscale_photo_becomes_rgb():
    img = load_texture("photo/brick")
    assert img.shape[2] == 3 and (img[..., 0] == img[..., 1]).all()


def test_procedural_textures_deterministic():
    a, b = load_texture("wood/3").copy(), load_texture.__wrapped__("wood/3")
    assert (a == b).all()


def test_clearance_is_exact_distance_to_box():
    box = Box(name="b", role=Role.WALL, material="m", center=(1.0, 1.0, 0.5), half_size=(0.5, 0.25, 0.5), yaw=0.3)
    pts = np.array([[2.0, 1.0], [1.0, 1.0], [1.0, 2.0]])
    d = box_footprint_distance(box, pts[:, 0], pts[:, 1])
    assert d[1] == 0.0
    # a point straight out along the box's rotated x axis
    c, s = np.cos(0.3), np.sin(0.3)
    p = np.array([1.0 + c * 0.9, 1.0 + s * 0.9])
    assert box_footprint_distance(box, p[0], p[1]) == pytest.approx(0.4, abs=1e-9)


def test_grid_save_load_roundtrip(tmp_path):
    spec = generate_scene(CFG, 1, "s", FeaturelessLevels())
    grid = compute_occupancy(spec, 0.55)
    grid.save(tmp_path / "gt")
    back = OccupancyGrid.load(tmp_path / "gt")
    assert np.array_equal(back.clearance, grid.clearance) and back.origin == grid.origin
    assert (tmp_path / "gt.png").stat().st_size > 0 and "resolution: 0.05" in (tmp_path / "gt.yaml").read_text()


def test_tabletop_above_robot_is_not_an_obstacle():
    spec = generate_scene(CFG, 2, "s", FeaturelessLevels())
    tops = [b for b in spec.boxes if "table" in b.name and b.name.endswith("_0")]
    obstacles = {b.name for b in spec.obstacles(0.55)}
    assert tops, "this seed's apartment has no table: the test needs one"
    assert all(t.name not in obstacles for t in tops)
    legs = [b for b in spec.boxes if b.name.startswith(tops[0].name[:-2]) and b is not tops[0]]
    assert legs and any(b.name in obstacles for b in legs)  # its legs are obstacles: the filter is by height

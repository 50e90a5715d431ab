"""Where a collision's obstacle was: the bearing of the contact, and whether the camera had seen it."""

from __future__ import annotations

import numpy as np

from toolkit.evaluation.collisions import CollisionGeometry, collision_summary
from toolkit.robot import RobotConfig
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.scenes.spec import Box, Material, Role, SceneSpec


def _scene(*boxes: tuple[str, tuple[float, float], tuple[float, float], float]) -> SceneSpec:
    """A 6 x 6 m scene with free-standing boxes (name, centre xy, half sizes xy, height)."""
    return SceneSpec(
        scene_id="unit",
        seed=0,
        bounds=(0.0, 0.0, 6.0, 6.0),
        wall_height=2.5,
        rooms=[],
        materials=[Material(name="plain")],
        boxes=[
            Box(name="floor", role=Role.FLOOR, material="plain", center=(3.0, 3.0, -0.05), half_size=(3.0, 3.0, 0.05)),
            *(
                Box(name=n, role=Role.FURNITURE, material="plain", center=(*c, h / 2), half_size=(*hs, h / 2))
                for n, c, hs, h in boxes
            ),
        ],
        lights=[],
    )


def _geometry(spec: SceneSpec) -> CollisionGeometry:
    robot = RobotConfig()
    return CollisionGeometry(spec, compute_occupancy(spec, robot.height), robot)


def test_a_side_swipe_of_an_obstacle_seen_on_the_way_in():
    """The robot drives along +x with a crate ahead-left, passes it and hits it from the side: outside the
    view at contact, in view while it approached."""
    geo = _geometry(_scene(("crate", (3.0, 3.4), (0.2, 0.2), 0.8)))
    xs = np.arange(0.5, 3.01, 0.25)
    traj = [[x, 3.0] for x in xs] + [[3.0 + 0.02, 3.0 + 0.03]]  # a last left arc into the crate's side
    g = geo.of_run({"trajectory": traj})
    assert g["obstacle"] == "crate" and g["outside_view"] and g["bearing_deg"] > 28.5
    assert g["steps_since_in_view"] is not None and g["steps_since_in_view"] >= 2


def test_an_obstacle_behind_another_or_below_the_view_was_not_seen():
    # a tall wall between the start and a crate hides it until the robot has passed the wall
    geo = _geometry(_scene(("crate", (3.0, 3.4), (0.2, 0.2), 0.8), ("screen", (1.6, 3.3), (0.05, 0.5), 1.5)))
    assert not geo.in_view((0.5, 3.0, 0.0), (2.8, 3.25), 0.8)
    assert geo.in_view((2.0, 3.0, 0.0), (2.8, 3.25), 0.8)
    # a low box (10 cm) near the camera is below the lower edge of the view
    low = _geometry(_scene(("step", (3.0, 3.0), (0.2, 0.2), 0.1)))
    assert not low.in_view((2.2, 3.0, 0.0), (2.8, 3.0), 0.1)
    assert low.in_view((1.0, 3.0, 0.0), (2.8, 3.0), 0.1)
    # facing away
    assert not geo.in_view((2.0, 3.0, np.pi), (2.8, 3.25), 0.8)


def test_collision_summary_counts():
    rows = [
        {"outside_view": True, "steps_since_in_view": 6},
        {"outside_view": True, "steps_since_in_view": None},
        {"outside_view": False, "steps_since_in_view": 2},
    ]
    s = collision_summary(rows)
    assert s == {
        "outside_view": 2,
        "seen_before": 2,
        "outside_view_seen_before": 1,
        "median_steps_since_in_view": 4.0,
    }
    assert collision_summary([])["median_steps_since_in_view"] is None


def test_the_failure_table_counts_collisions_by_where_the_obstacle_was():
    from toolkit.evaluation.failures import failure_breakdown, failures_markdown

    geo = _geometry(_scene(("crate", (3.0, 3.4), (0.2, 0.2), 0.8)))
    xs = np.arange(0.5, 3.01, 0.25)
    swipe = [[x, 3.0] for x in xs] + [[3.02, 3.03]]
    row = {"scene": "unit", "steps": len(swipe) - 1, "path_length": 2.5, "modes": ["normal"], "features": [900]}
    rows = [{**row, "outcome": "collision", "trajectory": swipe}, {**row, "outcome": "success", "trajectory": swipe}]
    b = failure_breakdown(rows, 280, geo.of_run)
    assert b["collision"]["contact"]["outside_view_seen_before"] == 1
    md = failures_markdown({"M": b}, 280)
    assert "| M | 1 | 1 | 1 | 1 |" in md
    assert "contact" not in failure_breakdown(rows, 280)["collision"]  # without scenes: no such column

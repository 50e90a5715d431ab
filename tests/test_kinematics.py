import math

import numpy as np
import pytest

from toolkit.robot import Action, RobotConfig
from toolkit.scenes.rooms import box_room
from toolkit.sim.kinematics import CollisionWorld, Pose2D

ROBOT = RobotConfig()


@pytest.fixture
def world():
    return CollisionWorld(box_room(4.0, 3.0), ROBOT.height)


def step(world, pose, action):
    v, w = ROBOT.velocities(action)
    return world.move(pose, v, w, ROBOT.action_duration, ROBOT.radius)


def test_forward_moves_ten_centimetres(world):
    pose, hit, travelled = step(world, Pose2D(2.0, 1.5, 0.3), Action.FORWARD)
    assert not hit and travelled == pytest.approx(0.1)
    assert math.hypot(pose.x - 2.0, pose.y - 1.5) == pytest.approx(0.1, abs=1e-9)
    assert pose.yaw == pytest.approx(0.3)


def test_backward_and_turns(world):
    back, _, _ = step(world, Pose2D(2.0, 1.5, 0.0), Action.BACKWARD)
    assert back.x == pytest.approx(1.9)
    left, _, _ = step(world, Pose2D(2.0, 1.5, 0.0), Action.TURN_LEFT)
    right, _, _ = step(world, Pose2D(2.0, 1.5, 0.0), Action.TURN_RIGHT)
    assert left.yaw == pytest.approx(math.radians(12)) and right.yaw == pytest.approx(-math.radians(12))
    assert left.y > 1.5 > right.y  # turning is an arc, never a pure rotation
    chord = 2 * (0.1 * 0.5 / math.radians(12)) * math.sin(math.radians(12) / 2)
    assert math.hypot(left.x - 2.0, left.y - 1.5) == pytest.approx(chord, rel=1e-6)


def test_driving_into_a_wall_collides_and_never_enters_it(world):
    pose = Pose2D(3.5, 1.5, 0.0)  # wall face at x = 3.95
    for _ in range(20):
        pose, hit, _ = step(world, pose, Action.FORWARD)
        assert world.clearance(np.array([[pose.x, pose.y]]))[0] >= ROBOT.radius - 1e-9
        if hit:
            break
    assert hit
    assert 3.95 - ROBOT.radius - 0.011 <= pose.x <= 3.95 - ROBOT.radius


def test_no_sliding_along_a_wall(world):
    yaw = math.radians(30)  # hit the wall at x = 3.95 at an angle
    pose = Pose2D(3.6, 1.0, yaw)
    for _ in range(10):
        new, hit, _ = step(world, pose, Action.FORWARD)
        assert abs(math.atan2(new.y - 1.0, new.x - 3.6) - yaw) < 1e-6 or (new.x, new.y) == (3.6, 1.0)
        if hit:
            again, hit2, moved = step(world, new, Action.FORWARD)
            assert hit2 and moved == 0.0 and (again.x, again.y) == (new.x, new.y)
            return
        pose = new
    pytest.fail("never reached the wall")


def test_ray_entries_agree_with_marching_along_the_rays(world):
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, y = rng.uniform(0.5, 3.5), rng.uniform(0.5, 2.5)  # inside the 4 x 3 m room
        angles = rng.uniform(-math.pi, math.pi, 16)
        t = world.ray_entries(x, y, angles).min(axis=1)
        s = np.arange(0.0, 6.0, 0.002)
        for a, got in zip(angles, t, strict=True):
            pts = np.stack([x + s * math.cos(a), y + s * math.sin(a)], 1)
            marched = s[int(np.argmax(world.clearance(pts) <= 1e-9))]
            assert abs(got - marched) < 0.003
    assert world.ray_entries(0.0, 1.5, [0.3]).min() == 0.0  # from inside the west wall

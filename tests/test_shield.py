"""The collision shield: actions that would sweep the body into a mapped obstacle are replaced."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from toolkit.errors import ConfigError
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, NavMapView
from toolkit.planning.path import Waypoint
from toolkit.planning.shield import ActionShield, ShieldConfig
from toolkit.planning.shielded import ShieldedPlanner
from toolkit.rl.modes import Mode
from toolkit.rl.planner import PolicyConfig, PolicyPlanner
from toolkit.robot import Action, RobotConfig

RES = 0.05


def _map(wall_x: float | None = None, box: bool = False) -> NavMapView:
    """5 m x 5 m, all free, with an occupied column at ``wall_x`` or a ring 0.25 m around (1, 2.5)."""
    grid = np.zeros((100, 100), np.int8)
    if wall_x is not None:
        grid[:, int(wall_x / RES)] = 100
    if box:
        ys, xs = np.mgrid[0:100, 0:100]
        r = np.hypot((xs + 0.5) * RES - 1.0, (ys + 0.5) * RES - 2.5)
        grid[(r > 0.24) & (r < 0.3)] = 100
    return NavMapView(grid, (0.0, 0.0), RES)


def test_free_space_of_each_action_and_the_choice():
    shield = ActionShield(RobotConfig(), ShieldConfig(margin=0.02))
    pose = (1.0, 2.5, 0.0)
    nav = _map(wall_x=1.30)  # the wall's near face 0.30 m ahead of the centre: 0.12 m of gap
    assert shield.free_space(nav, pose, Action.FORWARD) < 0.02  # 0.1 m forward leaves ~0 after the grid's slack
    assert shield.free_space(nav, pose, Action.TURN_LEFT) > 0.02
    assert shield.choose(nav, pose, [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]) == Action.TURN_LEFT
    assert shield.overrides == 1
    assert shield.choose(_map(), pose, [Action.FORWARD, Action.TURN_LEFT]) == Action.FORWARD  # nothing mapped
    assert shield.choose(None, pose, [Action.TURN_RIGHT, Action.FORWARD]) == Action.TURN_RIGHT  # no map yet
    assert shield.overrides == 1


def test_where_every_action_is_blocked_the_one_that_keeps_the_most_space_is_taken():
    shield = ActionShield(RobotConfig(), ShieldConfig(margin=0.02))
    nav, pose = _map(box=True), (1.0, 2.5, 0.0)
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.BACKWARD]
    gaps = [shield.free_space(nav, pose, a) for a in ranked]
    assert max(gaps) < 0.02
    assert shield.choose(nav, pose, ranked) == ranked[int(np.argmax(gaps))]


def test_a_turn_that_blanked_the_view_is_turned_back_and_then_left_out_for_a_while():
    shield = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_hold=2))
    pose, nav = (1.0, 2.5, 0.0), _map()
    turning = [Action.TURN_RIGHT, Action.FORWARD, Action.TURN_LEFT]
    assert shield.choose(nav, pose, turning, n_features=1000) == Action.TURN_RIGHT
    assert shield.choose(nav, pose, turning, n_features=3) == Action.TURN_LEFT  # the view went blank: back
    assert shield.undos == 1
    # the undone turn stays out for undo_hold steps, then the policy's first choice is taken again
    assert shield.choose(nav, pose, turning, n_features=1000) == Action.FORWARD
    assert shield.choose(nav, pose, turning, n_features=1000) == Action.FORWARD
    assert shield.choose(nav, pose, turning, n_features=1000) == Action.TURN_RIGHT
    # blank after a forward step: nothing to undo; with the option off, a blank view changes nothing
    assert shield.choose(nav, pose, [Action.FORWARD, Action.TURN_LEFT], n_features=1000) == Action.FORWARD
    assert shield.choose(nav, pose, [Action.FORWARD, Action.TURN_LEFT], n_features=0) == Action.FORWARD
    # a view that was already sparse before the turn is not undone: only a turn that blanked it, never an undo
    assert shield.choose(nav, pose, turning, n_features=20) == Action.TURN_RIGHT
    assert shield.choose(nav, pose, turning, n_features=10) == Action.TURN_RIGHT and shield.undos == 1
    off = ActionShield(RobotConfig(), ShieldConfig())
    off.choose(nav, pose, turning, n_features=1000)
    assert off.choose(nav, pose, turning, n_features=0) == Action.TURN_RIGHT and off.undos == 0
    # turning back must keep the margin: beside a wall on the left it is not taken
    walled = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50))
    pose_up = (1.0, 2.5, np.pi / 2)  # facing +y, the wall at x = 0.75 to the left
    near = _map(wall_x=0.75)
    walled.choose(near, pose_up, [Action.TURN_RIGHT], n_features=1000)
    back_gap = walled.free_space(near, pose_up, Action.TURN_LEFT, 1)
    chosen = walled.choose(near, pose_up, [Action.TURN_RIGHT, Action.TURN_LEFT], n_features=0)
    assert (chosen == Action.TURN_LEFT) == (back_gap >= walled.cfg.margin)


class _Fixed(torch.nn.Module):
    """A mode network that always prefers forward, then left, then right."""

    def forward(self, x):
        n = next(iter(x.values())).shape[0]
        return torch.tensor([[3.0, 2.0, 1.0]]).repeat(n, 1), torch.zeros(n)


def _act(planner: LocalPlanner, nav: NavMapView | None, n_features: int = 500, goal=None) -> Action:
    depth = np.full((480, 640), 2.0, np.float32)
    obs = {"rgb": np.zeros((480, 640, 3), np.uint8), "depth": depth}
    perception = SimpleNamespace(n_features=n_features, features=SimpleNamespace(uv=np.zeros((0, 2))))
    wp = Waypoint(np.array([1.6, 2.5]), 0.6, 0.0, False)
    return planner.act(LocalPlannerInput(obs, (1.0, 2.5, 0.0), wp, nav, perception, goal=goal))


def test_a_shielded_policy_takes_its_next_choice_only_where_its_first_would_hit_the_map():
    cfg = PolicyConfig(modes=(Mode.NORMAL,))
    shielded = PolicyPlanner(
        cfg, {Mode.NORMAL: _Fixed()}, shield=ActionShield(RobotConfig(), ShieldConfig(enabled=True))
    )
    assert shielded.needs_navmap
    assert _act(shielded, _map()) == Action.FORWARD
    assert _act(shielded, _map(wall_x=1.30)) == Action.TURN_LEFT
    assert shielded.stats()["shield_overrides"] == 1
    plain = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed()})
    assert not plain.needs_navmap and _act(plain, _map(wall_x=1.30)) == Action.FORWARD
    assert "shield_overrides" not in plain.stats()


class _Straight(LocalPlanner):
    """A planner that gives one action, forward, and remembers what the shield took instead."""

    def __init__(self):
        self.overruled_by: list[Action] = []

    def act(self, inp: LocalPlannerInput) -> Action:
        return Action.FORWARD

    def overruled(self, action: Action) -> None:
        self.overruled_by.append(action)


def test_a_planner_that_gives_one_action_runs_behind_the_shield_and_hears_where_it_was_overruled():
    inner = _Straight()
    shielded = ShieldedPlanner(inner, ActionShield(RobotConfig(), ShieldConfig(enabled=True)))
    assert shielded.needs_navmap and not shielded.needs_landmarks
    assert _act(shielded, _map()) == Action.FORWARD and inner.overruled_by == []
    assert _act(shielded, _map(wall_x=1.30)) == Action.TURN_LEFT  # forward, then left, right in their order
    assert inner.overruled_by == [Action.TURN_LEFT] and shielded.stats()["shield_overrides"] == 1
    shielded.reset()
    assert shielded.stats()["shield_overrides"] == 0


def test_a_method_config_puts_the_view_planner_behind_the_shield_and_refuses_a_shielded_dwa():
    from toolkit.experts.viewplan import ViewPlanner
    from toolkit.planners import make_planner
    from toolkit.planning.dwa import DWAConfig

    env = SimpleNamespace(robot=RobotConfig())
    on = ShieldConfig(enabled=True, steps=8)
    view = make_planner(SimpleNamespace(planner="view", view=None, shield=on, env=env), None)
    assert isinstance(view, ShieldedPlanner) and isinstance(view.inner, ViewPlanner)
    assert view.needs_landmarks  # the view planner's texture map reads them
    view.inner._plan = [(Action.FORWARD, 300.0)]
    view.inner.overruled(Action.TURN_LEFT)  # the plan started where the robot no longer goes: plan anew
    assert view.inner._plan == []
    plain = make_planner(SimpleNamespace(planner="view", view=None, shield=ShieldConfig(), env=env), None)
    assert isinstance(plain, ViewPlanner)
    from toolkit.navigate import NavigateConfig  # safenav navigate reads the same block

    nav_cfg = NavigateConfig(dataset="data/x", planner="view", shield={"enabled": True, "steps": 8})
    assert isinstance(make_planner(nav_cfg, None), ShieldedPlanner)
    with pytest.raises(ConfigError, match="leave shield.enabled false"):
        make_planner(SimpleNamespace(planner="dwa", dwa=DWAConfig(), shield=on, env=env), None)


def test_facing_a_wall_closely_the_escape_backs_up_where_every_turn_would_close_the_gap():
    nav, pose = _map(wall_x=1.20), (1.0, 2.5, 0.0)  # against the mapped wall: every turn also drives forward
    ranked = [Action.TURN_LEFT, Action.FORWARD, Action.TURN_RIGHT]  # a mode without backward
    plain = ActionShield(RobotConfig(), ShieldConfig(margin=0.02))
    assert all(plain.free_space(nav, pose, a) < 0.02 for a in ranked)
    assert plain.choose(nav, pose, ranked) in ranked and plain.escapes == 0
    escaping = ActionShield(RobotConfig(), ShieldConfig(margin=0.02, escape=True))
    assert escaping.choose(nav, pose, ranked) == Action.BACKWARD
    assert (escaping.escapes, escaping.overrides) == (1, 1)
    assert escaping.choose(_map(wall_x=1.6), pose, ranked) == Action.TURN_LEFT  # room to turn: no escape
    assert escaping.escapes == 1


def test_a_shielded_policy_escapes_backward_only_while_it_is_not_learning():
    cfg = PolicyConfig(modes=(Mode.NORMAL,))
    guard = ActionShield(RobotConfig(), ShieldConfig(enabled=True, escape=True))
    planner = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed()}, shield=guard)
    assert _act(planner, _map(wall_x=1.20)) == Action.BACKWARD
    assert planner.stats()["shield_escapes"] == 1
    learning = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed()}, collect=(Mode.NORMAL,), shield=guard)
    with pytest.raises(ValueError, match="escape and shield.undo_forward are for evaluation"):
        _act(learning, _map(wall_x=1.20))


def _cluster(bearing_deg: float, n: int = 40, dist: float = 3.0) -> np.ndarray:
    """``n`` landmarks in a 0.2 m patch ``dist`` ahead of the camera at ``bearing_deg`` (left +) from (1, 2.5, 0)."""
    rng = np.random.default_rng(0)
    b = np.radians(bearing_deg)
    centre = np.array([1.0 + dist * np.cos(b), 2.5 + dist * np.sin(b), 0.4])
    return centre + rng.uniform(-0.1, 0.1, (n, 3))


def test_the_view_check_keeps_the_action_after_which_the_landmarks_stay_in_view():
    shield = ActionShield(RobotConfig(), ShieldConfig(margin=0.02, view_points=30, view_steps=2))
    pose, marks = (1.0, 2.5, 0.0), _cluster(22.0)  # near the left edge of the 57 deg view
    assert shield.in_view(pose, Action.TURN_LEFT, marks) == 40
    assert shield.in_view(pose, Action.FORWARD, marks) == 40
    assert shield.in_view(pose, Action.TURN_RIGHT, marks) == 0  # 24 deg to the right: out of view
    ranked = [Action.TURN_RIGHT, Action.FORWARD, Action.TURN_LEFT]
    assert shield.choose(_map(), pose, ranked, marks) == Action.FORWARD
    assert (shield.view_overrides, shield.overrides) == (1, 1)
    assert shield.choose(_map(), pose, ranked) == Action.TURN_RIGHT  # no landmarks given: no view check
    # the body comes first: with the wall ahead only the turns keep margin, and of those the left keeps the view
    assert shield.choose(_map(wall_x=1.30), pose, [Action.FORWARD, Action.TURN_RIGHT, Action.TURN_LEFT], marks) == (
        Action.TURN_LEFT
    )
    # where no action keeps the view, the policy's choice stands
    few = ActionShield(RobotConfig(), ShieldConfig(view_points=100))
    assert few.choose(_map(), pose, ranked, marks) == Action.TURN_RIGHT and few.view_overrides == 0
    most = ActionShield(RobotConfig(), ShieldConfig(view_points=100, view_fallback="most_in_view"))
    assert most.in_view(pose, Action.TURN_LEFT, marks) == most.in_view(pose, Action.FORWARD, marks)
    assert most.choose(_map(), pose, ranked, marks) == Action.FORWARD  # ties: the policy's order
    assert most.choose(_map(wall_x=1.30), pose, ranked, marks) == Action.TURN_LEFT  # of those that keep margin


def test_the_view_never_overrules_the_margin():
    grid = np.zeros((100, 100), np.int8)
    grid[int(2.95 / RES), :] = 100  # a wall 0.45 m to the left: 8 left turns would reach it
    nav, pose, marks = NavMapView(grid, (0.0, 0.0), RES), (1.0, 2.5, 0.0), _cluster(26.0, dist=1.0)
    shield = ActionShield(RobotConfig(), ShieldConfig(margin=0.02, steps=8, view_points=30))
    assert shield.free_space(nav, pose, Action.TURN_LEFT) < 0.02 < shield.free_space(nav, pose, Action.FORWARD)
    assert [shield.in_view(pose, a, marks) for a in (Action.FORWARD, Action.TURN_RIGHT, Action.TURN_LEFT)] == [0, 0, 40]
    ranked = [Action.FORWARD, Action.TURN_RIGHT, Action.TURN_LEFT]
    assert shield.choose(nav, pose, ranked, marks) == Action.FORWARD  # only the left keeps the view: it would hit
    assert shield.view_overrides == 0
    assert shield.choose(_map(), pose, ranked, marks) == Action.TURN_LEFT  # without the wall it is taken
    assert shield.view_overrides == 1


def test_a_policy_with_the_view_check_asks_the_loop_for_landmarks():
    cfg = PolicyConfig(modes=(Mode.NORMAL,))
    guard = ActionShield(RobotConfig(), ShieldConfig(enabled=True, view_points=30))
    planner = PolicyPlanner(cfg, {Mode.NORMAL: _Left()}, shield=guard)
    assert planner.needs_landmarks
    depth = np.full((480, 640), 2.0, np.float32)
    obs = {"rgb": np.zeros((480, 640, 3), np.uint8), "depth": depth}
    perception = SimpleNamespace(n_features=500, features=SimpleNamespace(uv=np.zeros((0, 2))))
    wp = Waypoint(np.array([1.6, 2.5]), 0.6, 0.0, False)
    inp = LocalPlannerInput(obs, (1.0, 2.5, 0.0), wp, _map(), perception, landmarks=_cluster(-22.0))
    assert planner.act(inp) == Action.FORWARD  # its first choice, left, would turn the landmarks out of view
    assert planner.stats()["shield_view_overrides"] == 1
    margin_only = ActionShield(RobotConfig(), ShieldConfig())
    assert not PolicyPlanner(cfg, {Mode.NORMAL: _Left()}, shield=margin_only).needs_landmarks


class _Left(torch.nn.Module):
    """A mode network that always prefers left, then forward, then right."""

    def forward(self, x):
        n = next(iter(x.values())).shape[0]
        return torch.tensor([[2.0, 3.0, 1.0]]).repeat(n, 1), torch.zeros(n)


def test_safe_steps_count_the_repeats_that_keep_the_margin():
    shield = ActionShield(RobotConfig(), ShieldConfig(steps=8, margin=0.02))
    pose = (1.0, 2.5, 0.0)
    assert shield.safe_steps(_map(), pose, Action.FORWARD) == 8  # nothing mapped: every repeat clears
    near, far = _map(wall_x=1.35), _map(wall_x=1.8)
    assert shield.safe_steps(near, pose, Action.FORWARD) < shield.safe_steps(far, pose, Action.FORWARD) < 8
    assert shield.safe_steps(near, pose, Action.TURN_LEFT) > shield.safe_steps(near, pose, Action.FORWARD)
    # consistent with the gap: a sweep that keeps the margin over all repeats clears them all
    for action in (Action.FORWARD, Action.TURN_LEFT, Action.BACKWARD):
        clears = shield.free_space(far, pose, action) >= shield.cfg.margin
        assert clears == (shield.safe_steps(far, pose, action) == 8)


def test_trapped_most_steps_takes_the_policys_choice_among_the_longest_clear():
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    nav, pose = _map(wall_x=1.3), (1.0, 2.5, -0.3)  # facing the wall, turned a little to the right
    space = ActionShield(RobotConfig(), ShieldConfig(steps=8, trapped="most_space"))
    steps = ActionShield(RobotConfig(), ShieldConfig(steps=8, trapped="most_steps"))
    clear = [np.floor(steps.safe_steps(nav, pose, a)) for a in ranked]
    assert max(steps.free_space(nav, pose, a) for a in ranked) < 0.02  # trapped over 8 repeats
    assert clear[1] == clear[2] == max(clear) >= 1  # both turns clear as many repeats
    assert space.choose(nav, pose, ranked) == Action.TURN_RIGHT  # its sweep keeps the larger gap
    assert steps.choose(nav, pose, ranked) == Action.TURN_LEFT  # the policy preferred it, as long clear


def test_trapped_with_escape_backs_up_until_a_turn_clears_three_repeats():
    shield = ActionShield(RobotConfig(), ShieldConfig(steps=8, trapped="most_steps", escape=True))
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    nav = _map(wall_x=1.26)
    assert max(shield.safe_steps(nav, (1.0, 2.5, 0.0), a) for a in ranked) < 1  # every action closes in at once
    assert shield.choose(nav, (1.0, 2.5, 0.0), ranked) == Action.BACKWARD and shield.escapes == 1
    assert shield.choose(nav, (0.95, 2.5, 0.0), ranked) == Action.BACKWARD  # a turn clears 2 repeats: on back
    assert np.floor(shield.safe_steps(nav, (0.90, 2.5, 0.0), Action.TURN_LEFT)) >= 3
    assert shield.choose(nav, (0.90, 2.5, 0.0), ranked) == Action.TURN_LEFT and shield.escapes == 2
    # a held-out turn is taken again where it alone keeps the margin (most_steps: the body before the view)
    held = ActionShield(RobotConfig(), ShieldConfig(steps=1, trapped="most_steps", undo_blank=50))
    held._held = {Action.TURN_LEFT: 3}
    near = _map(wall_x=1.3)
    assert held.free_space(near, (1.0, 2.5, 0.0), Action.FORWARD) < 0.02
    assert held.choose(near, (1.0, 2.5, 0.0), [Action.FORWARD, Action.TURN_LEFT]) == Action.TURN_LEFT


def test_undo_forward_steps_back_out_of_a_view_a_forward_step_blanked():
    shield = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True, undo_hold=2))
    pose, nav = (1.0, 2.5, 0.0), _map()
    ahead = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]  # a mode without backward
    assert shield.choose(nav, pose, ahead, n_features=1000) == Action.FORWARD
    assert shield.choose(nav, pose, ahead, n_features=3) == Action.BACKWARD and shield.undos == 1
    assert shield.choose(nav, pose, ahead, n_features=1000) == Action.TURN_LEFT  # forward held out
    assert shield.blank_spots == [(1.0, 2.5, 0.0)]  # where the blank view was and its heading (stack.blank_cost)
    shield.reset()
    assert shield.blank_spots == []
    # without undo_forward a forward step is never undone
    plain = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50))
    plain.choose(nav, pose, ahead, n_features=1000)
    assert plain.choose(nav, pose, ahead, n_features=3) == Action.FORWARD and plain.undos == 0
    # the step back must keep the margin: a wall just behind blocks it
    walled = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True))
    behind = _map(wall_x=0.75)
    walled.choose(behind, pose, ahead, n_features=1000)
    assert walled.free_space(behind, pose, Action.BACKWARD, 1) < walled.cfg.margin
    assert walled.choose(behind, pose, ahead, n_features=3) != Action.BACKWARD


def _rock(shield: ActionShield, times: int) -> list[Action]:
    """Forward from one spot into a view that goes blank, ``times`` over (each undo returns to the spot)."""
    start, ahead, nav = (1.0, 2.5, 0.0), (1.05, 2.5, 0.0), _map()
    only_forward = [Action.FORWARD]  # as where the held-out step alone keeps the margin
    taken = []
    for _ in range(times):
        assert shield.choose(nav, start, only_forward, n_features=1000) == Action.FORWARD
        taken.append(shield.choose(nav, ahead, only_forward, n_features=3))
    return taken


def test_undo_repeats_lets_a_blank_step_stand_after_it_was_undone_from_the_same_spot():
    unlimited = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True))
    assert _rock(unlimited, 4) == [Action.BACKWARD] * 4  # session 25: rocking in place until the timeout
    once = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True, undo_repeats=1))
    assert _rock(once, 3) == [Action.BACKWARD, Action.FORWARD, Action.FORWARD] and once.undos == 1
    # the same step from another spot is undone again
    nav, elsewhere = _map(), (2.0, 1.0, 0.0)
    assert once.choose(nav, elsewhere, [Action.FORWARD], n_features=1000) == Action.FORWARD
    assert once.choose(nav, (2.05, 1.0, 0.0), [Action.FORWARD], n_features=3) == Action.BACKWARD
    assert once.undos == 2


def test_undo_handover_gives_the_steps_after_an_undo_to_tracking_failure_avoidance():
    """shield.undo_handover: for undo_hold steps after an undo the planner acts in tracking-failure avoidance where
    the switching picks normal (the undone view is back, so the switching alone would never hand over)."""
    shield = ActionShield(
        RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True, undo_hold=2, undo_handover=True)
    )
    nav, pose, ahead = _map(), (1.0, 2.5, 0.0), [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    assert shield.choose(nav, pose, ahead, n_features=1000) == Action.FORWARD and not shield.hands_over
    assert shield.choose(nav, pose, ahead, n_features=3) == Action.BACKWARD and shield.undos == 1
    handed = []
    for _ in range(4):
        handed.append(shield.hands_over)
        shield.choose(nav, pose, ahead, n_features=1000)
    assert handed == [True, True, False, False]
    off = ActionShield(RobotConfig(), ShieldConfig(undo_blank=50, undo_forward=True))
    off.choose(nav, pose, ahead, n_features=1000)
    off.choose(nav, pose, ahead, n_features=3)
    assert off.undos == 1 and not off.hands_over


class _Back(torch.nn.Module):
    """A tracking-failure-avoidance network that always prefers backward (its fourth action)."""

    def forward(self, x):
        n = next(iter(x.values())).shape[0]
        return torch.tensor([[1.0, 2.0, 0.0, 3.0]]).repeat(n, 1), torch.zeros(n)


def test_a_policy_acts_in_tracking_failure_avoidance_while_the_shield_hands_over():
    tfa = Mode.TRACKING_FAILURE_AVOIDANCE
    cfg = PolicyConfig(modes=(Mode.NORMAL, tfa))
    guard = ActionShield(RobotConfig(), ShieldConfig(enabled=True, undo_blank=50, undo_handover=True))
    planner = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed(), tfa: _Back()}, shield=guard)
    assert _act(planner, _map()) == Action.FORWARD and planner.last_mode == Mode.NORMAL  # 500 features: normal
    guard._undo_age = 1  # as the step of an undo leaves it: the next one is the first of undo_hold after it
    assert _act(planner, _map()) == Action.BACKWARD and planner.last_mode == tfa


def test_held_back_steps_back_where_only_the_undone_forward_step_keeps_the_margin():
    """shield.held_back: in a corridor where forward alone keeps the margin, the undone forward step is not taken
    again at once (the robot rocked forward and back at one blank view): it backs up while forward is held out."""
    grid = np.zeros((100, 100), np.int8)
    grid[44, :] = grid[56, :] = 100  # a corridor along x, 0.6 m wide: an 8-repeat turn reaches a wall
    corridor = NavMapView(grid, (0.0, 0.0), RES)
    start, ahead = (1.0, 2.525, 0.0), (1.05, 2.525, 0.0)
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    base = dict(undo_blank=50, undo_forward=True, undo_hold=2, steps=8, trapped="most_steps")
    taken = {}
    for held_back in (False, True):
        shield = ActionShield(RobotConfig(), ShieldConfig(**base, held_back=held_back))
        assert [shield.free_space(corridor, start, a) >= 0.02 for a in ranked] == [True, False, False]
        assert shield.choose(corridor, start, ranked, n_features=1000) == Action.FORWARD
        assert shield.choose(corridor, ahead, ranked, n_features=3) == Action.BACKWARD  # the undo
        taken[held_back] = [shield.choose(corridor, start, ranked, n_features=1000) for _ in range(3)]
    assert taken[False][0] == Action.FORWARD  # the held-out step again at once: the rocking
    assert taken[True] == [Action.BACKWARD, Action.BACKWARD, Action.FORWARD]  # back while held, then on


def test_a_spot_the_robot_keeps_coming_back_to_joins_the_blank_spots_once():
    """shield.stuck_revisits: the deterministic policy and shield repeated one cycle of turns and escapes to the
    step limit with 1,000 features in view (flat-valwide, session 29); the third start from one spot reports it."""
    cycle = [(1.0, 2.5, 0.0), (1.04, 2.5, 0.2), (1.08, 2.5, 0.0), (1.04, 2.5, -0.2)]  # back to the start each time
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    shield = ActionShield(RobotConfig(), ShieldConfig(stuck_revisits=3))
    for lap in range(3):
        for pose in cycle:
            shield.choose(_map(), pose, ranked)
        assert len(shield.blank_spots) == (1 if lap == 2 else 0), lap
    assert shield.blank_spots == [cycle[0]] and shield.stats()["shield_stuck"] == 1
    for pose in cycle * 3:  # still cycling: the first spot is not reported again, the next one is
        shield.choose(_map(), pose, ranked)
    assert shield.blank_spots == cycle[:2]
    moving = ActionShield(RobotConfig(), ShieldConfig(stuck_revisits=3))
    for i in range(40):  # a robot on its way never returns to a spot (0.1 m a forward step)
        moving.choose(_map(), (0.5 + 0.1 * i, 2.5, 0.0), ranked)
    assert moving.blank_spots == [] and "shield_stuck" not in ActionShield(RobotConfig(), ShieldConfig()).stats()
    shield.reset()
    assert shield.blank_spots == [] and shield.stats()["shield_stuck"] == 0


def test_stuck_hold_leaves_out_the_step_last_taken_from_the_spot_it_keeps_coming_back_to():
    """shield.stuck_hold: pricing the spot did not change the cycle (the shield's choices do not follow the
    waypoint there), so the step last taken from the spot is held out for undo_hold steps, as an undone turn."""
    cycle = [(1.0, 2.5, 0.0), (1.04, 2.5, 0.2), (1.08, 2.5, 0.0), (1.04, 2.5, -0.2)]
    ranked = [Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT]
    taken = {}
    for hold in (False, True):
        shield = ActionShield(RobotConfig(), ShieldConfig(stuck_revisits=3, stuck_hold=hold, undo_hold=2))
        taken[hold] = [shield.choose(_map(), pose, ranked) for pose in cycle * 3]
    assert taken[False] == [Action.FORWARD] * 12
    # the third start from the first spot: forward, taken there twice, is left out for that step and the next two
    assert taken[True] == [Action.FORWARD] * 8 + [Action.TURN_LEFT] * 3 + [Action.FORWARD]


def test_the_progress_watchdog_goes_bold_after_patience_steps_without_progress_and_for_bold_steps():
    from toolkit.planning.shield import ProgressWatchdog

    dog = ProgressWatchdog(patience=3, bold_steps=2)
    assert [dog.update(d) for d in (5.0, 4.7, 4.6, 4.6, 4.6)] == [
        False
    ] * 5  # 4.7: progress; then 3 idle steps: patience
    assert [dog.update(4.6) for _ in range(3)] == [True, True, False]  # the spell, then patience from here
    assert [dog.update(4.6) for _ in range(3)] == [False, False, True] and dog.spells == 2 and dog.bold_total == 3
    moving = ProgressWatchdog(patience=3, bold_steps=2)
    assert not any(moving.update(5.0 - 0.3 * i) for i in range(15))  # nearer every step: never bold
    off = ProgressWatchdog(patience=0, bold_steps=2)
    assert not any(off.update(5.0) for _ in range(50))
    dog.reset()
    assert not dog.bold and dog.spells == dog.bold_total == 0


def test_a_bold_spell_suspends_the_undo_rules_but_not_the_margin():
    """shield.patience: while bold, a turn that blanks the view stands (a timeout fails like a lost track), and
    the margin still replaces an action that would hit the map."""
    cfg = ShieldConfig(enabled=True, undo_blank=50, undo_forward=True, patience=2, bold_steps=5)
    shield = ActionShield(RobotConfig(), cfg)
    nav, pose, goal = _map(), (1.0, 2.5, 0.0), (4.0, 2.5)
    turning = [Action.TURN_RIGHT, Action.FORWARD, Action.TURN_LEFT]
    bold = []
    for features in (1000, 3, 1000, 3, 1000, 3):
        bold.append(shield.note_progress(pose, goal))
        shield.choose(nav, pose, turning, n_features=features)
    assert bold == [False, False, False, True, True, True]  # two idle steps, then the spell
    assert shield.undos == 1  # the first blank turn only: the later ones came in the spell
    assert shield.stats()["shield_bold_spells"] == 1 and shield.stats()["shield_bold_steps"] == 3
    assert (
        shield.note_progress(pose, goal)
        and shield.choose(_map(wall_x=1.30), pose, [Action.FORWARD, Action.TURN_LEFT]) == Action.TURN_LEFT
    )
    assert not shield.note_progress(pose, None)  # no goal given: nothing to measure


def test_a_bold_policy_acts_in_the_normal_mode_where_the_switching_picks_another():
    tfa = Mode.TRACKING_FAILURE_AVOIDANCE
    cfg = PolicyConfig(modes=(Mode.NORMAL, tfa))
    guard = ActionShield(RobotConfig(), ShieldConfig(enabled=True, patience=2, bold_steps=3))
    planner = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed(), tfa: _Back()}, shield=guard)
    modes = []
    for _ in range(5):
        _act(planner, _map(), n_features=100, goal=(4.0, 2.5))  # 100 features: the switching picks tfa
        modes.append(planner.last_mode)
    assert modes == [Mode.NORMAL, tfa, tfa, Mode.NORMAL, Mode.NORMAL]  # D_points = 2 steps, then the spell


def test_bold_reverse_backs_towards_the_waypoint_turning_its_back_to_it_first():
    from toolkit.planning.shield import reverse_ranking

    assert reverse_ranking(np.pi)[0] == Action.BACKWARD  # straight behind: back
    assert reverse_ranking(np.radians(-170))[0] == Action.BACKWARD  # within the 20 deg cone
    assert reverse_ranking(0.0)[0] == Action.TURN_RIGHT  # ahead: either way round is 180 deg (remainder: -pi)
    assert reverse_ranking(np.radians(30))[:2] == [Action.TURN_RIGHT, Action.BACKWARD]  # ahead-left: back swings
    assert reverse_ranking(np.radians(-30))[0] == Action.TURN_LEFT
    assert (
        reverse_ranking(np.radians(150))[0] == Action.TURN_RIGHT
    )  # behind-left, 30 deg clockwise of the back: turn right
    tfa = Mode.TRACKING_FAILURE_AVOIDANCE
    cfg = PolicyConfig(modes=(Mode.NORMAL, tfa))
    guard = ActionShield(RobotConfig(), ShieldConfig(enabled=True, patience=1, bold_steps=3, bold="reverse"))
    planner = PolicyPlanner(cfg, {Mode.NORMAL: _Fixed(), tfa: _Back()}, shield=guard)
    taken = [_act(planner, _map(), goal=(4.0, 2.5)) for _ in range(4)]  # the waypoint 0.6 m ahead
    assert taken[:2] == [Action.FORWARD, Action.FORWARD] and taken[2:] == [Action.TURN_RIGHT] * 2
    assert ShieldConfig(patience=1).bold == "normal" and guard.bold_ranking(0.0) == reverse_ranking(0.0)

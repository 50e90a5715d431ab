"""The local planner a config names: ``planner: dwa | oracle | expert | labels | random | policy | view``.

It sits above every stage that provides one (planning's DWA and oracle, the privileged experts, the learned
policies of ``toolkit.rl``) and below the commands that drive them (record, navigate, eval).
"""

from __future__ import annotations

import numpy as np

from toolkit.errors import ConfigError
from toolkit.planning.dwa import DWA
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.planning.oracle import OraclePlanner
from toolkit.robot import Action


class RandomPlanner(LocalPlanner):
    """Uniformly random forward / left / right actions (seeded): a data-collection driver."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def act(self, inp: LocalPlannerInput) -> Action:
        return (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)[int(self.rng.integers(3))]


PLANNERS = ("dwa", "oracle", "expert", "labels", "random", "policy", "view")
PLANNER_PATTERN = "^(" + "|".join(PLANNERS) + ")$"


def make_planner(cfg, env) -> LocalPlanner:
    """The local planner a config names (``planner``, ``checkpoint``, ``deterministic``, ``seed``,
    ``dwa``, ``expert``, ``view``, ``shield``, ``dataset``, ``env``) for an env; the oracle and the Safe expert read
    the env's ground truth. A discrete planner other than the policy (which ranks its own actions for the shield)
    with ``shield.enabled`` runs behind the shield (:class:`~toolkit.planning.shielded.ShieldedPlanner`)."""
    planner = _make_unshielded(cfg, env)
    shield = getattr(cfg, "shield", None)
    if cfg.planner == "policy" or shield is None or not shield.enabled:
        return planner
    from toolkit.planning.shield import ActionShield
    from toolkit.planning.shielded import ShieldedPlanner

    return ShieldedPlanner(planner, ActionShield(cfg.env.robot, shield))


def _make_unshielded(cfg, env) -> LocalPlanner:
    if cfg.planner == "dwa":
        return DWA(cfg.env.robot, cfg.dwa)
    if cfg.planner == "oracle":
        return OraclePlanner(env)
    if cfg.planner == "random":
        return RandomPlanner(cfg.seed)
    if cfg.planner == "expert":
        from toolkit.experts.safe import SafeExpertConfig, SafeExpertPlanner

        return SafeExpertPlanner(env, cfg.dataset, SafeExpertConfig.model_validate(getattr(cfg, "expert", None) or {}))
    if cfg.planner == "view":
        from toolkit.experts.viewplan import ViewPlanner, ViewPlannerConfig

        return ViewPlanner(env, cfg.env.robot, ViewPlannerConfig.model_validate(getattr(cfg, "view", None) or {}))
    if cfg.planner == "labels":
        from toolkit.experts.labels import LabelDriver
        from toolkit.experts.safe import SafeExpertConfig
        from toolkit.rl.planner import PolicyConfig

        learner = PolicyConfig()  # the waypoint holding of the learned modes (k, D_wp)
        expert = SafeExpertConfig.model_validate(getattr(cfg, "expert", None) or {})
        return LabelDriver(env, cfg.dataset, expert, learner.k, learner.rewards.d_wp)
    from toolkit.rl.planner import load_policy_planner

    if cfg.checkpoint is None:
        raise ConfigError("planner 'policy' needs checkpoint: <file.pt> (train one with: safenav train CONFIG)")
    return load_policy_planner(
        cfg.checkpoint,
        cfg.deterministic,
        cfg.seed,
        getattr(cfg, "shield", None),
        robot=cfg.env.robot,
        modes=getattr(cfg, "modes", None),
        switch=getattr(cfg, "switch", None),
    )


def action_mode_of(cfg) -> str:
    return "velocity" if cfg.planner == "dwa" else "discrete"


def with_action_mode(cfg):
    """The config with ``env.action_mode`` set to what its planner drives (an explicit mismatch is an error)."""
    mode = action_mode_of(cfg)
    if cfg.env.action_mode == mode:
        return cfg
    if cfg.planner != "dwa" and "action_mode" in cfg.env.model_fields_set:
        raise ConfigError(f"planner '{cfg.planner}' drives the discrete actions: set env.action_mode: discrete")
    return cfg.model_copy(update={"env": cfg.env.model_copy(update={"action_mode": mode})})
